"""The fluidized half of Fig. 12 on a real bed run: ``case_window`` reads a bed case's
reduced store (pressure probes, the particles' vertical momentum) and balances Δp
against the bed weight. A tiny bed (600 particles, 30 ms, ~15 s of CPU) falling from the
tutorial's loose lattice through a 1.5 Umf gas flow: its momentum changes fast, so the
correction has something to correct."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dpmval.cli import main
from dpmval.commands.validate import steps
from dpmval.errors import ParameterError
from dpmval.metrics import ergun as em
from dpmval.metrics.bed import MIN_WINDOW_S
from dpmval.scenes.bed.reduce import read_pressure, snapshot_files
from dpmval.scenes.bed.state import REFERENCE_BED, momentum_series, reference_root
from dpmval.scenes.ergun import fluidized as ef

pytestmark = pytest.mark.solver

NARROW = ["n_particles=600", "width=0.02", "depth=0.015", "height=0.12", "cells_width=4",
          "cells_depth=2", "cells_height=24", "packing=lattice", "end_time=0.03",
          "write_interval=0.005", "particle_store_interval=0.005", "youngs_modulus=1e7",
          "wall_youngs_modulus=1e7"]


@pytest.fixture(scope="module")
def bed_out(tmp_path_factory):
    """The run itself, in its own cache (a module fixture is set up before the
    per-test cache isolation; a cached result would leave no case folder to read)."""
    root = tmp_path_factory.mktemp("fluid")
    out = root / "bed"
    argv = ["bed", "--profile", "smoke", "--u-umf", "1.5", "--np", "1", "--out", str(out),
            "--no-progress"]
    for s in NARROW:
        argv += ["--set", s]
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("DPMVAL_CACHE", str(root / "cache"))
        assert main(argv) == 0
    return out


def test_case_window_balances_a_real_bed(bed_out, foam):
    case = bed_out / "u1.5umf" / "case"
    w = ef.case_window(case, 0.005, 0.03)
    b = w.balance
    d, rho_p, area, g = 2.5e-3, 2526.0, 0.02 * 0.015, 9.81
    m_p = rho_p * math.pi / 6 * d**3
    # the bed's weight per area as DPMFoam balances it (no buoyancy)
    assert b.weight == pytest.approx(600 * m_p * g / area, rel=1e-12)
    # momentum from the per-cell velocity sums == from the stored particle velocities
    t, pz = momentum_series(case, {"particle_density": rho_p, "particle_diameter": d})
    direct = []
    for ts, path in snapshot_files(case):
        with np.load(path) as z:
            direct.append((ts, m_p * float(np.sum(z["U"][:, 2].astype(float)))))
    assert t.tolist() == pytest.approx([x[0] for x in direct])
    assert pz == pytest.approx([x[1] for x in direct], rel=1e-5, abs=1e-12)
    assert b.dp_inertia == pytest.approx(
        (np.interp(b.end, t, pz) - np.interp(b.start, t, pz)) / (area * (b.end - b.start)))
    # the window mean is the probes' time mean over (0.005, 0.03] (gas head removed),
    # taken as 1 ms blocks: one step throughout here, so the blocks' mean is the rows'
    pr = read_pressure(case)
    dp = 1.2 * (pr["p_bottom"] - pr["p_top"]) - em.gas_head(1.2, 0.12, g)
    sel = (pr["time"] > 0.005 + 1e-12) & (pr["time"] <= 0.03 + 1e-12)
    assert b.dp_mean == pytest.approx(dp[sel].mean(), rel=1e-9) and b.n == 25
    assert 0 < b.dp_sem < b.dp_std
    # the bed is still falling: its downward momentum grows (dP_z/dt < 0), the drag is
    # below the weight by that rate, and removing it brings Δp towards the weight (the
    # rest is carried by the floor under the first particles to land)
    assert b.dp_inertia < 0
    print(f"\nfalling bed: dp/W {b.dp_over_weight:.3f}, corrected "
          f"{b.dp_corrected_over_weight:.3f}, inertia {b.dp_inertia:.1f} Pa")
    assert abs(b.dp_corrected_over_weight - 1) < abs(b.dp_over_weight - 1)
    assert w.u_m_s == pytest.approx(1.875) and w.n_particles == 600
    assert w.startup  # 30 ms from rest: before ef.STARTUP_S whatever average_start says


def test_windows_finds_cases_and_refuses_wrong_paths(bed_out, tmp_path, foam):
    found = ef.windows([bed_out])
    assert [w.u_over_umf for w in found] == pytest.approx([1.5])
    assert ef.windows([tmp_path / "not-yet"]) == []   # validate's bed step has not run
    bogus = tmp_path / "x.txt"
    bogus.write_text("x", encoding="utf-8")
    with pytest.raises(ParameterError):
        ef.windows([bogus])
    # the command refuses it before running anything (exit 2: bad input)
    assert main(["ergun", "--profile", "smoke", "--fluidized", str(bogus), "--out",
                 str(tmp_path / "e")]) == 2
    assert not (tmp_path / "e").exists()


def test_the_shipped_reference_run_is_a_fluidized_window_of_make_validate(tmp_path):
    """The reference run's saved state (read-only, no solver): validate hands it to the
    Ergun step, its window starts at the run's average_start (past the start-up), and the
    SEM of the corrected mean, from 0.5 s batch means each less its own momentum change,
    is below the raw mean's once the window holds 3 s (before, it is undecided)."""
    ref = reference_root() / REFERENCE_BED
    argv = dict(steps("quick", tmp_path / "r", tmp_path / "p"))["ergun"]
    pairs = list(zip(argv, argv[1:], strict=False))
    assert ("--fluidized", str(ref)) in pairs
    assert ("--fluidized", str(tmp_path / "r" / "bed")) in pairs
    w = ef.case_window(ref)
    b = w.balance
    assert not w.startup and b.start >= w.average_start_s >= ef.STARTUP_S
    if b.end - b.start < MIN_WINDOW_S:  # not decided yet: no SEM, the verdict n/a
        assert math.isnan(b.corrected_sem_over_weight)
        assert em.window_verdict(b.dp_corrected_over_weight, b.corrected_sem_over_weight,
                                 0.03)[0] == "n/a"
    else:
        assert 0 < b.corrected_sem_over_weight < b.sem_over_weight
    assert b.dp_corrected == pytest.approx(b.dp_mean - b.dp_inertia)
