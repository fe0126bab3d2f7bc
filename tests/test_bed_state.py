"""A bed run's committed state: saved, restored on a "fresh machine", continued exactly."""

from __future__ import annotations

import json
import os
import shutil
import signal
import sys
import time
from types import SimpleNamespace

import numpy as np
import pytest

from dpmval.cli import main
from dpmval.manifest import MANIFEST
from dpmval.metrics import bed as bm
from dpmval.scenes import get_scene
from dpmval.scenes.bed import fold, restore
from dpmval.scenes.bed import state as bed_state
from dpmval.scenes.bed.collect import collect_bed
from dpmval.scenes.bed.reduce import read_pressure, read_pressure_blocks, read_series
from dpmval.scenes.bed.verify import state_problems
from tests.test_bed_solver import SMALL as SMALL_BED
from tests.test_faults import (
    _one_line,
    filled,
    small_disk,  # noqa: F401 - a fixture: a 12 MB tmpfs
)

pytestmark = pytest.mark.solver

# test_bed_solver's small bed on two ranks at 2 Umf, 2 ms per write (later flags win)
SMALL = [*SMALL_BED, "--set", "n_particles=300", "--set", "write_interval=0.002",
         "--set", "particle_store_interval=0.004", "--set", "collision_resolution_steps=6",
         "--set", "u_over_umf=2", "--np", "2"]


def _bed(out, end: float, *extra: str) -> int:
    return main(["bed", "--profile", "smoke", "--out", str(out), *SMALL,
                 "--set", f"end_time={end}", "--set", "segment_time=0.01", *extra])


def _params(case):
    return json.loads((case / "case.json").read_text(encoding="utf-8"))["parameters"]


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
                                                       for a, b in zip(t, p, strict=True)),
                                                           encoding="utf-8")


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


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    """The small 2-rank bed 0 -> 16 ms uninterrupted, and 0 -> 8 ms, its state saved, the
    case deleted and resumed from the state to 16 ms on a "fresh machine" (no case, no
    cache). Built once: this file's state tests (the kills and the full disk of a save
    among them) all start from it (pytest-xdist runs a file in one worker)."""
    root = tmp_path_factory.mktemp("small-run")
    whole, part, states = root / "whole", root / "part", root / "states"
    case = part / "u2umf" / "case"
    with pytest.MonkeyPatch.context() as mp:  # module scope: the per-test cache is later
        mp.setenv("DPMVAL_CACHE", str(root / "cache"))
        assert _bed(whole, 0.016) == 0
        assert _bed(part, 0.008) == 0
        mp.setattr(fold, "BLOCK_S", 0.004)
        assert main(["bed-state", "save", str(case), "--to", str(states / "small")]) == 0
        shutil.copytree(case, root / "at-8ms")
        shutil.rmtree(part)
        mp.setenv("DPMVAL_CACHE", str(root / "fresh-cache"))
        mp.setenv(bed_state.STATE_ENV, str(states))
        assert _bed(part, 0.016, "--resume") == 0
    return SimpleNamespace(whole=whole / "u2umf" / "case", at8=root / "at-8ms", case=case,
                           state=states / "small")


