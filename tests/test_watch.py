"""``dpmval watch`` and the live page: its numbers against the reduced store, rendered in
headless Chromium, and on a real (small) bed while DPMFoam still runs.

The bed: the paper's material and velocity (2 Umf) in a 30 mm wide slice with 4950
particles (the paper's solid fraction), E = 1e7 with 6 collision steps (as the quick
profile), 600 steps, a snapshot every 15 steps (40 in all), one rank: ~25 s of solver on
idle cores (~4 min when the machine is crowded). It runs in the background (its own
process group) while the tests watch it.
"""

from __future__ import annotations

import io
import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from dpmval.cache import case_key
from dpmval.cli import main
from dpmval.live import stats as ls
from dpmval.live.page import LiveHook
from dpmval.live.pressure import PressureTail
from dpmval.live.state import interval_means, live_state
from dpmval.live.watch import watch
from dpmval.metrics import bed as bm
from dpmval.outdir import write_atomic
from dpmval.report.pdf import chromium, find_chromium
from dpmval.scenes.bed.reduce import read_pressure, read_series
from tests.test_report_render import assert_not_blank

SMALL_BED = ["--set", "width=0.03", "--set", "cells_width=6", "--set", "n_particles=4950",
             "--set", "youngs_modulus=1e7", "--set", "wall_youngs_modulus=1e7",
             "--set", "collision_resolution_steps=6", "--set", "end_time=0.012",
             "--set", "write_interval=0.0003", "--set", "particle_store_interval=0"]
BED_TIMEOUT_S = 1200  # generous: a crowded machine ran 1000 steps of this bed in 8 min


def page_data(path: Path) -> dict:
    """The embedded JSON of a live page (or of Chromium's DOM dump of it)."""
    m = re.search(r'<script type="application/json" id="live-data">(.*?)</script>',
                  path.read_text(encoding="utf-8") if isinstance(path, Path) else path, re.S)
    assert m, "no live-data block in the page"
    return json.loads(m.group(1))


def dom_values(html: str, table: str, attr: str = "data-value") -> dict[str, float]:
    """``data-key`` -> the first ``attr`` of each row of one table in a DOM dump."""
    body = re.search(rf'<table id="{table}">(.*?)</table>', html, re.S).group(1)
    out = {}
    for key, cell in re.findall(r'<tr data-key="([^"]+)">(.*?)</tr>', body, re.S):
        v = re.search(rf'{attr}="([^"]+)"', cell)
        if v:
            out[key] = float(v.group(1))
    return out


# -- pure parts -------------------------------------------------------------------------

def _ar1(rng, n, a):
    e = rng.normal(size=n) * np.sqrt(1 - a * a)
    x = np.empty(n)
    x[0] = rng.normal()
    for i in range(1, n):
        x[i] = a * x[i - 1] + e[i]
    return x


def test_stationarity_verdict_rates():
    """The rates the stats docstring states, on 60 draws each (fixed seed): a trace's
    verdict over its window is its trend test (the window's start-up is cut by the one
    rule before, tests/test_bed_windows.py)."""
    rng = np.random.default_rng(7)
    t = np.arange(500) * 0.01

    def bubbling():
        return (0.1 + 0.005 * np.sin(2 * np.pi * 2 * t + rng.uniform(0, 2 * np.pi))
                + 0.004 * _ar1(rng, len(t), np.exp(-0.01 / 0.1)))

    def verdicts(make):
        return [ls.window_stats("h", "m", t, make(), 0, 5).verdict for _ in range(60)]

    calm = verdicts(bubbling)
    drift = verdicts(lambda: bubbling() * (1 + 0.1 * t / 5))
    assert calm.count("stationary") >= 0.8 * 60, calm
    assert sum(v != "stationary" for v in drift) >= 0.85 * 60, drift
    assert ls.window_stats("h", "m", t[:20], bubbling()[:20], 0, 5).verdict == "too short"


def test_batch_means_and_trend_by_hand():
    t = np.arange(103) * 0.1
    x = 2.0 * t + 1.0
    means, mid, edges = ls.batch_means(t, x)
    assert len(means) == 10 and np.allclose(means, x[3:].reshape(10, 10).mean(axis=1))
    assert edges[0] == t[3] and edges[-1] == t[-1]
    slope, tstat = ls.trend(mid, means)
    assert slope == pytest.approx(2.0) and abs(tstat) > 1e6
    s = ls.window_stats("x", "m", t, x, 0, 100)
    assert s.verdict == "drifting" and s.mean == pytest.approx(x.mean())


