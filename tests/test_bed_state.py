"""A bed run's committed state: saved, restored on a "fresh machine", continued exactly."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from dpmval.cli import main
from dpmval.metrics import bed as bm
from dpmval.scenes import get_scene
from dpmval.scenes.bed import fold, restore
from dpmval.scenes.bed import state as bed_state
from dpmval.scenes.bed.collect import collect_bed
from dpmval.scenes.bed.reduce import read_pressure, read_pressure_blocks, read_series
from tests.test_bed_solver import SMALL as SMALL_BED

pytestmark = pytest.mark.solver

# test_bed_solver's small bed on two ranks at 2 Umf, 2 ms per write (later flags win)
SMALL = [*SMALL_BED, "--set", "n_particles=300", "--set", "write_interval=0.002",
         "--set", "particle_store_interval=0.004", "--set", "collision_resolution_steps=6",
         "--set", "u_over_umf=2", "--np", "2"]


def _bed(out, end: float, *extra: str) -> int:
    return main(["bed", "--profile", "smoke", "--out", str(out), *SMALL,
                 "--set", f"end_time={end}", "--set", "segment_time=0.01", *extra])


def _params(case):
    return json.loads((case / "case.json").read_text())["parameters"]


def test_fold_keeps_the_window_means_and_the_snapshot_planes(tmp_path, monkeypatch):
    grid_cells = 12
    src = tmp_path / "snap"
    src.mkdir()
    rng = np.random.default_rng(0)
    for k in range(1, 10):  # 9 snapshots at 1 ms
        np.savez(src / f"{k * 0.001:.8g}.npz", time=np.array(k * 0.001),
                 volume=rng.random(grid_cells).astype(np.float32),
                 count=rng.integers(0, 5, grid_cells).astype(np.float32),
                 velocity=rng.random((grid_cells, 3)).astype(np.float32))
    snaps = sorted((float(p.stem), p) for p in src.glob("*.npz"))
    monkeypatch.setattr(fold, "BLOCK_S", 0.004)
    out = tmp_path / "folded"
    # blocks [0, 4), [4, 8) ms are complete; [8, 12) holds the newest snapshot: kept as is
    assert fold.fold_snapshots(snaps, 0.009, out) == 1 + 1 + 2
    with np.load(out / "0.004.npz") as z:
        assert float(z["weight"]) == 4 and float(z["t_last"]) == pytest.approx(0.007)
        raw = [np.load(p)["volume"] for t, p in snaps if 0.0035 < t < 0.0075]
        np.testing.assert_allclose(z["volume"], np.mean(raw, axis=0), rtol=1e-6)
        np.testing.assert_array_equal(z["snapshot_volume"], raw[0])
    # folding a folded store again changes nothing already folded
    again = tmp_path / "again"
    assert fold.fold_snapshots(sorted((float(p.stem), p) for p in out.glob("*.npz")),
                                    0.009, again) == 4
    np.testing.assert_array_equal(np.load(again / "0.004.npz")["volume"],
                                  np.load(out / "0.004.npz")["volume"])


def test_block_means_keep_a_linear_signal():
    t = np.arange(1, 121) * 2e-5  # 2.4 ms of steps: blocks (0, 1], (1, 2], (2, 3] ms
    tm, (p,) = bm.block_means(t, [3.0 + 10 * t], 1e-3)
    np.testing.assert_allclose(p, 3.0 + 10 * tm, rtol=1e-12)
    assert len(tm) == 3
    full = bm.block_means(t[:100], [t[:100] ** 2], 1e-3)[1][0]
    assert full.mean() == pytest.approx(np.mean(t[:100] ** 2), rel=1e-12)


def _probe(path, t, p):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("# Time\tareaAverage(p)\n" + "".join(f"{a:.9g}\t{b:.9g}\n"
                                                       for a, b in zip(t, p, strict=True)))


def test_window_means_weigh_time_not_rows(tmp_path):
    """A restored case: 1 ms means before its restart at 10 ms, a row per 5e-5 s step
    after. The rows' mean is pulled to the later part (20 rows per ms against 1); the
    blocks' mean is the time mean, and a state's 1 ms rows are their own blocks."""
    t_old = np.arange(10) * 1e-3 + 0.5e-3  # block-mean times of (0, 1] ... (9, 10] ms
    t_new = 0.01 + np.arange(1, 201) * 5e-5  # (10, 20] ms, every step
    t = np.r_[t_old, t_new]
    p = np.where(t < 0.01, 100.0, 200.0)  # kinematic p: 100 before, 200 after
    for name, values in (("pressureDrop", p), ("pressureTop", np.zeros_like(p))):
        root = tmp_path / "postProcessing" / name
        _probe(root / "0" / "surfaceFieldValue.dat", t_old, values[:10])
        _probe(root / "0.01" / "surfaceFieldValue.dat", t_new, values[10:])
    rows = read_pressure(tmp_path)
    assert rows["p_bottom"].mean() == pytest.approx((10 * 100 + 200 * 200) / 210)
    blocks = read_pressure_blocks(tmp_path)
    assert len(blocks["time"]) == 20
    assert blocks["p_bottom"].mean() == pytest.approx(150.0, rel=1e-12)
    np.testing.assert_allclose(blocks["time"][:10], t_old, rtol=0, atol=1e-12)


def test_saved_state_resumes_on_a_fresh_machine_exactly(tmp_path, monkeypatch):
    """Uninterrupted 0 -> 16 ms against 0 -> 8 ms, save, delete everything, resume to 16."""
    whole, part, states = tmp_path / "whole", tmp_path / "part", tmp_path / "states"
    assert _bed(whole, 0.016) == 0
    assert _bed(part, 0.008) == 0
    case = part / "u2umf" / "case"
    monkeypatch.setattr(fold, "BLOCK_S", 0.004)
    assert main(["bed-state", "save", str(case), "--to", str(states / "small")]) == 0
    state = json.loads((states / "small" / "state.json").read_text())
    assert state["restart_time_s"] == pytest.approx(0.008) and state["exact"] is True
    assert state["n_ranks"] == 2 and state["parameters"] == _params(case)
    # the skeleton reads like a case: the same metrics as the case it came from
    params = _params(case)
    a, _ = collect_bed(case, params)
    b, _ = collect_bed(states / "small", params)
    for key in ("mean_bed_height_m", "E_tot_J", "simulated_s", "particles_lost"):
        assert b[key] == pytest.approx(a[key], rel=1e-12), key
    assert b["pressure_drop_mean_Pa"] == pytest.approx(a["pressure_drop_mean_Pa"], rel=1e-9)
    # a new machine: no case, no cache; --resume finds the state and continues from 8 ms
    shutil.rmtree(part)
    monkeypatch.setenv("DPMVAL_CACHE", str(tmp_path / "fresh-cache"))
    monkeypatch.setenv(bed_state.STATE_ENV, str(states))
    assert _bed(part, 0.016, "--resume") == 0
    log = (case / "log.DPMFoam").read_text()
    assert "Time = 0.00805" in log and "Time = 0.00795" not in log
    s_whole, s_part = read_series(whole / "u2umf" / "case"), read_series(case)
    np.testing.assert_array_equal(s_part["time"], s_whole["time"])
    # an exact restart (binary fields, collision records) is the same computation
    for col in ("mean_height_m", "E_kin_J", "E_rot_J", "E_tot_J"):
        np.testing.assert_allclose(s_part[col], s_whole[col], rtol=1e-9, atol=1e-15,
                                   err_msg=col)
    p_whole, p_part = read_pressure(whole / "u2umf" / "case"), read_pressure(case)
    late = p_whole["time"] > 0.008 + 1e-9
    np.testing.assert_allclose(p_part["p_bottom"][p_part["time"] > 0.008 + 1e-9],
                               p_whole["p_bottom"][late], rtol=1e-9)


def test_resume_refuses_a_state_of_other_settings(tmp_path, monkeypatch):
    scene = get_scene("bed")
    params = scene.resolve({"n_particles": 300, "np": 2}, profile="smoke")
    states = tmp_path / "states" / "x"
    states.mkdir(parents=True)
    (states / "state.json").write_text(json.dumps({
        "parameters": {**params, "youngs_modulus": 5e7, "end_time": 9.0},
        "restart_time_s": 1.0, "n_ranks": 2}))
    (states / f"{bed_state.RESTART_PREFIX}processor0.tar.xz").write_bytes(b"")
    found, misses = restore.find_state([tmp_path / "states"], params)
    assert found is None and misses == ["youngs_modulus: 50000000.0 -> 100000000.0"]
    # only the settings that decide the dynamics count: end_time may differ
    (states / "state.json").write_text(json.dumps({
        "parameters": {**params, "end_time": 9.0}, "restart_time_s": 1.0, "n_ranks": 2}))
    assert restore.find_state([tmp_path / "states"], {**params, "end_time": 2.0})[0] \
        == states
    # but a state past the end asked for is not resumed (0.01 s here)
    assert restore.find_state([tmp_path / "states"], params)[0] is None


def test_resume_with_other_dynamics_is_refused_unless_switched(tmp_path, monkeypatch):
    """Resuming a run with another gas step used to continue silently with a mix of two
    computations; now it is refused (exit 2, nothing touched) unless the setting is named
    with --switch-setting: then it changes from the restart time on, on record in the
    case and in a state saved from it."""
    out = tmp_path / "bed"
    assert _bed(out, 0.008) == 0
    case = out / "u2umf" / "case"
    dt0 = _params(case)["dt"]
    control = (case / "system" / "controlDict").read_text()
    assert _bed(out, 0.012, "--resume", "--set", "dt=4e-5") == 2
    assert _params(case)["dt"] == dt0 and not bed_state.read_changes(case)
    assert (case / "system" / "controlDict").read_text() == control
    assert _bed(out, 0.012, "--set", "dt=4e-5", "--switch-setting", "dt") == 2  # no --resume
    assert _bed(out, 0.012, "--resume", "--switch-setting", "end_time") == 2  # not dynamics
    assert _bed(out, 0.012, "--resume", "--switch-setting", "bogus") == 2
    assert _bed(out, 0.012, "--resume", "--set", "dt=4e-5", "--switch-setting", "dt") == 0
    [change] = bed_state.read_changes(case)
    assert change["at_s"] == pytest.approx(0.008) and change["changed"] == {"dt": [dt0, 4e-5]}
    assert _params(case)["dt"] == 4e-5
    log = (case / "log.DPMFoam").read_text()
    assert "Time = 0.00804" in log and "Time = 0.00802" not in log
    assert read_series(case)["time"][-1] == pytest.approx(0.012)
    monkeypatch.setattr(fold, "BLOCK_S", 0.004)
    states = tmp_path / "states" / "small"
    assert main(["bed-state", "save", str(case), "--to", str(states)]) == 0
    state = json.loads((states / "state.json").read_text())
    assert state["settings_changes"] == [change] == bed_state.read_changes(states)
    # a fresh machine starting another velocity from that state: found only with the
    # velocity named as switched, its change recorded after the state's own
    other = tmp_path / "other"
    monkeypatch.setenv(bed_state.STATE_ENV, str(tmp_path / "states"))
    monkeypatch.setenv("DPMVAL_CACHE", str(tmp_path / "fresh-cache"))
    slower = ("--set", "dt=4e-5", "--u-umf", "1.5")
    assert _bed(other, 0.014, "--resume", *slower) == 0  # no state fits: from rest
    assert not bed_state.read_changes(other / "u1.5umf" / "case")
    shutil.rmtree(other)
    assert _bed(other, 0.014, "--resume", *slower, "--switch-setting", "u_over_umf") == 0
    moved = other / "u1.5umf" / "case"
    first, second = bed_state.read_changes(moved)
    assert first == change and second["at_s"] == pytest.approx(0.012)
    assert second["changed"] == {"u_over_umf": [2.0, 1.5]}
    log = (moved / "log.DPMFoam").read_text()
    assert "Time = 0.01204" in log and "Time = 0.00004" not in log