def test_saved_state_resumes_on_a_fresh_machine_exactly(small_run, monkeypatch):
    """Uninterrupted 0 -> 16 ms against 0 -> 8 ms, save, delete everything, resume to 16."""
    run = small_run
    state = json.loads((run.state / "state.json").read_text(encoding="utf-8"))
    assert state["restart_time_s"] == pytest.approx(0.008) and state["exact"] is True
    assert state["n_ranks"] == 2 and state["parameters"] == _params(run.at8)
    # the skeleton reads like a case: the same metrics as the case it came from
    params = _params(run.at8)
    monkeypatch.setattr(fold, "BLOCK_S", 0.004)
    a, _ = collect_bed(run.at8, params)
    b, _ = collect_bed(run.state, params)
    for key in ("mean_bed_height_m", "E_tot_J", "simulated_s", "particles_lost"):
        assert b[key] == pytest.approx(a[key], rel=1e-12), key
    assert b["pressure_drop_mean_Pa"] == pytest.approx(a["pressure_drop_mean_Pa"], rel=1e-9)
    # a new machine: no case, no cache; --resume found the state and continued from 8 ms
    case = run.case
    assert (case / bed_state.RESTORED_FILE).is_file()
    log = (case / "log.DPMFoam").read_text(encoding="utf-8")
    assert "Time = 0.00805" in log and "Time = 0.00795" not in log
    s_whole, s_part = read_series(run.whole), read_series(case)
    np.testing.assert_array_equal(s_part["time"], s_whole["time"])
    # an exact restart (binary fields, collision records) is the same computation: the
    # first snapshot after it (40 steps on) to 1e-12 (an approximate restart, the
    # tangential springs from zero, changes the contact forces from its first step);
    # later snapshots within DPMFoam's own run-to-run noise. Measured: once in a CI run
    # (24 Dec 2026, under load) the continuation left the uninterrupted run by 1.2e-8 at
    # 12 ms and 2.2e-7 at 16 ms, every row to 10 ms within 1e-9, while in 6 other runs,
    # loaded or not, the two agreed to every digit: v1912's trajectory depends on where
    # the heap puts its objects (docs/bed.md, the memory allocator), and a granular bed
    # amplifies any difference (an e-fold per ~1.4 ms here). 1e-5: the 2-rank tolerance
    # of tests/test_slurm.py.
    first = s_whole["time"] <= 0.010 + 1e-9
    assert first.sum() == 5  # 2..8 ms: the state's own rows, then 10 ms, the first after it
    for col in ("mean_height_m", "E_kin_J", "E_rot_J", "E_tot_J"):
        np.testing.assert_allclose(s_part[col][first], s_whole[col][first], rtol=1e-12,
                                   atol=1e-15, err_msg=col)
        np.testing.assert_allclose(s_part[col], s_whole[col], rtol=1e-5, atol=1e-15,
                                   err_msg=col)
    p_whole, p_part = read_pressure(run.whole), read_pressure(case)
    late = p_whole["time"] > 0.008 + 1e-9
    soon = p_whole["time"][late] <= 0.010 + 1e-9
    np.testing.assert_allclose(p_part["p_bottom"][p_part["time"] > 0.008 + 1e-9][soon],
                               p_whole["p_bottom"][late][soon], rtol=1e-12)
    np.testing.assert_allclose(p_part["p_bottom"][p_part["time"] > 0.008 + 1e-9],
                               p_whole["p_bottom"][late], rtol=1e-5)


def test_resume_refuses_a_state_of_other_settings(tmp_path, monkeypatch):
    scene = get_scene("bed")
    params = scene.resolve({"n_particles": 300, "np": 2}, profile="smoke")
    states = tmp_path / "states" / "x"
    states.mkdir(parents=True)
    (states / "state.json").write_text(json.dumps({
        "parameters": {**params, "youngs_modulus": 5e7, "end_time": 9.0},
        "restart_time_s": 1.0, "n_ranks": 2}), encoding="utf-8")
    (states / f"{bed_state.RESTART_PREFIX}processor0.tar.xz").write_bytes(b"")
    found, misses = restore.find_state([tmp_path / "states"], params)
    assert found is None and misses == ["youngs_modulus: 50000000.0 -> 100000000.0"]
    # only the settings that decide the dynamics count: end_time may differ
    (states / "state.json").write_text(json.dumps({
        "parameters": {**params, "end_time": 9.0}, "restart_time_s": 1.0, "n_ranks": 2}),
            encoding="utf-8")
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
    control = (case / "system" / "controlDict").read_text(encoding="utf-8")
    assert _bed(out, 0.012, "--resume", "--set", "dt=4e-5") == 2
    assert _params(case)["dt"] == dt0 and not bed_state.read_changes(case)
    assert (case / "system" / "controlDict").read_text(encoding="utf-8") == control
    assert _bed(out, 0.012, "--set", "dt=4e-5", "--switch-setting", "dt") == 2  # no --resume
    assert _bed(out, 0.012, "--resume", "--switch-setting", "end_time") == 2  # not dynamics
    assert _bed(out, 0.012, "--resume", "--switch-setting", "bogus") == 2
    assert _bed(out, 0.012, "--resume", "--set", "dt=4e-5", "--switch-setting", "dt") == 0
    [change] = bed_state.read_changes(case)
    assert change["at_s"] == pytest.approx(0.008) and change["changed"] == {"dt": [dt0, 4e-5]}
    assert _params(case)["dt"] == 4e-5
    log = (case / "log.DPMFoam").read_text(encoding="utf-8")
    assert "Time = 0.00804" in log and "Time = 0.00802" not in log
    assert read_series(case)["time"][-1] == pytest.approx(0.012)
    monkeypatch.setattr(fold, "BLOCK_S", 0.004)
    states = tmp_path / "states" / "small"
    assert main(["bed-state", "save", str(case), "--to", str(states)]) == 0
    state = json.loads((states / "state.json").read_text(encoding="utf-8"))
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
    log = (moved / "log.DPMFoam").read_text(encoding="utf-8")
    assert "Time = 0.01204" in log and "Time = 0.00004" not in log


