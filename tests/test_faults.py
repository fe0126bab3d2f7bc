"""Faults injected for real: a full disk, corrupt cache entries, two runs in one folder,
SIGINT and SIGTERM. Each test checks the one line the user sees, the exit code, that no
solver process of its own is left, that the cache holds nothing half-written, and that a
rerun (or ``--resume``) gives the result of an undisturbed run. Table: docs/faults.md.

"Our own processes" are found by the test's unique tmp path in /proc/*/cmdline and
/proc/*/cwd, never by name: other DPMFoam runs share this machine.
"""

from __future__ import annotations

import contextlib
import csv
import json
import logging
import multiprocessing
import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from dpmval.cache import MANIFEST, ResultCache, default_cache_dir
from dpmval.cli import main
from dpmval.lock import folder_lock, lock_path
from dpmval.scenes.bed.reduce import read_series

pytestmark = pytest.mark.solver

DPMVAL = [sys.executable, "-m", "dpmval"]
# a 200-particle bed on 2 ranks, 200 steps, a snapshot every 20: seconds, not minutes
SMALL_BED = ["bed", "--profile", "smoke", "--np", "2", "--no-progress",
             "--set", "width=0.03", "--set", "depth=0.005", "--set", "height=0.1",
             "--set", "cells_width=6", "--set", "cells_depth=1", "--set", "cells_height=20",
             "--set", "n_particles=200", "--set", "bed_height=0.05", "--set", "dt=5e-5",
             "--set", "write_interval=0.001", "--set", "particle_store_interval=0.002",
             "--set", "youngs_modulus=1e7", "--set", "wall_youngs_modulus=1e7",
             "--set", "end_time=0.01"]
# A restart from a written time continues from binary fields (writeFormat binary: full
# doubles) on the same decomposition, so it should repeat the undisturbed run exactly;
# measured: identical to all 9 digits series.csv keeps. 1e-8 is ten times that print
# precision: an exact restart passes, a restart from a perturbed state does not.
RESTART_RTOL = 1e-8


def _env(cache: Path) -> dict[str, str]:
    # a waiting MPI rank yields its core instead of spinning (OpenMPI's setting for
    # oversubscribed nodes): on a shared machine a spinning rank burns the CPU share its
    # partner needs. Only the waiting changes, not the numbers.
    return dict(os.environ, DPMVAL_CACHE=str(cache), PYTHONUNBUFFERED="1",
                OMPI_MCA_mpi_yield_when_idle="1")


def _own_processes(marker: Path) -> list[str]:
    """Processes whose command line or working directory mentions ``marker``."""
    mark = str(marker)
    found = []
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit() or int(proc.name) == os.getpid():
            continue
        try:
            cmd = (proc / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
            cwd = os.readlink(proc / "cwd")
        except OSError:
            continue  # gone meanwhile, or not ours to read
        if mark in cmd or cwd.startswith(mark):
            found.append(f"{proc.name}: {cmd.strip()} (cwd {cwd})")
    return found


def _assert_none_left(marker: Path, grace_s: float = 10.0) -> None:
    deadline = time.monotonic() + grace_s  # mpirun may take a moment to reap its ranks
    while (left := _own_processes(marker)) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not left, f"processes left: {left}"


def _assert_cache_clean(root: Path) -> list[str]:
    """Nothing half-written: no temporaries, and every entry verifies. Returns the keys."""
    cache = ResultCache(root)
    assert cache.temporaries() == []
    keys = [e.key for e in cache.entries()]
    for key in keys:
        assert cache.verify(key) is None, key
    return keys


def _wait_for(predicate, timeout_s: float, what: str, proc: subprocess.Popen | None = None):
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if proc is not None and proc.poll() is not None:
            raise AssertionError(f"ended (rc {proc.returncode}) before {what}: "
                                 f"{proc.stderr.read() if proc.stderr else ''}")
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.1)


def _one_line(stderr: str, prefix: str) -> str:
    lines = [ln for ln in stderr.splitlines() if ln.startswith(prefix)]
    assert len(lines) == 1, stderr
    assert "Traceback" not in stderr, stderr
    return lines[0]


