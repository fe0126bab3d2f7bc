"""The bed scene's refdem backend: the same parameters, the same reduced store, a key of
its own, an exact restart (no DPMFoam run: the comparisons are test_refdem_cfd.py's)."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from dpmval.execution.key import rendered_key
from dpmval.execution.refdem_bed import STATE_DIR, STATE_FILE, run_bed_case
from dpmval.report.load.reference import load_codes, load_references
from dpmval.report.reference_checks import codes_check
from dpmval.scenes.bed.reduce import read_pressure, read_series, snapshot_files
from dpmval.scenes.bed.scene import BedScene

# the paper's bed at the quick profile's settings, 4 steps, a snapshot every 2
SHORT = {"end_time": 8e-5, "write_interval": 4e-5, "particle_store_interval": 4e-5,
         "np": 1, "u_over_umf": 2.0}


def _params(**over):
    return BedScene().resolve({**SHORT, **over}, profile="quick")


def test_bed_command_runs_refdem_into_the_bed_store(tmp_path: Path) -> None:
    """``dpmval bed --backend refdem`` (the CLI): the bed's outputs from the same store a
    DPMFoam run leaves (series rows and snapshots at the write times, the probes every
    step, the budget), the summary written, the backend recorded."""
    from dpmval.cli import main

    out = tmp_path / "bed"
    rc = main(["bed", "--profile", "quick", "--backend", "refdem", "--out", str(out),
               "--u-umf", "2.0", *[f"--set={k}={v}" for k, v in SHORT.items()
                                   if k != "u_over_umf"]])
    assert rc == 0
    case = out / "u2umf-refdem" / "case"   # beside a DPMFoam run's u2umf, not over it
    series = read_series(case)
    assert np.allclose(series["time"], [4e-5, 8e-5])
    assert len(snapshot_files(case)) == 2
    p = read_pressure(case)
    assert len(p["time"]) == 4 and np.all(p["p_top"] == 0.0) and np.all(p["p_bottom"] > 0)
    assert (case / "reduced" / "coupling.csv").is_file()
    with open(out / "bed_summary.csv", encoding="utf-8") as fh:
        (row,) = list(csv.DictReader(fh))
    assert row["label"] == "u2umf-refdem" and row["backend"] == "refdem"
    # the report's code-to-code row finds it and sets it against the shipped 2.0 Umf
    # reference state: n/a (neither window is decided), both sides and every column named
    codes = load_codes(out, load_references())
    assert codes["refdem_case"] == str(case)
    check = codes_check(codes)
    assert check.status == "n/a" and check.measured == "windows not decided"
    assert "A refdem to 0.00 s" in check.detail and "B DPMFoam to 4.63 s" in check.detail
    assert check.detail.count("(n/a)") == 8
    empty = codes_check(load_codes(tmp_path / "nothing", load_references()))
    assert empty.status == "n/a" and "missing: refdem's run" in empty.detail
    with np.load(case / STATE_DIR / STATE_FILE) as z:
        assert int(z["steps"]) == 4


def test_refdem_results_have_their_own_key(tmp_path: Path) -> None:
    """A refdem bed result is cached under a key of its own (its code's digest), a DPMFoam
    one under the key it always had."""
    scene = BedScene()
    params = _params()
    case = scene.render(params, tmp_path / "case")
    foam = rendered_key(case, scene, 1, "openfoam")
    ref = rendered_key(case, scene, 1, "refdem")
    assert foam != ref
    assert scene.key_suffix("openfoam") == ""


def test_a_fresh_process_finds_the_refdem_backend(tmp_path: Path) -> None:
    """The key of a refdem bed case in a process that has imported nothing of the
    adapter (as `dpmval bed --backend refdem` is: its imports are lazy): the adapter is
    loaded by the key, not left to whoever imported it first (this module does)."""
    import subprocess
    import sys

    code = ("import sys; from pathlib import Path\n"
            "from dpmval.execution.key import rendered_key\n"
            "from dpmval.scenes.bed.scene import BedScene\n"
            "s = BedScene(); p = s.resolve({'np': 1}, profile='quick')\n"
            "print(rendered_key(s.render(p, Path(sys.argv[1])), s, 1, 'refdem'))\n")
    run = subprocess.run([sys.executable, "-c", code, str(tmp_path / "case")],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-2000:]
    assert len(run.stdout.strip()) == 64, run.stdout


def test_resume_is_exact(tmp_path: Path) -> None:
    """Interrupted after its first snapshot and resumed, the run ends in the state of an
    uninterrupted one, bit for bit."""
    scene = BedScene()
    full = scene.render(_params(), tmp_path / "full")
    run_bed_case(full, _params(), progress=False)
    part = scene.render(_params(), tmp_path / "part")
    run_bed_case(part, _params(end_time=4e-5), progress=False)
    run_bed_case(part, _params(), resume=True, progress=False)
    with np.load(full / STATE_DIR / STATE_FILE) as a, np.load(part / STATE_DIR / STATE_FILE) as b:
        for k in a.files:
            assert np.array_equal(a[k], b[k]), k
    assert np.array_equal(read_series(full)["E_tot_J"], read_series(part)["E_tot_J"])


def _refdem_bed(out: Path, end: float, *extra: str) -> int:
    from dpmval.cli import main

    sets = [f"--set={k}={v}" for k, v in {**SHORT, "end_time": end}.items()
            if k != "u_over_umf"]
    return main(["bed", "--profile", "quick", "--backend", "refdem", "--out", str(out),
                 "--u-umf", "2.0", *sets, *extra])


def test_a_saved_refdem_state_resumes_on_a_fresh_machine_exactly(tmp_path: Path,
                                                                 monkeypatch, capsys) -> None:
    """``bed-state save`` of a refdem case commits its restart (``restart-refdem.tar.xz``,
    ``"backend": "refdem"``); it verifies to the last byte; on a "fresh machine" (no case,
    another result cache) ``--resume`` finds it and ends in the state of an uninterrupted
    run, bit for bit. The two codes' states stay apart: a DPMFoam run never resumes from
    it, it is never saved over a DPMFoam run's state, and the report never takes it for a
    velocity's reference run."""
    import shutil

    from dpmval.cli import main
    from dpmval.report.load import reference
    from dpmval.scenes.bed import restore
    from dpmval.scenes.bed.state import RESTORED_FILE, read_state, reference_root

    monkeypatch.setenv("DPMVAL_CACHE", str(tmp_path / "cache-a"))
    assert _refdem_bed(tmp_path / "whole", 8e-5) == 0
    assert _refdem_bed(tmp_path / "part", 4e-5) == 0
    part = tmp_path / "part" / "u2umf-refdem" / "case"
    states = tmp_path / "states"
    dest = states / "bed-u2umf-refdem"
    assert main(["bed-state", "save", str(part), "--to", str(dest), "--note", "t"]) == 0
    state = read_state(dest)
    assert state["backend"] == "refdem" and state["restart_time_s"] == 4e-5
    assert state["openfoam"] == "not used (refdem)"
    assert sorted(p.name for p in dest.glob("restart-*")) == ["restart-refdem.tar.xz"]
    assert main(["bed-state", "verify", "--deep", str(dest)]) == 0
    # an archive holding another time's restart does not restore (whatever the manifest)
    import tarfile

    from dpmval.scenes.bed.verify import restorable_problems

    odd = tmp_path / "odd"
    shutil.copytree(dest, odd)
    with tarfile.open(odd / "restart-refdem.tar.xz", "w:xz") as tar:
        tar.add(tmp_path / "whole" / "u2umf-refdem" / "case" / STATE_DIR / STATE_FILE,
                arcname=f"{STATE_DIR}/{STATE_FILE}")
    assert restorable_problems(odd) == [("restart-refdem.tar.xz", "its refdem/state.npz is "
                                         "at t = 8e-05 s, not the restart time 4e-05 s")]
    # a DPMFoam run of the same settings does not see it; the report does not take it
    params = _params()
    assert restore.find_states([states], params)[0] == []
    assert [t for t, _ in restore.find_states([states], params, backend="refdem")[0]] \
        == [4e-5]
    assert reference.find_states([states]) == {}
    # nor is it written over a DPMFoam run's state
    foam = states / "bed-u2umf"
    shutil.copytree(reference_root() / "bed-u2umf", foam)
    capsys.readouterr()
    assert main(["bed-state", "save", str(part), "--to", str(foam)]) == 2
    assert "refdem run's state (it holds a DPMFoam run's" in capsys.readouterr().err
    shutil.rmtree(foam)
    # nor does a refdem run resume from a DPMFoam state named with --state (one line, 2)
    assert _refdem_bed(tmp_path / "other", 8e-5, "--resume", "--state",
                       str(reference_root() / "bed-u2umf")) == 2
    assert "a state of a refdem run (this one is of a DPMFoam run)" in capsys.readouterr().err
    assert not (tmp_path / "other").exists()
    # a fresh machine: the case and its cache gone
    shutil.rmtree(tmp_path / "part")
    monkeypatch.setenv("DPMVAL_CACHE", str(tmp_path / "cache-b"))
    monkeypatch.setenv("DPMVAL_STATE_DIR", str(states))
    assert _refdem_bed(tmp_path / "part", 8e-5, "--resume") == 0
    assert (part / RESTORED_FILE).is_file()
    assert not (part / "constant" / "polyMesh" / "faces").is_file()  # no mesh: not needed
    whole = tmp_path / "whole" / "u2umf-refdem" / "case"
    with np.load(whole / STATE_DIR / STATE_FILE) as a, np.load(part / STATE_DIR / STATE_FILE) as b:
        assert a.files == b.files
        for k in a.files:
            assert np.array_equal(a[k], b[k]), k
    sw, sp = read_series(whole), read_series(part)
    for col in ("time", "mean_height_m", "E_kin_J", "E_tot_J"):
        assert np.array_equal(sw[col], sp[col]), col


def test_a_refdem_run_stops_on_the_same_rule(tmp_path: Path) -> None:
    """``stop_window_s`` on refdem: checked where DPMFoam's segments would end, the run
    stops at the first at which its window is stationary and that long (a fixed bed: as
    soon as MSER-5 has its 40 samples: 40 writes of 4e-5 s)."""
    from dpmval.scenes.bed.collect import read_stopped

    params = _params(fixed_bed=True, end_time=4e-3, segment_time=4e-4, stop_window_s=1.2e-3)
    case = BedScene().render(params, tmp_path / "case")
    run_bed_case(case, params, progress=False)
    assert read_series(case)["time"][-1] == pytest.approx(1.6e-3)
    with np.load(case / STATE_DIR / STATE_FILE) as z:
        assert int(z["steps"]) == round(1.6e-3 / params["dt"])  # not end_time's
    assert read_stopped(case)["at_s"] == pytest.approx(1.6e-3)