# -- a save killed, on a full disk; a damaged newest state (issue 28; docs/faults.md) ------

def _t(state) -> float:
    return json.loads((state / bed_state.STATE_FILE).read_text(encoding="utf-8"))["restart_time_s"]


def _temporaries(dest) -> set[str]:
    return {p.name for p in dest.parent.glob(f".{dest.name}.tmp-*")}


def _leftovers(dest) -> list[str]:
    return sorted(p.name for p in dest.parent.iterdir() if p.name.startswith(f".{dest.name}."))


def _forked(argv: list[str], stderr=None) -> int:
    """``dpmval ARGV`` in a forked copy of this process, its pid: a process to kill like
    the CLI's, without a second Python start-up (3-4 s of CPU each)."""
    pid = os.fork()
    if pid == 0:  # the child: never returns into pytest
        rc = 3
        try:
            if stderr is not None:
                fd = os.open(stderr, os.O_WRONLY | os.O_CREAT | os.O_TRUNC)
                os.dup2(fd, 2)
                sys.stderr = open(2, "w", encoding="utf-8", buffering=1, closefd=False)  # noqa: SIM115
            rc = main(argv)
        except BaseException:  # noqa: BLE001 - whatever happens, the child exits here
            pass
        finally:
            sys.stderr.flush()  # os._exit flushes nothing
            os._exit(rc)
    return pid


def _ended(pid: int) -> int | None:
    """The exit code of a forked child once it ended (-N: killed by signal N), else None."""
    done, status = os.waitpid(pid, os.WNOHANG)
    return os.waitstatus_to_exitcode(status) if done else None


def _start_save(case, dest) -> tuple[int, float]:
    """A save into ``dest``, once its temporary is there (or it ended): (pid, time)."""
    before = _temporaries(dest)
    pid = _forked(["bed-state", "save", str(case), "--to", str(dest)])
    while not _temporaries(dest) - before:
        rc = _ended(pid)
        if rc is not None:
            return -1 - abs(rc), time.monotonic()  # ended already: no pid left to wait on
        time.sleep(0.001)
    return pid, time.monotonic()


def _kill_points(dest, work: float) -> dict[str, object]:
    """When to SIGKILL a save: at the first sight of each of its steps, up to the new
    state swapped in, and half-way through a whole save's measured ``work``."""
    def tmp_has(pattern: str):
        return lambda: any(dest.parent.glob(f".{dest.name}.tmp-*/{pattern}"))

    def swapped() -> bool:
        try:
            return _t(dest) == pytest.approx(0.016)
        except (OSError, ValueError):
            return False
    return {"temporary created": lambda: True,
            "folded store": tmp_has("reduced/series.csv"),
            "first restart archive": tmp_has("restart-*.tar.xz"),
            "new manifest": tmp_has(MANIFEST),
            "new state swapped in": swapped,
            "50% of its work": 0.5 * work}


def test_a_killed_save_leaves_the_previous_state_verifying(small_run, tmp_path, capsys):
    """SIGKILL to `bed-state save` at each of its steps and half-way through: afterwards
    the folder holds the previous state or the new one, never a mix, and `bed-state
    verify` passes; the next save removes what the killed ones left."""
    case, dest = small_run.case, tmp_path / "states" / "small"
    pid, t0 = _start_save(case, tmp_path / "timed")
    assert pid > 0
    while _ended(pid) is None:
        time.sleep(0.001)
    work = time.monotonic() - t0
    outcomes = []
    for point, when in _kill_points(dest, work).items():
        shutil.rmtree(dest, ignore_errors=True)
        shutil.copytree(small_run.state, dest)
        before = _temporaries(dest)
        pid, t0 = _start_save(case, dest)
        rc = None
        while pid > 0 and rc is None and not (when() if callable(when)
                                              else time.monotonic() - t0 >= when):
            time.sleep(0.001)
            rc = _ended(pid)
        if pid > 0 and rc is None:
            os.kill(pid, signal.SIGKILL)
            rc = os.waitstatus_to_exitcode(os.waitpid(pid, 0)[1])
        capsys.readouterr()
        assert main(["bed-state", "verify", str(dest)]) == 0, (point, capsys.readouterr())
        assert _t(dest) in (pytest.approx(0.008), pytest.approx(0.016)), point
        outcomes.append((point, _t(dest), rc, sorted(_temporaries(dest) - before)))
    print(f"\na save's work: {work:.2f} s; kill point -> state time, exit, its temporary:")
    for o in outcomes:
        print(f"  {o[0]:>22}: t = {o[1]:g} s, rc {o[2]}, {o[3]}")
    cut = [o for o in outcomes if o[2] == -9 and o[1] == pytest.approx(0.008) and o[3]]
    assert len(cut) >= 3, outcomes  # killed mid-save, its own temporary left behind
    assert any(o[2] == -9 and o[1] == pytest.approx(0.016) for o in outcomes), outcomes
    assert main(["bed-state", "save", str(case), "--to", str(dest)]) == 0
    assert _t(dest) == pytest.approx(0.016) and _leftovers(dest) == []
    assert [d.name for d in bed_state.state_dirs([dest.parent])] == ["small"]  # one state
    assert main(["bed-state", "verify", str(dest), "--deep"]) == 0


