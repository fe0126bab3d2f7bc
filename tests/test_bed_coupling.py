"""The momentum budget read from DPMFoam's own fields (``dpmval coupling``)."""

from __future__ import annotations

import numpy as np
import pytest

from dpmval.cli import main
from dpmval.metrics.coupling import budget_split, transmitted_force
from dpmval.scenes.bed.coupling import coupling_samples, coupling_windows, read_budget
from tests.test_bed_solver import SMALL

# every step written and kept; no collisions and no friction on any rebound, so nothing
# but drag and gravity changes the particles' vertical momentum
EVERY_STEP = [*SMALL, "--set", "write_interval=5e-5", "--set", "end_time=0.002",
              "--set", "keep_raw=true", "--set", "collisions=false",
              "--set", "wall_friction=0", "--set", "front_back_friction=0",
              "--set", "particle_store_interval=0", "--set", "u_over_umf=2"]


def test_face_weighting_is_the_cell_sum_when_the_diagonal_is_uniform():
    f = np.random.default_rng(1).uniform(0, 1, (12, 3, 2))
    assert transmitted_force(f, np.full_like(f, 7.0)) == pytest.approx(f.sum(), rel=1e-12)
    # two layers: the inner face weights each side by 1/A (the stiffer cell counts less)
    f2, a2 = np.array([[2.0], [0.0]]), np.array([[3.0], [1.0]])
    assert transmitted_force(f2, a2) == pytest.approx((2 / 3) / (1 / 3 + 1) + 0.5 * 2)


def test_budget_split_adds_up_to_the_balance_residual():
    """Δp·A − (W + dP/dt) = gas weight + gas gap − walls − unrecorded, batch by batch."""
    rng = np.random.default_rng(3)
    t = np.round(np.arange(1.01, 3.0001, 0.01), 2)              # snapshots after a start
    t_mom = np.concatenate([[1.0], t])
    pz = 0.02 * np.sin(t_mom)                                   # dP/dt = 0.02 cos t
    t_dp = np.round(np.arange(1.0 + 1e-3, 3.0001, 1e-3), 3)
    dp_area = 5.3 + 0.1 * rng.standard_normal(len(t_dp))
    drag = 5.0 + 0.2 * rng.standard_normal(len(t))
    fz = 0.01 * rng.standard_normal(len(t))
    b = budget_split(t, drag, drag + 0.05, fz, t_mom, pz, t_dp, dp_area, weight=5.02,
                     gas_weight=0.012, start=1.0, end=3.0, batch_s=0.25)
    assert b["batches"] == 8 and b["end_s"] == pytest.approx(3.0)
    assert b["excess"] == pytest.approx(b["gas_weight"] + b["gas_gap"] - b["walls"]
                                        - b["unrecorded"], abs=1e-12)
    assert b["transmission"] == pytest.approx(0.05)
    dpdt = (pz[-1] - pz[0]) / 2.0
    assert b["weight_plus_dPdt"] == pytest.approx(5.02 + dpdt, abs=1e-12)
    assert np.isfinite(b["gas_gap_se"]) and b["gas_gap_se"] > 0


def _case(tmp_path, name, *extra):
    out = tmp_path / name
    assert main(["bed", "--profile", "smoke", "--out", str(out), *EVERY_STEP, *extra]) == 0
    return out / "u2umf" / "case"


@pytest.mark.solver
def test_the_drag_read_from_utrans_is_all_the_particles_get(tmp_path, capsys):
    """With drag and gravity alone, P_z(t) − P_z(t1) = Σ (drag − W) Δt step by step: the
    particle side closes to round-off, which pins the sign, scale and step of the
    ``UTrans`` reading; on two ranks the cells come back in their global places (the same
    first step's face-weighted force as the serial run)."""
    serial = _case(tmp_path, "np1")
    [window] = coupling_windows(serial, per_window=1000)
    assert window["samples"] == 39  # from the first written step to the last
    assert abs(window["particle_gap_pct_W"]) < 1e-6
    assert window["drag_N"] > 0 and window["collision_fz_N"] == 0
    # the reducer kept the same budget at every snapshot, for runs whose raw folders go
    kept, samples = read_budget(serial), coupling_samples(serial)
    np.testing.assert_allclose(kept["time"], samples["time"])
    np.testing.assert_allclose(kept["drag_N"], samples["drag_N"], rtol=1e-8)
    np.testing.assert_allclose(kept["transmitted_N"], samples["transmitted_N"], rtol=1e-8)
    ranks = _case(tmp_path, "np2", "--np", "2")
    a, b = coupling_samples(serial), coupling_samples(ranks)
    assert b["transmitted_N"][0] == pytest.approx(a["transmitted_N"][0], rel=1e-6)
    assert b["drag_N"][0] == pytest.approx(a["drag_N"][0], rel=1e-6)
    assert abs(coupling_windows(ranks, per_window=1000)[0]["particle_gap_pct_W"]) < 1e-6
    capsys.readouterr()
    assert main(["coupling", str(ranks), "--per-window", "20"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("window (s)") and len(lines) == 3  # 20 + 19 intervals


def test_a_folder_that_is_no_bed_case_is_refused_in_one_line(tmp_path, capsys):
    assert main(["coupling", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "case" in err[0]
