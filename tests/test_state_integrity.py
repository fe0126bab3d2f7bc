"""The shipped states and packings are verified on every read and written atomically.

Faults injected for real: bytes cut off or altered in a copy of the shipped reference
state, a ``bed-state save`` killed with SIGKILL at points spread over its run, a real
small file system (tmpfs) filled while a save writes. Each checks the one line the user
sees, the exit code, that nothing was rendered or started, and that the previous state
still verifies. Table: docs/faults.md.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from dpmval.cli import main
from dpmval.manifest import MANIFEST, CorruptData, problems, read_manifest, write_manifest
from dpmval.outdir import (
    appended_text,
    recover_dir,
    repair_appended,
    replace_dir,
)
from dpmval.report.load import reference as load_ref
from dpmval.scenes import get_scene
from dpmval.scenes.bed import restore
from dpmval.scenes.bed import state as bed_state
from dpmval.scenes.bed.reduce import read_series
from dpmval.scenes.bed.verify import restorable_problems, state_problems
from tests.test_bed_state import SMALL
from tests.test_faults import (
    DPMVAL,
    _assert_none_left,
    _env,
    _one_line,
    small_disk,  # noqa: F401 - a fixture: a 12 MB tmpfs
)

SHIPPED = bed_state.reference_root() / bed_state.REFERENCE_BED
# the documented command that continues the reference run (docs/bed.md)
REFERENCE_RESUME = ["bed", "--profile", "paper", "--u-umf", "2", "--np", "2",
                    "--set", "youngs_modulus=1e7", "--set", "wall_youngs_modulus=1e7",
                    "--set", "collision_resolution_steps=6", "--set", "dt=5e-5",
                    "--set", "end_time=6.0", "--set", "average_start=1.0",
                    "--set", "field_average=false", "--resume", "--no-progress"]


def _copy_shipped(dest: Path) -> Path:
    shutil.copytree(SHIPPED, dest)
    return dest


def _truncate(path: Path, size: int) -> None:
    with open(path, "r+b") as fh:
        fh.truncate(size)


# -- the manifest --------------------------------------------------------------------------

def test_manifest_names_what_is_wrong_with_each_file(tmp_path):
    root = tmp_path / "f"
    (root / "sub").mkdir(parents=True)
    (root / "a.bin").write_bytes(b"a" * 1000)
    (root / "sub" / "b.csv").write_text("x\n1\n")
    (root / "c.txt").write_text("keep")
    write_manifest(root / MANIFEST, root, ["a.bin", "sub/b.csv", "c.txt"])
    listed = read_manifest(root / MANIFEST)
    assert problems(root, listed) == []
    _truncate(root / "a.bin", 100)
    (root / "sub" / "b.csv").write_text("x\n2\n")  # same size, other bytes
    (root / "c.txt").unlink()
    assert problems(root, listed, unlisted=["stray.npz"]) == [
        ("a.bin", "truncated (100 bytes, the manifest says 1000)"),
        ("c.txt", "missing (the manifest lists 4 bytes)"),
        ("sub/b.csv", "SHA-256 differs from the manifest (same size: altered or damaged)"),
        ("stray.npz", "not in the manifest (no save wrote it)")]
    (root / MANIFEST).write_text('{"files": {"a.bin": {"size": 3}}}')
    with pytest.raises(ValueError, match="unreadable"):
        read_manifest(root / MANIFEST)


# -- the shipped state: verified on every read ---------------------------------------------

def test_bed_state_verify_checks_the_shipped_states_and_packings(capsys):
    """What `make test` runs on the shipped data: every state and packing verifies
    against its manifest (and, --deep, restores: archives read to their end)."""
    assert main(["bed-state", "verify", "--deep"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert any(line.startswith("ok ") and str(SHIPPED) in line and "t = 4.63 s" in line
               and "restores" in line for line in out), out
    assert any(line.startswith("ok ") and "packings" in line for line in out), out
    assert not any(line.startswith("FAILED") for line in out)
    assert state_problems(SHIPPED) == [] and restorable_problems(SHIPPED) == []


def test_verify_names_the_damaged_file_of_a_copy(tmp_path, capsys):
    states = tmp_path / "states"
    copy = _copy_shipped(states / "bed-u2umf")
    assert main(["bed-state", "verify", str(copy)]) == 0
    _truncate(copy / "restart-processor0.tar.xz", 100_000)
    capsys.readouterr()
    assert main(["bed-state", "verify", str(states)]) == 3
    out, err = capsys.readouterr()
    assert out.strip() == (f"FAILED  {copy}/restart-processor0.tar.xz: truncated (100000 "
                           "bytes, the manifest says 1891200)")
    assert err.strip() == "dpmval: 1 of 1 saved states and packings do not verify"
    # the folded store alone (what the report reads) still verifies; --deep says why
    # a restore would fail even without a manifest
    assert state_problems(copy, restart=False) == []
    (copy / MANIFEST).unlink()
    [(name, what)] = restorable_problems(copy)
    assert name == "restart-processor0.tar.xz" and what.startswith("does not read to its end")
    assert main(["bed-state", "seal", str(copy)]) == 3  # a damaged state is not vouched for
    assert "restart-processor0.tar.xz: does not read to its end" in capsys.readouterr().err
    assert not (copy / MANIFEST).exists()


def test_resume_from_a_truncated_state_is_refused_in_one_line(tmp_path):
    """The issue's check: a state whose restart archive is cut to 100 kB, then the
    documented resume command: one line naming the file, exit 3, no traceback, nothing
    rendered, no solver started; it names the other matching state that verifies (the
    package's own, here) and uses it only when asked."""
    states = tmp_path / "states"
    copy = _copy_shipped(states / "bed-u2umf")  # found before the package's own
    _truncate(copy / "restart-processor0.tar.xz", 100_000)
    out = tmp_path / "runs" / "bed-ref"
    env = dict(_env(tmp_path / "cache"), DPMVAL_STATE_DIR=str(states))
    run = subprocess.run([*DPMVAL, *REFERENCE_RESUME, "--out", str(out)], env=env,
                         capture_output=True, text=True, timeout=600)
    assert run.returncode == 3, run.stderr
    line = _one_line(run.stderr, "dpmval: ")
    assert line.startswith(f"dpmval: CorruptData: {copy}/restart-processor0.tar.xz: "
                           "truncated (100000 bytes, the manifest says 1891200); "
                           "nothing was started; another saved state of these settings "
                           f"verifies: {SHIPPED} (t = 4.63 s): add --state {SHIPPED}"), line
    assert not (out / "u2umf").exists() and not any(out.parent.rglob("log.*"))
    _assert_none_left(tmp_path)


def test_choose_state_names_an_alternative_or_none(tmp_path):
    scene = get_scene("bed")
    params = scene.resolve({"n_particles": 300, "np": 2}, profile="smoke")
    params = {**params, "end_time": 1.0}
    roots = [tmp_path / "a", tmp_path / "b"]
    for root, t in zip(roots, (0.5, 0.25), strict=True):
        d = root / "s"
        (d / "reduced").mkdir(parents=True)
        (d / "state.json").write_text(json.dumps({"parameters": params,
                                                  "restart_time_s": t, "n_ranks": 2}))
        for i in (0, 1):
            (d / f"restart-processor{i}.tar.xz").write_bytes(b"x" * 10)
        bed_state_manifest = d / MANIFEST
        write_manifest(bed_state_manifest, d, [p.relative_to(d).as_posix()
                                               for p in d.rglob("*") if p.is_file()])
    newest, older = roots[0] / "s", roots[1] / "s"
    assert restore.choose_state(roots, params) == (newest, [])
    (newest / "restart-processor1.tar.xz").unlink()
    with pytest.raises(CorruptData) as exc:
        restore.choose_state(roots, params)
    assert str(exc.value) == (
        f"{newest}/restart-processor1.tar.xz: missing (the manifest lists 10 bytes); "
        f"nothing was started; another saved state of these settings verifies: {older} "
        f"(t = 0.25 s): add --state {older} to resume from it")
    assert restore.choose_state(roots, params, explicit=older) == (older, [])
    # every archive gone (a damaged clone, a wheel's copy): still refused, never skipped
    # for a run from rest
    (newest / "restart-processor0.tar.xz").unlink()
    with pytest.raises(CorruptData, match=r"restart-processor0\.tar\.xz: missing"):
        restore.choose_state(roots, params)
    (older / "reduced" / "extra.csv").write_text("t\n")
    with pytest.raises(CorruptData, match="no other saved state of these settings verifies"):
        restore.choose_state(roots, params)
    with pytest.raises(CorruptData, match=r"extra\.csv: not in the manifest"):
        restore.choose_state(roots, params, explicit=older)


def test_the_report_refuses_a_damaged_reference_store(tmp_path, capsys, monkeypatch):
    """The report reads the folded store: a snapshot cut short is refused in one line
    (exit 3) and nothing is rendered; the restart archives are not needed (a wheel
    leaves them out)."""
    root = tmp_path / "ref"
    copy = _copy_shipped(root / bed_state.REFERENCE_BED)
    for archive in bed_state.restart_archives(copy):
        archive.unlink()
    monkeypatch.setattr(load_ref, "reference_root", lambda: root)
    assert load_ref.load_reference() is not None  # the store verifies without the archives
    snap = copy / "reduced" / "snap" / "2.npz"
    _truncate(snap, snap.stat().st_size // 2)
    (tmp_path / "results").mkdir()
    reports = tmp_path / "reports"
    assert main(["report", "--results", str(tmp_path / "results"), "--out", str(reports),
                 "--no-pdf"]) == 3
    err = capsys.readouterr().err
    line = _one_line(err, "dpmval: ")
    assert line.startswith(f"dpmval: CorruptData: {snap}: truncated ("), line
    assert not (reports / "index.html").exists()


# -- writing: atomic ------------------------------------------------------------------------

def test_replace_dir_swaps_in_one_step_and_a_cut_fallback_is_recovered(tmp_path):
    new, dest = tmp_path / ".d.tmp", tmp_path / "d"
    new.mkdir()
    (new / "v").write_text("2")
    assert replace_dir(new, dest) is None and (dest / "v").read_text() == "2"
    new.mkdir()
    (new / "v").write_text("3")
    old = replace_dir(new, dest)
    assert old == new and (old / "v").read_text() == "2" and (dest / "v").read_text() == "3"
    # the fallback (no RENAME_EXCHANGE) cut between its two renames: put back
    os.rename(dest, tmp_path / ".d.old-12345")
    assert recover_dir(dest) and (dest / "v").read_text() == "3"
    assert not recover_dir(dest)


def test_a_save_over_another_runs_state_is_refused(tmp_path, capsys):
    """`bed-state save CASE --to DIR` never puts a 1.5 Umf run's state over the 2.0 Umf
    one (nor one of other dynamics); the default folder is the run's own."""
    states = tmp_path / "states"
    ref = _copy_shipped(states / "bed-u2umf")
    params = dict(json.loads((ref / "case.json").read_text())["parameters"], u_over_umf=1.5)
    case = tmp_path / "runs" / "bed-u1.5" / "u1.5umf" / "case"
    (case / "reduced").mkdir(parents=True)
    (case / "case.json").write_text(json.dumps({"scene": "bed", "parameters": params}))
    (case / "reduced" / "series.csv").write_text("time\n")
    before = (ref / MANIFEST).read_bytes()
    assert main(["bed-state", "save", str(case), "--to", str(ref)]) == 2
    err = capsys.readouterr().err
    assert "a folder for this u1.5umf run's state (it holds the u2umf run's" in err
    assert "reference_runs/bed-u1.5umf" in err
    assert (ref / MANIFEST).read_bytes() == before and state_problems(ref) == []
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    assert main(["bed-state", "save", str(case), "--to", str(other)]) == 2
    assert "holds something else" in capsys.readouterr().err
    assert (other / "notes.txt").read_text() == "mine"


# -- the reducer's CSVs ---------------------------------------------------------------------

def test_a_partial_last_row_is_never_read_and_is_cut_on_repair(tmp_path):
    case = tmp_path / "case"
    path = case / "reduced" / "series.csv"
    path.parent.mkdir(parents=True)
    cols = "time,n_particles,mass_kg,mean_height_m,max_height_m,E_pot_J,E_kin_J,E_conv_J," \
           "E_gran_J,E_rot_J,E_tot_J"
    rows = [",".join([f"{t:g}"] + ["1.5"] * 10) for t in (0.001, 0.002)]
    whole = (cols + "\r\n" + "\r\n".join(rows) + "\r\n").encode()
    path.write_bytes(whole + b"0.003,1.5,1.5,0.0")  # cut mid-row: its last value is 0.0
    np.testing.assert_array_equal(read_series(case)["time"], [0.001, 0.002])
    assert appended_text(path).encode() == whole
    assert "dropped 17 bytes after its last whole row ('0.003,1.5,1.5,0.0')" \
        == repair_appended(path)
    assert path.read_bytes() == whole and repair_appended(path) is None
    path.write_bytes(whole + b"\0" * 300)  # what a lost node's file system leaves
    assert "dropped 300 bytes" in repair_appended(path) and path.read_bytes() == whole
    path.write_bytes(whole + b"0.003,1.5\r\n" + rows[1].encode() + b"\r\n")
    with pytest.raises(Exception, match="row 4 is damaged and whole rows follow it"):
        repair_appended(path)
    path.write_bytes(b"time,n_par")  # not even a header: removed, the next append writes one
    assert repair_appended(path) and not path.exists()


# -- a real save: killed, and on a full disk -----------------------------------------------

def _bed(out: Path, end: float, *extra: str) -> int:
    return main(["bed", "--profile", "smoke", "--out", str(out), *SMALL,
                 "--set", f"end_time={end}", "--set", "segment_time=0.01", *extra])


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    """A small 2-rank bed case at 16 ms and its state saved at 8 ms."""
    root = tmp_path_factory.mktemp("saved")
    with pytest.MonkeyPatch.context() as mp:  # module scope: the per-test cache is later
        mp.setenv("DPMVAL_CACHE", str(root / "cache"))
        out = root / "out"
        assert _bed(out, 0.008) == 0
        case = out / "u2umf" / "case"
        assert main(["bed-state", "save", str(case), "--to", str(root / "state-8ms")]) == 0
        assert _bed(out, 0.016, "--resume") == 0
    return case, root / "state-8ms"


def _t(state: Path) -> float:
    return json.loads((state / bed_state.STATE_FILE).read_text())["restart_time_s"]


def _leftovers(dest: Path) -> list[str]:
    return sorted(p.name for p in dest.parent.iterdir() if p.name.startswith(f".{dest.name}."))


def _temporaries(dest: Path) -> set[str]:
    return {p.name for p in dest.parent.glob(f".{dest.name}.tmp-*")}


def _kill_points(dest: Path, work: float) -> dict[str, object]:
    """When to SIGKILL a save: on the first sight of each of its steps (up to the new
    state swapped in), or at fractions of a whole save's measured ``work`` (seconds from
    its temporary appearing to its end; before that it is only starting Python)."""
    def tmp_has(pattern: str):
        return lambda: any(dest.parent.glob(f".{dest.name}.tmp-*/{pattern}"))

    def swapped() -> bool:
        try:
            return _t(dest) == 0.016
        except (OSError, ValueError):
            return False
    return {"temporary created": lambda: True,
            "folded store": tmp_has("reduced/series.csv"),
            "first restart archive": tmp_has("restart-*.tar.xz"),
            "new manifest": tmp_has(MANIFEST),
            "new state swapped in": swapped,
            **{f"{f:.0%} of its work": f * work for f in (0.2, 0.4, 0.6, 0.8, 0.9, 0.97)}}


def _start_save(save: list[str], dest: Path, env: dict[str, str]
                ) -> tuple[subprocess.Popen, float]:
    """A save into ``dest``, once its temporary is there (or it ended): (process, time)."""
    before = _temporaries(dest)
    proc = subprocess.Popen([*save, str(dest)], env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    while proc.poll() is None and not _temporaries(dest) - before:
        time.sleep(0.001)
    return proc, time.monotonic()


@pytest.mark.solver
def test_a_killed_save_leaves_the_previous_state_verifying(saved, tmp_path, capsys):
    """SIGKILL to `bed-state save` at each of its steps and at delays spread over its
    run: afterwards the folder holds the previous state or the new one, never a mix, and
    `bed-state verify` passes; the next save removes what the killed ones left."""
    case, state8 = saved
    dest = tmp_path / "states" / "small"
    save = [*DPMVAL, "bed-state", "save", str(case), "--to"]
    env = _env(tmp_path / "cache")
    timed, t0 = _start_save(save, tmp_path / "timed", env)
    assert timed.wait(600) == 0
    work = time.monotonic() - t0
    outcomes = []
    for point, when in _kill_points(dest, work).items():
        shutil.rmtree(dest, ignore_errors=True)
        shutil.copytree(state8, dest)
        before = _temporaries(dest)
        proc, t0 = _start_save(save, dest, env)
        while proc.poll() is None and not (when() if callable(when)
                                           else time.monotonic() - t0 >= when):
            time.sleep(0.001)
        proc.kill()
        proc.wait(60)
        capsys.readouterr()
        assert main(["bed-state", "verify", str(dest)]) == 0, (point, capsys.readouterr())
        assert _t(dest) in (0.008, 0.016), point
        outcomes.append((point, _t(dest), proc.returncode, sorted(_temporaries(dest) - before)))
    print(f"\na save's work: {work:.1f} s; kill point -> state time, exit, its temporary:")
    for o in outcomes:
        print(f"  {o[0]:>24}: t = {o[1]:g} s, rc {o[2]}, {o[3]}")
    cut = [o for o in outcomes if o[2] == -9 and o[1] == 0.008 and o[3]]
    assert len(cut) >= 4, outcomes  # killed mid-save, its own temporary left behind
    assert any(o[2] == -9 and o[1] == 0.016 for o in outcomes), outcomes  # after the swap
    assert main(["bed-state", "save", str(case), "--to", str(dest)]) == 0
    assert _t(dest) == 0.016 and _leftovers(dest) == []
    assert [d.name for d in bed_state.state_dirs([dest.parent])] == ["small"]  # one state
    assert main(["bed-state", "verify", str(dest), "--deep"]) == 0


@pytest.mark.solver
def test_a_full_disk_during_a_save_leaves_the_previous_state(saved, small_disk,  # noqa: F811
                                                              tmp_path):
    """The state's folder on a real 12 MB tmpfs, filled by another writer as soon as the
    save has started writing: exit 3 with the disk-full line, the previous state verifies
    and nothing half-written is left; once space is freed the same save succeeds."""
    case, state8 = saved
    dest = small_disk / "states" / "small"
    shutil.copytree(state8, dest)
    proc = subprocess.Popen([*DPMVAL, "bed-state", "save", str(case), "--to", str(dest)],
                            env=_env(tmp_path / "cache"), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    while proc.poll() is None and not any(dest.parent.glob(f".{dest.name}.tmp-*")):
        time.sleep(0.001)
    stop = threading.Event()
    ballast = small_disk / "ballast"

    def fill() -> None:
        with open(ballast, "wb", buffering=0) as fh:
            while not stop.is_set():
                try:
                    fh.write(b"\0" * 4096)
                except OSError:
                    time.sleep(0.001)

    filler = threading.Thread(target=fill, daemon=True)
    filler.start()
    try:
        _, err = proc.communicate(timeout=600)
    finally:
        stop.set()
        filler.join()
    assert proc.returncode == 3, err
    line = _one_line(err, "dpmval: no space left on device writing ")
    assert f"(file system {small_disk}: " in line, line
    assert line.endswith("the previous state is as it was (a save swaps the new one in "
                         "only once it verifies); once space is freed, rerun the same "
                         "command"), line
    assert state_problems(dest) == [] and _t(dest) == 0.008
    assert _leftovers(dest) == []  # the new state's temporary was removed
    ballast.unlink()
    assert main(["bed-state", "save", str(case), "--to", str(dest)]) == 0
    assert _t(dest) == 0.016 and state_problems(dest) == []


@pytest.mark.solver
def test_resume_uses_another_state_only_when_named(saved, tmp_path, capsys, monkeypatch):
    """The newest matching state damaged: `--resume` refuses it (exit 3, nothing
    rendered) and names the older one that verifies; `--state` that one resumes from
    its time and repeats the uninterrupted run."""
    case, state8 = saved
    states = tmp_path / "states"
    shutil.copytree(state8, states / "small-8ms")
    assert main(["bed-state", "save", str(case), "--to", str(states / "small-16ms")]) == 0
    archive = states / "small-16ms" / "restart-processor1.tar.xz"
    _truncate(archive, archive.stat().st_size - 1)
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
    assert _bed(out, 0.016, "--resume", "--state", str(states / "small-8ms")) == 0
    log = (out / "u2umf" / "case" / "log.DPMFoam").read_text()
    assert "Time = 0.00805" in log and "Time = 0.00795" not in log
    a, b = read_series(out / "u2umf" / "case"), read_series(case)
    np.testing.assert_array_equal(a["time"], b["time"])
    np.testing.assert_allclose(a["E_tot_J"], b["E_tot_J"], rtol=1e-9)
