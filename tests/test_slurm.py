"""The executors on a real single-node SLURM and the real DPMFoam (never skipped).

The ``slurm`` fixture starts SLURM with tools/slurm-single-node (idempotent). Results
that come back through SLURM must be the ones a local run stores: same keys, same
metrics, same arrays.
"""

from __future__ import annotations

import json
import os
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

from dpmval.cache import ResultCache
from dpmval.cli import main
from dpmval.execution import CaseJob, Pending, get_executor
from dpmval.execution.local import LocalExecutor
from dpmval.execution.slurm import (
    SlurmError,
    SlurmExecutor,
    SlurmOptions,
    cancel,
    case_states,
    collect,
    load_record,
    time_to_seconds,
)
from dpmval.scenes import get_scene

pytestmark = pytest.mark.solver

ROOT = Path(__file__).resolve().parents[1]
# run-specific fields; everything else must match between local and SLURM. case_disk_MB
# counts the solver's log, whose timing lines ("ExecutionTime = 3.07 s") grow a digit when
# the machine is loaded: 161 bytes apart once beside the 2-rank reference run
VOLATILE = {"wall_s", "cached", "stored_at", "case_dir", "arrays", "segments",
            "case_disk_MB"}
SMALL_BED = {"n_particles": 200, "end_time": 1e-4, "write_interval": 5e-5}