def _dat(path: Path, rows, header=True, tail=""):
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a", encoding="utf-8") as fh:
        if header:
            fh.write("# Time          \tareaAverage(p)\n")
        fh.write("".join(f"{a:<16.8g}\t{b:.8e}\n" for a, b in rows) + tail)


def test_pressure_tail_equals_read_pressure(tmp_path):
    """Appended rows, a torn last line and a restart, read incrementally == read once."""
    pp = tmp_path / "postProcessing"
    t1 = np.arange(1, 201) * 1e-3
    for name, off in (("pressureDrop", 5e4), ("pressureTop", 10.0)):
        _dat(pp / name / "0" / "surfaceFieldValue.dat", zip(t1, off + t1, strict=True))
    tail = PressureTail(tmp_path)
    first = tail.read()
    ref = read_pressure(tmp_path)
    assert len(first["time"]) == 200
    for k in ref:
        np.testing.assert_array_equal(first[k], ref[k])
    # more rows, the last one torn mid-write
    t2 = np.arange(201, 301) * 1e-3
    for name, off in (("pressureDrop", 5e4), ("pressureTop", 10.0)):
        _dat(pp / name / "0" / "surfaceFieldValue.dat", zip(t2, off + t2, strict=True),
             header=False, tail="0.301           \t5.0")
    second = tail.read()
    assert second["time"][-1] == pytest.approx(0.3)
    # a restart from 0.15 rewrites what follows (a new start-time folder)
    t3 = np.arange(151, 401) * 1e-3
    for name, off in (("pressureDrop", 6e4), ("pressureTop", 20.0)):
        _dat(pp / name / "0.15" / "surfaceFieldValue.dat", zip(t3, off + t3, strict=True))
    third = tail.read()
    ref = read_pressure(tmp_path)
    for k in ref:
        np.testing.assert_array_equal(third[k], ref[k])
    assert third["p_bottom"][-1] == pytest.approx(6e4 + 0.4)


def test_interval_means():
    t = np.arange(1, 11) * 0.1
    x = np.arange(1, 11, dtype=float)
    np.testing.assert_allclose(interval_means(np.array([0.3, 0.5, 1.0]), t, x),
                               [2.0, 4.5, 8.0])


def _fake_case(case: Path, times, mtimes, end_time=1.0) -> dict:
    """A bed case's store without a solver: case.json, series.csv, snap/*.npz."""
    from dpmval.scenes.bed.reduce import SERIES_COLUMNS, grid_of
    from dpmval.scenes.bed.scene import BED_SPEC

    params = {**BED_SPEC.defaults(), "end_time": end_time, "write_interval": 0.01}
    (case / "reduced" / "snap").mkdir(parents=True)
    (case / "case.json").write_text(json.dumps({"scene": "bed", "parameters": params}),
                                    encoding="utf-8")
    rows = [",".join(SERIES_COLUMNS)]
    n_cells = grid_of(params).n_cells
    for t, m in zip(times, mtimes, strict=True):
        rows.append(",".join([f"{t:.8g}", "24750", "0.5", "0.1", "0.2"] + ["0.1"] * 6))
        path = case / "reduced" / "snap" / f"{t:.8g}.npz"
        np.savez(path, time=t, volume=np.zeros(n_cells), count=np.zeros(n_cells),
                 velocity=np.zeros((n_cells, 3)))
        os.utime(path, (m, m))
    (case / "reduced" / "series.csv").write_text("\n".join(rows) + "\n", encoding="utf-8")
    return params


def test_status_rate_and_wall_from_file_times(tmp_path):
    now = time.time()
    times = np.arange(1, 11) * 0.01
    # a snapshot every 60 s, with a 2 h pause (a queue wait) after the 5th; the last 1 h ago
    mtimes = now - 3600 - 60 * (10 - np.arange(1, 11)) - np.where(np.arange(10) < 5, 7200, 0)
    _fake_case(tmp_path, times, mtimes)
    (tmp_path / "reduced" / "wall_s.json").write_text(json.dumps(
        {"wall_s": 100.0, "running_since": now - 4000}), encoding="utf-8")
    d = live_state(tmp_path, now=now).data
    assert d["status"] == "stalled"
    assert d["wall_per_simulated_s"] == pytest.approx(6000.0)  # the pause left out
    assert d["wall_per_step_s"] == pytest.approx(6000.0 * d["dt_s"])
    assert d["eta_s"] == pytest.approx(6000.0 * 0.9)
    assert d["wall_s_json"] == pytest.approx(100.0)  # interrupted, no step: nothing added
    # the same store, its last snapshot 10 s ago: running; wall_s counts up to now
    case2 = tmp_path / "running"
    case2.mkdir()
    _fake_case(case2, times, mtimes + 3590)
    (case2 / "reduced" / "wall_s.json").write_text(json.dumps(
        {"wall_s": 100.0, "running_since": now - 4000}), encoding="utf-8")
    d = live_state(case2, now=now).data
    assert d["status"] == "running" and d["eta_utc"]
    assert d["wall_s_json"] == pytest.approx(4100.0)
    case3 = tmp_path / "done"
    case3.mkdir()
    _fake_case(case3, times, mtimes, end_time=0.1)
    assert live_state(case3, now=now).data["status"] == "finished"