def _series_close(case: Path, reference: Path) -> float:
    """Max relative difference of every series column; the times must be the same."""
    a, b = read_series(case), read_series(reference)
    np.testing.assert_array_equal(a["time"], b["time"])
    worst = 0.0
    for col in a:
        np.testing.assert_allclose(a[col], b[col], rtol=RESTART_RTOL, atol=0, err_msg=col)
        scale = np.maximum(np.abs(b[col]), np.finfo(float).tiny)
        worst = max(worst, float(np.max(np.abs(a[col] - b[col]) / scale)))
    return worst


# -- where the cache lives ----------------------------------------------------------------

def test_default_cache_is_the_users_cache_folder_not_the_package(monkeypatch, tmp_path):
    monkeypatch.delenv("DPMVAL_CACHE", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert default_cache_dir() == tmp_path / "xdg" / "dpmval"
    monkeypatch.setenv("XDG_CACHE_HOME", "relative/path")  # ignored, as the spec says
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert default_cache_dir() == tmp_path / "home" / ".cache" / "dpmval"
    monkeypatch.setenv("DPMVAL_CACHE", str(tmp_path / "mine"))
    assert default_cache_dir() == tmp_path / "mine"
    import dpmval

    assert Path(dpmval.__file__).parent.parent not in default_cache_dir().parents


# -- corrupt cache entries ----------------------------------------------------------------

def _collision(out: Path, capsys) -> dict:
    assert main(["collision", "--out", str(out), "--json"]) == 0
    return json.loads(capsys.readouterr().out)


@pytest.mark.parametrize("damage", ["arrays.npz garbage", "result.json truncated"])
def test_corrupt_entry_is_moved_aside_and_recomputed(tmp_path, capsys, caplog, damage):
    first = _collision(tmp_path / "a", capsys)
    cache = ResultCache()  # the test's own ($DPMVAL_CACHE from conftest)
    entry = cache.path(first["key"])
    if damage.startswith("arrays"):
        target = entry / "arrays.npz"
        size = target.stat().st_size
        target.write_bytes(b"\x80\x04garbage" * (size // 9 + 1))  # pickled-looking bytes
    else:
        target = entry / "result.json"
        target.write_bytes(target.read_bytes()[: target.stat().st_size // 2])
    caplog.set_level(logging.WARNING, logger="dpmval.cache")
    again = _collision(tmp_path / "b", capsys)
    warnings = [r.getMessage() for r in caplog.records if r.name == "dpmval.cache"]
    assert len(warnings) == 1 and str(entry) in warnings[0] and "corrupt" in warnings[0]
    assert target.name in warnings[0]
    assert again["cached"] is False  # a miss: recomputed, never served
    quarantined = cache.quarantined()
    assert len(quarantined) == 1 and quarantined[0].name.startswith(first["key"])
    assert (quarantined[0] / target.name).is_file()  # moved aside, not deleted
    for k in ("impulse_Ns", "interp_max_m", "e_estimated", "t_collision_s", "peak_force_N"):
        assert again[k] == first[k], k
    assert again["key"] == first["key"] and _assert_cache_clean(cache.root) == [first["key"]]
    third = _collision(tmp_path / "c", capsys)  # the recomputed entry verifies: a hit
    assert third["cached"] is True and third["impulse_Ns"] == first["impulse_Ns"]


def _writer(root: str, key: str, tag: int, rounds: int, start) -> None:
    cache = ResultCache(root)
    start.wait()
    for r in range(rounds):
        value = tag * 1000 + r
        cache.put(key, {"writer": value}, {"x": np.full(300_000, value, np.int64)})


def _reader(root: str, key: str, stop, bad) -> None:
    cache = ResultCache(root)
    while not stop.is_set():
        hit = cache.get(key)
        if hit is not None and not np.all(hit["arrays"]["x"] == hit["writer"]):
            bad.value += 1  # result.json of one write with the arrays of another


def test_concurrent_writers_of_one_key_end_with_one_valid_entry(tmp_path):
    """Two processes store the same key 15 times each while a third reads it: every
    read is a miss or one writer's complete entry, and one valid entry remains."""
    ctx = multiprocessing.get_context("spawn")
    root, key = str(tmp_path / "cache"), "ab" * 32
    start, stop, bad = ctx.Event(), ctx.Event(), ctx.Value("i", 0)
    writers = [ctx.Process(target=_writer, args=(root, key, tag, 15, start))
               for tag in (1, 2)]
    reader = ctx.Process(target=_reader, args=(root, key, stop, bad))
    for p in (*writers, reader):
        p.start()
    start.set()
    for p in writers:
        p.join(120)
        assert p.exitcode == 0
    stop.set()
    reader.join(60)
    assert reader.exitcode == 0 and bad.value == 0
    cache = ResultCache(root)
    hit = cache.get(key)
    assert hit is not None and hit["writer"] in (1014, 2014)
    assert np.all(hit["arrays"]["x"] == hit["writer"])
    assert _assert_cache_clean(Path(root)) == [key] and cache.quarantined() == []
    assert sorted(p.name for p in cache.path(key).iterdir()) == [
        "arrays.npz", MANIFEST, "result.json"]


# -- two runs in one folder ---------------------------------------------------------------

def test_second_run_in_the_same_folder_is_refused_or_waits(tmp_path):
    out, cache = tmp_path / "X", tmp_path / "cache"
    slow = ["collision", "--out", str(out), "--set", "dt=2e-8", "--json"]  # ~10 s of solver
    first = subprocess.Popen([*DPMVAL, *slow], env=_env(cache), stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True)
    running = out / "openfoam" / "log.DPMFoam.running"
    _wait_for(running.is_file, 600, "the first run's solver", first)
    second = subprocess.run([*DPMVAL, *slow], env=_env(cache), capture_output=True,
                            text=True, timeout=600)
    assert second.returncode == 2, second.stderr
    line = _one_line(second.stderr, "dpmval: ")
    assert f"{out} is in use by process {first.pid} (dpmval collision" in line
    assert "--wait" in line
    assert first.poll() is None, "the refused run must not disturb the first"
    third = subprocess.Popen([*DPMVAL, *slow, "--wait"], env=_env(cache),
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    out1, err1 = first.communicate(timeout=900)
    out3, err3 = third.communicate(timeout=900)
    assert first.returncode == 0, err1
    assert third.returncode == 0, err3
    assert "waiting for it (--wait)" in err3
    a, c = json.loads(out1), json.loads(out3)
    assert a["cached"] is False and c["cached"] is True  # it waited, then hit the cache
    assert c["key"] == a["key"] and c["impulse_Ns"] == a["impulse_Ns"]
    _assert_none_left(tmp_path)
    assert _assert_cache_clean(cache) == [a["key"]]


def test_a_killed_holder_leaves_no_stale_lock(tmp_path):
    folder = tmp_path / "case"
    holder = subprocess.Popen(
        [sys.executable, "-c", "import sys, time; from dpmval.lock import folder_lock\n"
         f"with folder_lock({str(folder)!r}):\n    print('held', flush=True); time.sleep(600)"],
        stdout=subprocess.PIPE, text=True)
    assert holder.stdout.readline().strip() == "held"
    assert f"process {holder.pid}" in lock_path(folder).read_text(encoding="utf-8")
    holder.kill()  # SIGKILL: no cleanup code runs
    holder.wait(30)
    with folder_lock(folder):  # the kernel dropped the lock with the process
        assert f"process {os.getpid()}" in lock_path(folder).read_text(encoding="utf-8")


# -- SIGINT during the collision suite ----------------------------------------------------

def _collisions_csv(path: Path) -> list[dict[str, str]]:
    with open(path, encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    return [{k: v for k, v in r.items() if k not in ("wall_s", "cached")} for r in rows]


def test_sigint_during_the_collision_suite_then_rerun(tmp_path):
    out, cache = tmp_path / "suite", tmp_path / "cache"
    cmd = [*DPMVAL, "collisions", "--cases", "1-10", "--max-cores", "2"]
    proc = subprocess.Popen([*cmd, "--out", str(out)], env=_env(cache),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    done = out / "cases" / "case01-openfoam" / "log.DPMFoam"
    _wait_for(lambda: done.is_file() and any(out.glob("cases/*/log.DPMFoam.running")),
              600, "one finished case and one running", proc)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 130, err
    line = _one_line(err, "dpmval: interrupted")
    assert "rerun the same command" in line
    _assert_none_left(tmp_path)
    finished = _assert_cache_clean(cache)
    assert 1 <= len(finished) < 10
    rerun = subprocess.run([*cmd, "--out", str(out)], env=_env(cache), capture_output=True,
                           text=True, timeout=900)
    assert rerun.returncode in (0, 1), rerun.stderr  # 1: a paper bound missed (a check)
    undisturbed = subprocess.run([*cmd, "--out", str(tmp_path / "ref")],
                                 env=_env(tmp_path / "ref-cache"), capture_output=True,
                                 text=True, timeout=900)
    assert undisturbed.returncode == rerun.returncode
    assert _collisions_csv(out / "collisions.csv") == _collisions_csv(
        tmp_path / "ref" / "collisions.csv")
    assert len(_assert_cache_clean(cache)) == 10


# -- the bed: SIGTERM and a full disk -----------------------------------------------------

@pytest.fixture(scope="module")
def bed_reference(tmp_path_factory):
    """The undisturbed small 2-rank bed, run once for both bed fault tests."""
    root = tmp_path_factory.mktemp("bed-ref")
    run = subprocess.run([*DPMVAL, *SMALL_BED, "--out", str(root / "out")],
                         env=_env(root / "cache"), capture_output=True, text=True,
                         timeout=1200)
    assert run.returncode == 0, run.stderr
    return root / "out" / "u2umf" / "case"


def _first_write(case: Path) -> bool:
    """The solver has written its first snapshot *and started a step after it*: only then
    is the snapshot complete for the reducer (a later step started), so an interrupt from
    here on must leave it reduced. Signalling on the folder alone raced the write itself
    on a loaded machine."""
    written = [float(p.name) for p in (case / "processor0").glob("[0-9]*")
               if p.name != "0" and p.name.replace(".", "", 1).isdigit()]
    logs = [case / "log.DPMFoam.running", case / "log.DPMFoam"]
    log = next((p for p in logs if p.is_file()), None)
    if not written or log is None:
        return False
    dt = json.loads((case / "case.json").read_text(encoding="utf-8"))["parameters"]["dt"]
    steps = re.findall(r"^Time = ([0-9.eE+-]+)", log.read_text(errors="replace",
                                                               encoding="utf-8"), re.M)
    return bool(steps) and float(steps[-1]) >= min(written) + 2 * dt


def _resume_and_compare(out: Path, cache: Path, case: Path, reference: Path) -> float:
    """Resume the interrupted small bed; its series against the undisturbed run's."""
    resumed = subprocess.run([*DPMVAL, *SMALL_BED, "--out", str(out), "--resume"],
                             env=_env(cache), capture_output=True, text=True, timeout=1200)
    assert resumed.returncode == 0, resumed.stderr
    return _series_close(case, reference)


def test_sigterm_to_a_2_rank_bed_then_resume(tmp_path, bed_reference):
    out, cache = tmp_path / "bed", tmp_path / "cache"
    case = out / "u2umf" / "case"
    proc = subprocess.Popen([*DPMVAL, *SMALL_BED, "--out", str(out)], env=_env(cache),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    # on idle cores the 200 steps take ~4 s: signal as soon as a snapshot is written (the
    # interrupt path reduces every complete one before it exits)
    _wait_for(lambda: _first_write(case), 900, "a written snapshot", proc)
    assert _own_processes(case), "the solver should be running"
    proc.send_signal(signal.SIGTERM)  # what kill and SLURM send
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 143, err
    line = _one_line(err, "dpmval: terminated (SIGTERM)")
    assert "continue with: dpmval bed" in line and line.endswith("--resume")
    _assert_none_left(tmp_path)
    assert _assert_cache_clean(cache) == []  # an unfinished run is never cached
    reduced = read_series(case)["time"]
    assert 1 <= len(reduced) < 10
    worst = _resume_and_compare(out, cache, case, bed_reference)
    print(f"SIGTERM after {len(reduced)} snapshots; resumed vs undisturbed: max relative "
          f"difference {worst:.3g}")
    assert len(_assert_cache_clean(cache)) == 1


@pytest.fixture()
def small_disk(tmp_path):
    """A real 12 MB file system (tmpfs), unmounted whatever happens."""
    mnt = tmp_path / "disk"
    mnt.mkdir()
    subprocess.run(["mount", "-t", "tmpfs", "-o", "size=12m", "tmpfs", str(mnt)], check=True)
    try:
        yield mnt
    finally:
        for p in _own_processes(mnt):  # never leave a process holding the mount
            os.kill(int(p.split(":")[0]), signal.SIGKILL)
        subprocess.run(["umount", str(mnt)], check=False)
        if os.path.ismount(mnt):
            subprocess.run(["umount", "-l", str(mnt)], check=False)


@contextlib.contextmanager
def filled(ballast: Path, pause_s: float = 0.001) -> Iterator[None]:
    """Another writer filling ``ballast``'s file system and keeping it full (what a
    neighbour job does) while the block runs; the caller removes ``ballast`` to free it."""
    stop = threading.Event()

    def fill() -> None:
        with open(ballast, "wb", buffering=0) as fh:
            while not stop.is_set():
                try:
                    fh.write(b"\0" * 4096)
                except OSError:
                    time.sleep(pause_s)

    filler = threading.Thread(target=fill, daemon=True)
    filler.start()
    try:
        yield
    finally:
        stop.set()
        filler.join()


def test_disk_full_during_a_bed_run_then_resume(small_disk, tmp_path, bed_reference):
    """Once the solver has written its first snapshot and gone on, another writer fills
    the disk and keeps it full (what a neighbour job does); space is freed afterwards and
    the run resumed. (Waiting for the first *reduced* snapshot raced the run's end on
    quiet cores: the reducer polls every 5 s, the 200 steps take ~3 s, so the run could
    finish and be cached before the disk filled, and only the summary then failed.)"""
    out, cache = small_disk / "bed", small_disk / "cache"  # the cache on the full disk too
    case = out / "u2umf" / "case"
    proc = subprocess.Popen([*DPMVAL, *SMALL_BED, "--out", str(out)], env=_env(cache),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _wait_for(lambda: _first_write(case), 900, "a written snapshot", proc)
    ballast = small_disk / "ballast"
    with filled(ballast, pause_s=0.01):
        _, err = proc.communicate(timeout=900)
    assert proc.returncode == 3, err
    line = _one_line(err, "dpmval: no space left on device writing ")
    written = Path(line.split(" writing ", 1)[1].split(" (file system ", 1)[0])
    assert small_disk in written.parents, line
    assert f"(file system {small_disk}: " in line and " free of 12." in line
    assert "nothing unfinished is cached" in line and line.endswith("--resume")
    _assert_none_left(small_disk)
    assert _assert_cache_clean(cache) == []
    ballast.unlink()  # space freed
    worst = _resume_and_compare(out, cache, case, bed_reference)
    print(f"disk full at {written.relative_to(small_disk)}; resumed vs undisturbed: max "
          f"relative difference {worst:.3g}")
    assert len(_assert_cache_clean(cache)) == 1


def _cut_last_row(path: Path, keep: int = 0) -> bytes:
    """Remove ``path``'s last row, keeping its first ``keep`` bytes (no line end): what a
    kill mid-append leaves. Returns the row as it was."""
    data = path.read_bytes()
    start = data.rstrip(b"\r\n").rfind(b"\n") + 1
    path.write_bytes(data[:start] + data[start:start + keep])
    return data[start:]


@pytest.mark.parametrize("damage", ["series row cut, older snapshot truncated",
                                    "coupling row cut, zeros, newest snapshot truncated"])
def test_a_half_written_store_is_repaired_on_resume(tmp_path, bed_reference, damage):
    """What a kill or a lost node can leave in the reduced store, put by hand into a small
    bed stopped at 6 ms (the reducer's own appends truncate back on a full disk, so this
    is what SIGKILL, a power cut or a lost node's unflushed pages leave): a partial last
    row of series.csv or coupling.csv, zeros after it, a truncated snapshot. --resume
    drops or redoes each with a log line, never reads it as data, restarts from the 6 ms
    restart folder (not earlier) and gives the undisturbed run's series exactly."""
    out, cache = tmp_path / "bed", tmp_path / "cache"
    case = out / "u2umf" / "case"
    first = subprocess.run([*DPMVAL, *SMALL_BED, "--set", "end_time=0.006", "--out", str(out)],
                           env=_env(cache), capture_output=True, text=True, timeout=1200)
    assert first.returncode == 0, first.stderr
    red = case / "reduced"
    series, coupling = red / "series.csv", red / "coupling.csv"
    assert coupling.is_file() and read_series(case)["time"][-1] == pytest.approx(0.006)
    ref_snap = bed_reference / "reduced" / "snap"
    if damage.startswith("series"):
        _cut_last_row(series, keep=25)  # the 6 ms row, cut in its 3rd value
        _cut_last_row(coupling)  # appended after the series row: not started yet
        older = red / "snap" / "0.003.npz"
        older.write_bytes(older.read_bytes()[:1000])
        expect = ["series.csv: dropped 25 bytes after its last whole row",
                  "the row of 0.006 s was cut: reduced again from its raw folder",
                  "0.003.npz: does not open", "the maps lack this snapshot"]
    else:
        _cut_last_row(coupling, keep=30)
        with open(series, "ab") as fh:
            fh.write(b"\0" * 512)  # pages that never reached the disk
        newest = red / "snap" / "0.006.npz"
        newest.write_bytes(newest.read_bytes()[:2000])
        expect = ["coupling.csv: dropped 30 bytes", "series.csv: dropped 512 bytes",
                  "0.006.npz: does not open", "reduced again from its raw folder"]
    resumed = subprocess.run([*DPMVAL, *SMALL_BED, "--out", str(out), "--resume"],
                             env=_env(cache), capture_output=True, text=True, timeout=1200)
    assert resumed.returncode == 0, resumed.stderr
    notes = [ln for ln in resumed.stderr.splitlines() if "bed reducer: " in ln]
    for text in expect:
        assert any(text in ln for ln in notes), (text, notes)
    log = (case / "log.DPMFoam").read_text(encoding="utf-8")
    assert "Time = 0.00605" in log and "Time = 0.00595" not in log  # from the 6 ms folder
    worst = _series_close(case, bed_reference)
    with open(coupling, encoding="utf-8") as fh:  # whole rows only, one per snapshot time it holds
        times = [r["time"] for r in csv.DictReader(fh)]
    assert len(times) == len(set(times)) and "0.01" in times
    if damage.startswith("series"):
        assert "0.006" in times  # its row came back with the series row
        assert (red / "damaged" / "0.003.npz").is_file()
        assert not (red / "snap" / "0.003.npz").exists()
    else:
        assert "0.006" not in times  # a gap, never a half row or a duplicate
        with np.load(red / "snap" / "0.006.npz") as a, np.load(ref_snap / "0.006.npz") as b:
            assert sorted(a.files) == sorted(b.files)
            for k in a.files:
                np.testing.assert_allclose(a[k], b[k], rtol=1e-6, err_msg=k)
    print(f"{damage}: {len(notes)} repairs logged; resumed vs undisturbed: max relative "
          f"difference {worst:.3g}")


# -- dpmval cache info|prune --------------------------------------------------------------

def test_cache_info_and_prune(tmp_path, capsys, monkeypatch):
    root = tmp_path / "c"
    monkeypatch.setenv("DPMVAL_CACHE", str(root))
    cache = ResultCache()
    keys = [f"{i:02x}" * 32 for i in (1, 2, 3, 4)]
    for i, key in enumerate(keys):
        cache.put(key, {"i": i}, {"x": np.arange(50_000) * i})
    now = time.time()
    for i, key in enumerate(keys):  # last used 40, 30, 20, 10 days ago
        os.utime(cache.path(key) / MANIFEST, (now - (40 - 10 * i) * 86400,) * 2)
    (cache.path(keys[3]) / "result.json").write_text("{", encoding="utf-8")  # corrupt
    stale = cache.path(keys[0]).with_name(".tmp-killed-writer")
    stale.mkdir()
    os.utime(stale, (now - 7200,) * 2)
    assert main(["cache", "info"]) == 0
    text = capsys.readouterr().out
    assert str(root) in text and "entries     4 " in text and "temporary   1 " in text
    assert main(["cache", "prune"]) == 2  # says which option it needs
    assert "--older-than" in capsys.readouterr().err
    assert main(["cache", "prune", "--older-than", "35", "--dry-run"]) == 0
    assert cache.path(keys[0]).is_dir() and "would remove 2 " in capsys.readouterr().out
    assert main(["cache", "prune", "--older-than", "35"]) == 0
    assert not cache.path(keys[0]).exists() and not stale.exists()
    assert main(["cache", "prune", "--corrupt"]) == 0
    assert "corrupt" not in capsys.readouterr().err  # stdout says what went
    assert not cache.path(keys[3]).exists() and cache.quarantined() == []
    size = cache.entries()[0].bytes
    assert main(["cache", "prune", "--max-size", str(size + 10)]) == 0
    left = [e.key for e in cache.entries()]
    assert left == [keys[2]]  # the least recently used went first
    assert cache.get(keys[2])["i"] == 2
    shutil.rmtree(root)
    assert main(["cache", "info"]) == 0 and "not created yet" in capsys.readouterr().out
