"""``bench refdem-bed``'s pair: two 1-thread refdem processes step the bubbling bed side by
side, and the throughput they give is only meaningful if each stepped the same bed, from
the same written DPMFoam time, as the bench's own refdem run. Here: the quick bed's
first steps on DPMFoam, continued on refdem from its fifth written time, in this
process (one thread) and in the two spawned ones; the three end states are the same to
the bit."""

from __future__ import annotations

from pathlib import Path

from dpmval.bench.refdem_bed import WARMUP, state_digest, time_refdem_pair
from dpmval.execution.refdem_bed import build_at
from dpmval.foam.runner import run_app, run_solver
from dpmval.scenes.bed.scene import BedScene

PARAMS = {"u_over_umf": 2.0, "np": 1, "end_time": 1e-4, "write_interval": 2e-5,
          "particle_store_interval": 2e-5}
STEPS = 2


def test_the_pair_steps_the_same_bed_as_the_bench(tmp_path: Path) -> None:
    scene = BedScene()
    params = scene.resolve(PARAMS, profile="quick")
    case = tmp_path / "case"
    scene.render(params, case)
    run_app(case, "blockMesh", progress=False)
    run_solver(case, "DPMFoam", progress=False)
    t0 = 4e-5   # the second written time: every particle injected and moved
    pair = time_refdem_pair(case, params, t0, STEPS)
    here = build_at(case, params, t0)
    here.threads = 1
    for _ in range(WARMUP + STEPS):
        here.step()
    want = state_digest(here)
    assert pair["state_sha256_each"] == [want, want]
    assert all(w > 0 for w in pair["wall_per_step_s_each"])
    assert pair["machine_wall_per_bed_step_s"] == max(pair["wall_per_step_s_each"]) / 2