def test_rate_after_a_resume_is_the_resumed_runs_own(tmp_path):
    """A store restored from a saved state (463 snapshots to 4.63 s, all written within
    80 s by the restore), resumed at 4.63 s and stepping at 2.6 h per simulated second for
    10 snapshots, then stopped: the rate, per step and ETA are the resumed run's, not the
    restore's (the old table read 17 s per simulated second and an ETA of 24 s)."""
    now = time.time()
    rate = 2.6 * 3600
    restored = np.arange(1, 464) * 0.01
    new = 4.63 + np.arange(1, 11) * 0.01
    t_restore = now - 10 * 0.01 * rate - 3600  # stopped an hour ago
    mtimes = np.concatenate([t_restore + np.linspace(0, 80, len(restored)),
                             t_restore + 300 + np.arange(1, 11) * 0.01 * rate])
    params = _fake_case(tmp_path, np.concatenate([restored, new]), mtimes, end_time=6.0)
    (tmp_path / "reduced" / "wall_s.json").write_text(json.dumps(
        {"wall_s": 50_000.0, "restart_s": 4.63, "resumed_at": t_restore + 200,
         "ended_at": mtimes[-1] + 30}), encoding="utf-8")
    d = live_state(tmp_path, now=now).data
    assert d["status"] == "stalled"
    assert d["wall_per_simulated_s"] == pytest.approx(rate, rel=1e-6)
    assert d["wall_per_step_s"] == pytest.approx(rate * params["dt"], rel=1e-6)
    assert d["eta_s"] == pytest.approx(rate * (6.0 - 4.73), rel=1e-6)
    text = io.StringIO()
    assert watch(tmp_path, terminal=True, once=True, stream=text) == 0
    assert re.search(r"wall per simulated s\s+2\.6 h \(since the restart at t = 4\.63 s\)",
                     text.getvalue()), text.getvalue()
    # running, one snapshot of its own so far: from the run's start to its newest step
    case2 = tmp_path / "running"
    case2.mkdir()
    t0 = now - 0.02 * rate - 120
    _fake_case(case2, np.concatenate([restored, new[:1]]),
               np.concatenate([t0 - 500 + np.linspace(0, 80, len(restored)),
                               [now - 10]]), end_time=6.0)
    (case2 / "reduced" / "wall_s.json").write_text(json.dumps(
        {"wall_s": 50_000.0, "restart_s": 4.63, "running_since": t0}), encoding="utf-8")
    d = live_state(case2, now=now).data
    assert d["status"] == "running"
    assert d["wall_per_simulated_s"] == pytest.approx((now - t0) / 0.01, rel=1e-6)


def test_watch_loops_until_told(tmp_path):
    now = time.time()
    _fake_case(tmp_path, np.arange(1, 6) * 0.01, now - np.arange(5)[::-1] * 60)
    text = io.StringIO()
    assert watch(tmp_path, terminal=True, interval=0.05, max_refreshes=3, stream=text) == 0
    assert text.getvalue().count("simulated time") == 3
    out = io.StringIO()
    assert watch(tmp_path, out=tmp_path / "p.html", interval=0.05, max_refreshes=2,
                 stream=out) == 0
    assert out.getvalue().count("running, t = 0.05 of 1 s, 5 snapshots") == 2
    assert page_data(tmp_path / "p.html")["n_snapshots"] == 5


def test_hook_rate_limited_and_never_raises(tmp_path):
    hook = LiveHook(tmp_path, {}, min_interval_s=3600)
    calls = []
    hook.page.write = lambda: calls.append(1) or hook.page.cpu_s.append(1e-3)
    hook(1)
    hook(1)              # within the interval: skipped
    assert len(calls) == 1
    hook(0, final=True)  # dirty and final: always refreshed
    assert len(calls) == 2
    hook(0, final=True)  # nothing new: nothing to do
    assert len(calls) == 2

    def boom():
        raise OSError("disk full")

    hook.page.write = boom
    hook(1, final=True)  # logged, not raised
    assert hook.failed


