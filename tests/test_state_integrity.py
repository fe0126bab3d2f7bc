"""The shipped states and packings are verified on every read and written atomically.

Faults injected for real: bytes cut off or altered in a copy of the shipped reference
state, another run's state in the way of a save, partial rows in a reduced CSV. Each
checks the one line the user sees, the exit code, and that nothing was rendered or
started. A save killed with SIGKILL or on a full disk is tested in test_bed_state.py,
from that file's small saved run. Table: docs/faults.md.
"""

from __future__ import annotations

import json
import os
import shutil
import tarfile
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
from tests.test_faults import (
    _assert_none_left,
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
    (root / "sub" / "b.csv").write_text("x\n1\n", encoding="utf-8")
    (root / "c.txt").write_text("keep", encoding="utf-8")
    write_manifest(root / MANIFEST, root, ["a.bin", "sub/b.csv", "c.txt"])
    listed = read_manifest(root / MANIFEST)
    assert problems(root, listed) == []
    _truncate(root / "a.bin", 100)
    (root / "sub" / "b.csv").write_text("x\n2\n", encoding="utf-8")  # same size, other bytes
    (root / "c.txt").unlink()
    assert problems(root, listed, unlisted=["stray.npz"]) == [
        ("a.bin", "truncated (100 bytes, the manifest says 1000)"),
        ("c.txt", "missing (the manifest lists 4 bytes)"),
        ("sub/b.csv", "SHA-256 differs from the manifest (same size: altered or damaged)"),
        ("stray.npz", "not in the manifest (no save wrote it)")]
    (root / MANIFEST).write_text('{"files": {"a.bin": {"size": 3}}}', encoding="utf-8")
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


def test_resume_from_a_truncated_state_is_refused_in_one_line(tmp_path, capsys, monkeypatch):
    """The issue's check: a state whose restart archive is cut to 100 kB, then the
    documented resume command: one line naming the file, exit 3, no traceback, nothing
    rendered, no solver started; it names the other matching state that verifies (the
    package's own, here) and uses it only when asked."""
    states = tmp_path / "states"
    copy = _copy_shipped(states / "bed-u2umf")  # found before the package's own
    _truncate(copy / "restart-processor0.tar.xz", 100_000)
    out = tmp_path / "runs" / "bed-ref"
    monkeypatch.setenv(bed_state.STATE_ENV, str(states))
    assert main([*REFERENCE_RESUME, "--out", str(out)]) == 3
    err = capsys.readouterr().err
    assert "Traceback" not in err, err
    line = _one_line(err, "dpmval: ")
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
                                                  "restart_time_s": t, "n_ranks": 2}),
                                                      encoding="utf-8")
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
    (older / "reduced" / "extra.csv").write_text("t\n", encoding="utf-8")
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
    monkeypatch.setenv(bed_state.STATE_ENV, str(root))  # the report's states: this root first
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
    (new / "v").write_text("2", encoding="utf-8")
    assert replace_dir(new, dest) is None and (dest / "v").read_text(encoding="utf-8") == "2"
    new.mkdir()
    (new / "v").write_text("3", encoding="utf-8")
    old = replace_dir(new, dest)
    assert old == new and (old / "v").read_text(encoding="utf-8") == "2"
    assert (dest / "v").read_text(encoding="utf-8") == "3"
    # the fallback (no RENAME_EXCHANGE) cut between its two renames: put back
    os.rename(dest, tmp_path / ".d.old-12345")
    assert recover_dir(dest) and (dest / "v").read_text(encoding="utf-8") == "3"
    assert not recover_dir(dest)


def test_a_save_over_another_runs_state_is_refused(tmp_path, capsys):
    """`bed-state save CASE --to DIR` never puts a 1.5 Umf run's state over the 2.0 Umf
    one (nor one of other dynamics); the default folder is the run's own."""
    states = tmp_path / "states"
    ref = _copy_shipped(states / "bed-u2umf")
    meta = json.loads((ref / "case.json").read_text(encoding="utf-8"))
    params = dict(meta["parameters"], u_over_umf=1.5)
    case = tmp_path / "runs" / "bed-u1.5" / "u1.5umf" / "case"
    (case / "reduced").mkdir(parents=True)
    (case / "case.json").write_text(json.dumps({"scene": "bed", "parameters": params}),
                                    encoding="utf-8")
    (case / "reduced" / "series.csv").write_text("time\n", encoding="utf-8")
    before = (ref / MANIFEST).read_bytes()
    assert main(["bed-state", "save", str(case), "--to", str(ref)]) == 2
    err = capsys.readouterr().err
    assert "a folder for this u1.5umf run's state (it holds the u2umf run's" in err
    assert "reference_runs/bed-u1.5umf" in err
    assert (ref / MANIFEST).read_bytes() == before and state_problems(ref) == []
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("mine", encoding="utf-8")
    assert main(["bed-state", "save", str(case), "--to", str(other)]) == 2
    assert "holds something else" in capsys.readouterr().err
    assert (other / "notes.txt").read_text(encoding="utf-8") == "mine"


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


# -- a switched velocity ------------------------------------------------------------------

def test_a_switched_velocity_reaches_the_restart_field(tmp_path):
    """DPMFoam takes the inlet velocity from the U.air of the time it restarts at (the
    first 1.5 Umf run, switched from the shipped 2.0 Umf state, ran on at 2.5 m/s): the
    switch rewrites that entry of the shipped restart's real (binary-format) field, and
    only it."""
    with tarfile.open(SHIPPED / "restart-processor0.tar.xz") as tar:
        member = next(m for m in tar.getmembers() if m.name.endswith("/U.air"))
        tar.extract(member, tmp_path, filter="data")
    (field,) = tmp_path.rglob("U.air")
    before = field.read_bytes()
    assert b"inletVelocity   uniform (0 0 2.5);" in before  # 2.0 Umf x 1.25 m/s
    params = {**get_scene("bed").spec.resolve({}), "u_over_umf": 1.5}
    assert params["umf"] == 1.25 and params["inlet_velocity"] is None
    assert restore.set_restart_inlet(tmp_path, params) == [field]
    after = field.read_bytes()
    assert after.replace(b"(0 0 1.875);", b"(0 0 2.5);") == before  # nothing else moved
    assert restore.set_restart_inlet(tmp_path, params) == []  # already there: untouched
    assert field.read_bytes() == after