@pytest.fixture(scope="session")
def slurm():
    """A running single-node SLURM (installed and started on first use)."""
    subprocess.run([str(ROOT / "tools" / "slurm-single-node")], check=True, timeout=900)
    out = subprocess.run(["sinfo", "-h", "-o", "%t"], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip(), "sinfo shows no node"
    return out.strip()


def _plain(value):
    """A value as the cache stores it (tuples -> lists, numpy -> Python)."""
    from dpmval.cache import _jsonable

    return json.loads(json.dumps(value, default=_jsonable))


def _same(a: dict, b: dict, rtol: float = 1e-5) -> None:
    """Same key, same metric names, same values (floats to ``rtol``: a 2-rank DPMFoam
    run sums particle contributions in a rank-order-dependent order)."""
    assert a["key"] == b["key"]
    pa, pb = (_plain({k: v for k, v in r.items() if k not in VOLATILE}) for r in (a, b))
    assert set(pa) == set(pb)
    for k in pa:
        va, vb = pa[k], pb[k]
        if isinstance(va, float) and isinstance(vb, float):
            assert va == pytest.approx(vb, rel=rtol, abs=1e-12, nan_ok=True), k
        else:
            assert va == vb, k
    assert set(a.get("arrays", {})) == set(b.get("arrays", {}))
    for k, arr in a.get("arrays", {}).items():
        arr, other = np.asarray(arr), np.asarray(b["arrays"][k])
        if arr.dtype.kind == "f":
            np.testing.assert_allclose(arr, other, rtol=rtol, atol=1e-12, err_msg=k)
        else:
            np.testing.assert_array_equal(arr, other, err_msg=k)


def _dpmfoam_in(case: Path) -> list[str]:
    out = subprocess.run(["ps", "-ww", "-eo", "pid,args"], capture_output=True, text=True).stdout
    return [line for line in out.splitlines()
            if str(case) in line and ("DPMFoam" in line or "mpirun" in line)]


def test_time_formats():
    assert time_to_seconds("30") == 1800
    assert time_to_seconds("1:30") == 90
    assert time_to_seconds("2:00:00") == 7200
    assert time_to_seconds("1-00:00:00") == 86400
    assert time_to_seconds("1-2") == 93600


def test_collision_sweep_as_one_array_no_wait_then_collect(tmp_path, slurm, capsys,
                                                           monkeypatch):
    cache_dir = tmp_path / "slurm-cache"
    monkeypatch.setenv("DPMVAL_CACHE", str(cache_dir))
    t0 = time.monotonic()
    assert main(["slurm", "submit", "collision", "--sweep", "impact_angle_deg=0,20,40",
                 "--out", str(tmp_path / "cases"), "--record-dir", str(tmp_path / "rec"),
                 "--no-wait", "--time-limit", "10"]) == 0
    record = Path(capsys.readouterr().out.strip().splitlines()[-1])
    _, data = load_record(record)
    assert len(data["arrays"]) == 1 and len(data["cases"]) == 3  # one array, 3 tasks
    assert main(["collect", str(record), "--json", str(tmp_path / "r.json"),
                 "--no-progress"]) == 0
    latency = time.monotonic() - t0
    capsys.readouterr()
    from_slurm = collect(record, progress=False)
    assert [r["parameters"]["impact_angle_deg"] for r in from_slurm] == [0.0, 20.0, 40.0]
    assert len(json.loads((tmp_path / "r.json").read_text(encoding="utf-8"))) == 3

    scene = get_scene("collision")
    jobs = [CaseJob("collision", scene.resolve({"impact_angle_deg": a}),
                    tmp_path / "local" / f"a{a}") for a in (0, 20, 40)]
    t1 = time.monotonic()
    local = LocalExecutor(cache=ResultCache(tmp_path / "local-cache"), progress=False,
                          max_cores=2).run(jobs)
    local_s = time.monotonic() - t1
    for a, b in zip(from_slurm, local, strict=True):
        _same(a, b)
    print(f"\nslurm array of 3 collision cases, submit->results {latency:.1f} s; "
          f"local (2 cores) {local_s:.1f} s")
    # resubmitting the same sweep submits nothing: every case is a cache hit
    ex = SlurmExecutor(cache=ResultCache(cache_dir), progress=False,
                       options=SlurmOptions(record_dir=tmp_path / "rec"))
    again = ex.run([CaseJob(j.scene, j.params, tmp_path / "again" / j.label) for j in jobs])
    _, data = load_record(ex.last_record)
    assert data["arrays"] == [] and all(r["cached"] for r in again)


def test_bed_on_two_ranks_matches_local(tmp_path, slurm):
    scene = get_scene("bed")
    params = scene.resolve({**SMALL_BED, "np": 2})
    slurm_ex = SlurmExecutor(cache=ResultCache(tmp_path / "sc"), progress=False,
                             options=SlurmOptions(record_dir=tmp_path / "rec", poll_s=1))
    t0 = time.monotonic()
    [remote] = slurm_ex.run([CaseJob("bed", params, tmp_path / "s" / "bed", np=2)])
    latency = time.monotonic() - t0
    [local] = LocalExecutor(cache=ResultCache(tmp_path / "lc"), progress=False).run(
        [CaseJob("bed", params, tmp_path / "l" / "bed", np=2)])
    _same(remote, local)
    assert remote["np"] == 2 and remote["n_particles_end"] == 200
    assert (tmp_path / "s" / "bed" / "processor1").is_dir()
    print(f"\nslurm 2-rank bed: submit->result {latency:.1f} s "
          f"(solver {remote['wall_s']:.1f} s)")


def test_cancel_leaves_no_solver_and_no_result(tmp_path, slurm):
    scene = get_scene("bed")
    params = scene.resolve({"n_particles": 200, "end_time": 10.0, "write_interval": 1.0,
                            "np": 2})
    cache = ResultCache(tmp_path / "cache")
    ex = SlurmExecutor(cache=cache, progress=False,
                       options=SlurmOptions(record_dir=tmp_path / "rec", wait=False))
    case = tmp_path / "long"
    with pytest.raises(Pending) as pending:
        ex.run([CaseJob("bed", params, case, np=2)])
    record = pending.value.record
    try:
        deadline = time.monotonic() + 180
        while not _dpmfoam_in(case):
            assert time.monotonic() < deadline, "DPMFoam never started under SLURM"
            time.sleep(0.5)
    finally:
        cancel(record)
    deadline = time.monotonic() + 30
    while _dpmfoam_in(case):
        assert time.monotonic() < deadline, f"left running: {_dpmfoam_in(case)}"
        time.sleep(0.5)
    _, data = load_record(record)
    [state] = case_states(record, data, cache)
    assert state["state"] == "failed"
    assert not any(cache.root.rglob("result.json"))
    with pytest.raises(SlurmError, match="no result"):
        collect(record, progress=False)


def test_long_run_splits_into_chained_jobs_that_resume(tmp_path, slurm):
    scene = get_scene("bed")
    # 600 steps written every 30: ~11 s on an idle 2-core machine (200 steps took 3.9 s),
    # so at least two 6 s segments even when idle, and at most ~10 under a 4x load
    params = scene.resolve({"n_particles": 200, "end_time": 0.012, "write_interval": 6e-4})
    cache = ResultCache(tmp_path / "cache")
    ex = SlurmExecutor(cache=cache, progress=False, options=SlurmOptions(
        record_dir=tmp_path / "rec", segments=12, time_limit="1", segment_margin_s=54,
        poll_s=1))
    [result] = ex.run([CaseJob("bed", params, tmp_path / "chain")])
    assert result["segments"] >= 2, result
    assert result["simulated_s"] == pytest.approx(0.012)
    assert result["n_particles_end"] == 200
    _, data = load_record(ex.last_record)
    assert len(data["arrays"][0]["job_ids"]) == 12
    # a later segment that finds the result cached exits at once: the whole chain is done
    # (one may be starting as the result lands, its status then "segment" for a moment)
    deadline = time.monotonic() + 60
    while not all(s["state"] == "done" for s in case_states(ex.last_record, data, cache)):
        assert time.monotonic() < deadline, case_states(ex.last_record, data, cache)
        time.sleep(1)


def test_get_executor_defaults_to_local_and_reads_options(tmp_path):
    import argparse

    from dpmval.execution import add_executor_options

    p = argparse.ArgumentParser()
    add_executor_options(p)
    assert isinstance(get_executor(p.parse_args([])), LocalExecutor)
    args = p.parse_args(["--executor", "slurm", "--partition", "debug", "--time-limit",
                         "2:00:00", "--account", "proj", "--segments", "3", "--no-wait"])
    ex = get_executor(args)
    assert isinstance(ex, SlurmExecutor)
    o = ex.options
    assert (o.partition, o.time_limit, o.account, o.segments, o.wait) == (
        "debug", "2:00:00", "proj", 3, False)
    assert isinstance(get_executor(argparse.Namespace()), LocalExecutor)


# -- every command that runs cases, on SLURM ------------------------------------------------

NO_CONTACT = {"gap": 1e-3, "end_time": 2e-4}  # 1 mm apart, 0.2 ms: collect() raises


def _slurm(tmp_path: Path, cache: Path) -> SlurmExecutor:
    return SlurmExecutor(cache=ResultCache(cache), progress=False,
                         options=SlurmOptions(record_dir=tmp_path / "rec", poll_s=1))


def test_run_each_returns_results_and_failures_in_order(tmp_path, slurm):
    """One array for both; the failing case is its own SlurmError (first line: the
    node's error, as a local run raises it), the good one a fresh result."""
    from dpmval.errors import HarnessError

    scene = get_scene("collision")
    params = (scene.resolve({}), scene.resolve(NO_CONTACT))

    def jobs(where: str) -> list[CaseJob]:
        return [CaseJob("collision", p, tmp_path / where / name)
                for p, name in zip(params, ("good", "bad"), strict=True)]

    ex = _slurm(tmp_path, tmp_path / "sc")
    t0 = time.monotonic()
    good, bad = ex.run_each(jobs("s"))
    latency = time.monotonic() - t0
    _, data = load_record(ex.last_record)
    assert len(data["arrays"]) == 1 and len(data["cases"]) == 2
    assert isinstance(bad, SlurmError) and isinstance(bad, HarnessError)
    first, *rest = str(bad).splitlines()
    assert first.startswith(f"{(tmp_path / 's' / 'bad').resolve()}: no contact by end_time")
    assert "[SLURM task bad, log " in rest[0]
    assert isinstance(good, dict) and not good["cached"] and good["impulse_Ns"] > 0

    lgood, lbad = LocalExecutor(cache=ResultCache(tmp_path / "lc"), progress=False,
                                max_cores=2).run_each(jobs("l"))
    _same(good, lgood)
    assert type(lbad) is HarnessError
    assert str(lbad).replace("/l/", "/s/") == first
    # run() still raises, naming what failed; the good case is now a cache hit
    with pytest.raises(SlurmError, match=r"1 of 2 case\(s\) have no result:\n  bad: "
                                         r"HarnessError: .*no contact"):
        ex.run(jobs("s2"))
    _, data = load_record(ex.last_record)
    assert [c["cached"] for c in data["cases"]] == [True, False]
    print(f"\nslurm run_each of 2 collision cases (1 failing): {latency:.1f} s")


def test_ergun_settle_and_point_on_slurm_match_local(tmp_path, slurm):
    """The ergun test profile's first pieces: the DPMFoam pre-settle and one fixed-bed
    point, here and on SLURM from the same refdem packing: same keys, same Δp."""
    from dpmval.suites import ergun_points as es

    prof = es.PROFILES["test"]
    packings = tmp_path / "packings"  # the refdem packing (settled here once) for both
    t0 = time.monotonic()
    here = es.setup_sweep(prof, tmp_path / "l", cache_root=packings)
    local_s = time.monotonic() - t0
    ex = _slurm(tmp_path, tmp_path / "sc")
    t0 = time.monotonic()
    there = es.setup_sweep(prof, tmp_path / "s", cache_root=packings, executor=ex)
    slurm_s = time.monotonic() - t0
    assert there.settle.key == here.settle.key and not there.settle.cached
    for k in ("v_rms_end_m_s", "ke_end_J", "ke_max_J", "simulated_s", "positions_file"):
        assert getattr(there.settle, k) == getattr(here.settle, k), k
    assert there.packed.voidage == here.packed.voidage

    u = round(prof.u_over_umf[0] * prof.umf, 6)
    p_here = es.run_point(here, u, "fixed", tmp_path / "l")
    p_there = es.run_point(there, u, "fixed", tmp_path / "s", executor=ex)
    assert not p_there.cached and p_there.dp > 0
    for k in ("dp", "dp_std", "dp_sem", "simulated_s"):
        assert getattr(p_there, k) == getattr(p_here, k), k
    assert p_there.window == p_here.window

    def keys(root: Path) -> set[str]:
        return {json.loads(p.read_text(encoding="utf-8"))["key"] for p in root.rglob("result.json")}

    local_keys = keys(Path(os.environ["DPMVAL_CACHE"]))
    assert len(local_keys) == 2 and keys(tmp_path / "sc") == local_keys
    print(f"\nergun settle (+ refdem packing) here {local_s:.1f} s, on slurm {slurm_s:.1f} s")


def _stress(out: Path, *extra: str) -> list[dict[str, str]]:
    import csv

    argv = ["stress", "collision", "--sweeps", "collision_crs_E", "--values",
            "youngs_modulus=5e10", "--values", "collision_resolution_steps=1,12",
            "--out", str(out), *extra]
    assert main(argv) == 0
    with open(out / "stress.csv", encoding="utf-8", newline="") as fh:
        return [{k: v for k, v in r.items() if k != "wall_s"} for r in csv.DictReader(fh)]


def test_stress_sweep_on_slurm_classifies_as_local(tmp_path, slurm, monkeypatch):
    monkeypatch.setenv("DPMVAL_CACHE", str(tmp_path / "slurm-cache"))
    there = _stress(tmp_path / "s", "--executor", "slurm", "--record-dir",
                    str(tmp_path / "rec"))
    [record] = (tmp_path / "rec").iterdir()
    recorded = json.loads((record / "record.json").read_text(encoding="utf-8"))
    assert len(recorded["cases"]) == 2  # one array
    monkeypatch.setenv("DPMVAL_CACHE", str(tmp_path / "local-cache"))
    here = _stress(tmp_path / "l")
    assert there == here
    assert [(r["collision_resolution_steps"], r["status"]) for r in here] == [
        ("1", "unstable"), ("12", "inaccurate")]


def test_stress_keeps_a_failed_case_as_a_row():
    """What a SLURM case without a result comes back as: a classified row, not a crash."""
    from dpmval.suites.stress import classify_collision_row, collision_job

    row, job = collision_job({"dt": 1e-5}, "openfoam", Path("/nonexistent"))
    err = SlurmError("/x/case: no contact by end_time=0.0002 s\n  [SLURM task x, log y]")
    out = classify_collision_row(row, job, err)
    assert out["status"] == "unstable"
    assert out["reasons"] == "solver failure: /x/case: no contact by end_time=0.0002 s"
    with pytest.raises(KeyError):  # a bug in the harness is not a row
        classify_collision_row(dict(row), job, KeyError("bug"))


# commands that run no case (they read results, inspect this machine, or are the node side)
NO_CASES = {"collect", "doctor", "exec-case", "export", "report", "slurm status",
            "slurm cancel", "refdem verify", "refdem pack", "refdem bench",
            "bed-state save", "bed-state show", "bed-state noise", "bed-state verify",
            "bed-state seal", "watch", "cache info",
            "cache prune", "cache ship-packing", "coupling", "baseline show",
            "baseline update", "baseline extend", "bed-compare"}


def _commands(parser, prefix: str = "") -> dict[str, object]:
    """Every leaf (sub)command's parser, by its name ("refdem pour")."""
    import argparse

    out: dict[str, object] = {}
    subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    if not subs:
        return {prefix.strip(): parser}
    for action in subs:
        for name, sub in action.choices.items():
            out.update(_commands(sub, f"{prefix} {name}"))
    return out


def test_every_command_that_runs_cases_takes_an_executor():
    from dpmval.cli import build_parser

    commands = _commands(build_parser())
    runs_cases = set(commands) - NO_CASES
    assert {"run", "collision", "collisions", "bed", "ergun", "stress", "bench", "tune",
            "validate", "slurm submit", "refdem pour", "refdem reference",
            "oblique"} == runs_cases
    for name in runs_cases:
        dests = {a.dest for a in commands[name]._actions}
        assert {"executor", "partition", "time_limit", "wait", "record_dir"} <= dests, name
        args = commands[name].parse_args([*_positional(name), "--executor", "slurm",
                                          "--no-wait", "--partition", "p"])
        assert (args.executor, args.wait, args.partition) == ("slurm", False, "p"), name


def _positional(name: str) -> list[str]:
    return {"run": ["collision"], "tune": ["collision"], "slurm submit": ["collision"]
            }.get(name, [])


def test_validate_forwards_the_executor_to_its_steps():
    from dpmval.cli import build_parser
    from dpmval.commands.validate import steps
    from dpmval.execution import executor_argv

    commands = _commands(build_parser())
    args = commands["validate"].parse_args([
        "--executor", "slurm", "--partition", "p", "--time-limit", "1:00:00", "--no-wait",
        "--sbatch-arg=--mem=1G", "--segments", "3"])
    for name, argv in steps("smoke", Path("r"), Path("rep"), executor_argv(args)):
        if name == "report":
            assert "--executor" not in argv
            continue
        got = commands[name].parse_args(argv[1:])
        assert (got.executor, got.partition, got.time_limit, got.wait, got.sbatch_args,
                got.segments) == ("slurm", "p", "1:00:00", False, ["--mem=1G"], 3), name