def test_watch_bad_input(tmp_path, capsys):
    assert main(["watch", str(tmp_path / "nowhere")]) == 2
    (tmp_path / "case.json").write_text(json.dumps({"scene": "collision", "parameters": {}}),
                                        encoding="utf-8")
    assert main(["watch", str(tmp_path)]) == 2
    assert main(["watch", str(tmp_path), "--interval", "0"]) == 2
    err = capsys.readouterr().err
    assert "a bed case" in err and "--interval" in err and "Traceback" not in err


# -- a real bed, watched while it runs ---------------------------------------------------

@pytest.fixture(scope="module")
def bed_run(tmp_path_factory):
    """The small bed started in the background; yields (process, case folder)."""
    if not find_chromium():
        pytest.fail("chromium not found: as root run `apt-get install -y chromium` "
                    "(or `make test`, which installs it)")
    tmp = tmp_path_factory.mktemp("watch")
    env = {**os.environ, "DPMVAL_CACHE": str(tmp / "cache"), "DPMVAL_LIVE": "1",
           "DPMVAL_LIVE_INTERVAL": "1"}
    cmd = [sys.executable, "-m", "dpmval", "bed", "--profile", "smoke", "--u-umf", "2",
           *SMALL_BED, "--np", "1", "--out", str(tmp / "bed"), "--no-progress"]
    log = open(tmp / "bed.log", "w", encoding="utf-8")
    proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=env,
                            start_new_session=True)
    try:
        yield proc, tmp / "bed" / "u2umf" / "case", tmp
    finally:
        if proc.poll() is None:  # only our own process group
            os.killpg(proc.pid, signal.SIGTERM)
            proc.wait(timeout=60)
        log.close()


def _wait(cond, timeout: float, what: str, proc=None):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        got = cond()
        if got:
            return got
        if proc is not None and proc.poll() is not None:
            break
        time.sleep(0.5)
    pytest.fail(f"timed out / run ended waiting for {what}")