def test_a_full_disk_during_a_save_leaves_the_previous_state(small_run, small_disk,  # noqa: F811
                                                             tmp_path):
    """The state's folder on a real 12 MB tmpfs, filled by another writer as soon as the
    save has started writing: exit 3 with the disk-full line, the previous state verifies
    and nothing half-written is left; once space is freed the same save succeeds."""
    case, dest = small_run.case, small_disk / "states" / "small"
    shutil.copytree(small_run.state, dest)
    err = tmp_path / "stderr"
    pid = _forked(["bed-state", "save", str(case), "--to", str(dest)], stderr=err)
    while not _temporaries(dest) and _ended(pid) is None:
        time.sleep(0.001)
    ballast = small_disk / "ballast"
    with filled(ballast):
        rc = os.waitstatus_to_exitcode(os.waitpid(pid, 0)[1])
    text = err.read_text(encoding="utf-8")
    assert rc == 3, text
    line = _one_line(text, "dpmval: no space left on device writing ")
    assert f"(file system {small_disk}: " in line, line
    assert line.endswith("the previous state is as it was (a save swaps the new one in "
                         "only once it verifies); once space is freed, rerun the same "
                         "command"), line
    assert state_problems(dest) == [] and _t(dest) == pytest.approx(0.008)
    assert _leftovers(dest) == []  # the new state's temporary was removed
    ballast.unlink()
    assert main(["bed-state", "save", str(case), "--to", str(dest)]) == 0
    assert _t(dest) == pytest.approx(0.016) and state_problems(dest) == []


def test_resume_uses_another_state_only_when_named(small_run, tmp_path, capsys, monkeypatch):
    """The newest matching state damaged: `--resume` refuses it (exit 3, nothing
    rendered) and names the older one that verifies; `--state` that one resumes from
    its time and repeats the uninterrupted run (to 10 ms: what is checked is where it
    starts)."""
    states = tmp_path / "states"
    shutil.copytree(small_run.state, states / "small-8ms")
    assert main(["bed-state", "save", str(small_run.case), "--to",
                 str(states / "small-16ms")]) == 0
    archive = states / "small-16ms" / "restart-processor1.tar.xz"
    with open(archive, "r+b") as fh:
        fh.truncate(archive.stat().st_size - 1)
    monkeypatch.setenv(bed_state.STATE_ENV, str(states))
    out = tmp_path / "fresh"
    capsys.readouterr()
    assert _bed(out, 0.016, "--resume") == 3
    line = _one_line(capsys.readouterr().err, "dpmval: ")
    assert f"{archive}: truncated (" in line and \
        f"verifies: {states / 'small-8ms'} (t = 0.008 s): add --state" in line, line
    assert not (out / "u2umf").exists()
    assert _bed(out, 0.016, "--resume", "--state", str(states / "small-16ms")) == 3
    assert _bed(out, 0.016, "--state", str(states / "small-8ms")) == 2  # needs --resume
    assert _bed(out, 0.010, "--resume", "--state", str(states / "small-8ms")) == 0
    log = (out / "u2umf" / "case" / "log.DPMFoam").read_text(encoding="utf-8")
    assert "Time = 0.00805" in log and "Time = 0.00795" not in log
    a, b = read_series(out / "u2umf" / "case"), read_series(small_run.whole)
    n = len(a["time"])
    assert a["time"][-1] == pytest.approx(0.010)
    np.testing.assert_array_equal(a["time"], b["time"][:n])
    np.testing.assert_allclose(a["E_tot_J"], b["E_tot_J"][:n], rtol=1e-9)