def _solvers_of(case: Path) -> list[int]:
    """Processes whose command line names this case (only this test's own solver)."""
    pids = []
    for proc in Path("/proc").glob("[0-9]*"):
        try:
            cmd = (proc / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        if str(case) in cmd:
            pids.append(int(proc.name))
    return pids


def _live(case: Path) -> dict | None:
    page = case / "live.html"
    if not page.is_file():
        return None
    return page_data(page)


def test_watch_a_running_bed(bed_run):
    proc, case, tmp = bed_run
    first = _wait(lambda: (d := _live(case)) and d["status"] == "running"
                  and d["n_snapshots"] >= 2 and d, BED_TIMEOUT_S, "a running page", proc)
    assert first["simulated_s"] < first["end_time_s"]
    # dpmval watch builds its own page, from the store only, while the solver writes
    out = tmp / "watched.html"
    assert watch(case, out=out, once=True, stream=io.StringIO()) == 0
    page = page_data(out)
    store = read_series(case)  # read after the page: the page's rows are a prefix
    n = len(page["series"]["time"])
    # running, unless the solver finished in between (then it holds the last snapshot)
    assert page["status"] == "running" or page["simulated_s"] == page["end_time_s"]
    assert 2 <= n <= len(store["time"])
    np.testing.assert_array_equal(page["series"]["time"], store["time"][:n])
    np.testing.assert_array_equal(page["series"]["mean_height_m"], store["mean_height_m"][:n])
    assert page["wall_per_step_s"] > 0 and page["solver_time_s"] >= page["simulated_s"]
    assert first["eta_s"] > 0 and first["eta_utc"]
    # the reducer's hook refreshes the case's own page as snapshots arrive
    later = _wait(lambda: (d := _live(case)) and d["n_snapshots"] > first["n_snapshots"]
                  and d, BED_TIMEOUT_S, "a refreshed page", proc)
    assert later["simulated_s"] > first["simulated_s"]
    text = io.StringIO()
    assert watch(case, terminal=True, once=True, stream=text) == 0
    assert "simulated time" in text.getvalue() and "verdict <h_p>" in text.getvalue()


def test_finished_page_equals_store_in_chromium(bed_run):
    proc, case, tmp = bed_run
    code = proc.wait(timeout=BED_TIMEOUT_S)
    assert code == 0, (tmp / "bed.log").read_text(encoding="utf-8")[-2000:]
    assert not _solvers_of(case)  # nothing of this run is left running
    check_finished_page(case, tmp)


def check_finished_page(case: Path, tmp: Path) -> None:
    """The finished case's own page against its store, in Chromium and in the terminal."""
    data = _live(case)
    assert data["status"] == "finished"
    store = read_series(case)
    assert data["n_snapshots"] == len(store["time"]) == 40
    for key in ("time", "mean_height_m", "n_particles", "E_tot_J"):
        np.testing.assert_array_equal(data["series"][key], store[key])
    t, h = store["time"], store["mean_height_m"]
    stats = {s["key"]: s for s in data["stats"]}
    hs = stats["mean_bed_height"]
    assert hs["mean"] == pytest.approx(bm.time_average(t, h, *data["window"]), rel=1e-12)
    # the batch means are the window's (the one rule's: from MSER-5's cut on)
    w0, w1 = data["window"]
    hw = h[(t >= w0 - 1e-12) & (t <= w1 + 1e-12)]
    m = len(hw) // 10
    if len(hw) >= ls.MIN_SAMPLES:
        np.testing.assert_allclose(hs["batch_means"], hw[len(hw) - m * 10:].reshape(10, m)
                                   .mean(axis=1), rtol=1e-12)
        assert hs["verdict"] in ("stationary", "drifting")
    else:  # MSER-5 cut this short run's settling start: too few samples to judge
        assert hs["batch_means"] == [] and hs["verdict"] == "too short", hs
    rule = data["window_rule"]  # the one rule's window (metrics.stationarity)
    assert data["window"] == [rule["start"], rule["end"]] and rule["verdict"] in (
        "stationary", "transient", "drifting", "too short")
    p = read_pressure(case)
    dp = bm.pressure_drop(p["p_bottom"], p["p_top"], 1.2)
    assert data["pressure_steps"] == len(dp) and data["pressure_last_Pa"] == dp[-1]

    # rendered: a non-blank screenshot, and the DOM's numbers are the store's
    png = tmp / "live.png"
    chromium(["--window-size=1320,1400", f"--screenshot={png}",
              (case / "live.html").as_uri()], timeout=120)
    assert png.is_file()
    assert_not_blank(png, min_ink=0.05, min_std=0.05)
    dom = chromium(["--dump-dom", (case / "live.html").as_uri()], timeout=120).stdout
    now = dom_values(dom, "now")
    assert now["simulated_s"] == t[-1] and now["particles_in_box"] == store["n_particles"][-1]
    assert now["n_snapshots"] == len(t)
    assert dom_values(dom, "stats", "data-mean")["mean_bed_height"] == hs["mean"]
    assert page_data(dom)["series"]["mean_height_m"] == data["series"]["mean_height_m"]
    assert dom.count("<svg") >= 4  # three plots and the solid-fraction map
    assert 'src="http' not in dom and 'href="http' not in dom  # self-contained

    # the terminal table prints the same numbers
    text = io.StringIO()
    assert watch(case, terminal=True, once=True, stream=text) == 0
    out = text.getvalue()
    assert "[finished]" in out and re.search(rf"snapshots reduced\s+{len(t)}\b", out)
    # the page is not part of the case's cache key
    key = case_key(case, "v1912")
    (case / "live.html").write_text("changed", encoding="utf-8")
    assert case_key(case, "v1912") == key
    # the state builder never needs the page
    assert live_state(case).data["simulated_s"] == t[-1]


def test_two_writers_of_one_file_do_not_collide(tmp_path):
    """The reducer's poll thread and the final poll (SIGTERM) both refresh live.html; with
    one shared temporary name the second rename found it gone (seen on the reference
    run: '.live.html.tmp -> live.html: No such file')."""
    target = tmp_path / "live.html"
    errors: list[BaseException] = []

    def writer(k: int) -> None:
        try:
            for i in range(200):
                write_atomic(target, f"{k}:{i}\n" * 50)
        except BaseException as exc:  # noqa: BLE001 - the test collects any failure
            errors.append(exc)

    threads = [threading.Thread(target=writer, args=(k,)) for k in range(4)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    assert not errors
    lines = set(target.read_text(encoding="utf-8").splitlines())
    assert len(lines) == 1  # one writer's whole text, never a mix
    assert [p.name for p in tmp_path.iterdir()] == ["live.html"]
