"""``live.html``: one self-contained page of a running (or stopped) bed case.

Inline SVG plots and an inline PNG map, no JavaScript and no external resource, so the
file can be copied off a cluster, mailed or opened from a shared file system as it is.
Every number is also in an embedded JSON block (``<script type="application/json"
id="live-data">``) and in ``data-value`` attributes, for tools and tests. Until the run
has finished the page reloads itself (``<meta http-equiv="refresh">``). It is written to
a temporary file and renamed, so a browser never reads half a page.

:class:`LiveHook` is what the reducer calls after a poll (the bed command passes it in,
:func:`hook_from_env`): rate-limited, and an error is logged, never raised (a page must
not stop a run).
"""

from __future__ import annotations

import json
import logging
import math
import os
import time
from pathlib import Path
from typing import Any

import numpy as np

from dpmval.live.pressure import PressureTail
from dpmval.live.state import LiveState, ago, duration, live_state, load_params, since_text
from dpmval.live.svg import COLORS, Plot, esc, fmt, map_svg, thin
from dpmval.outdir import write_atomic

log = logging.getLogger(__name__)

PAGE = "live.html"
RELOAD_S = 60
ENV_SWITCH = "DPMVAL_LIVE"            # "0" turns the page off during runs
ENV_INTERVAL = "DPMVAL_LIVE_INTERVAL"  # minimum seconds between refreshes during a run
DEFAULT_INTERVAL_S = 30.0
CPU_BUDGET = 0.01  # of one core: a refresh that took c CPU s waits >= c / budget

STYLE = """
body{font-family:system-ui,sans-serif;margin:18px;color:#222;max-width:1320px}
h1{font-size:20px;margin:0 0 4px} h2{font-size:15px;margin:18px 0 6px}
.status{font-size:14px;margin:4px 0 8px}
.badge{display:inline-block;padding:2px 8px;border-radius:4px;color:#fff;font-weight:bold}
.running{background:#2ca02c}.finished{background:#1f77b4}.stalled{background:#d62728}
.waiting{background:#888}
.stationary{color:#1a7f1a;font-weight:bold}.transient,.drifting{color:#c0392b;
font-weight:bold}.too-short{color:#888;font-weight:bold}
.bar{height:8px;background:#eee;border-radius:4px;width:420px;margin:4px 0 10px}
.bar div{height:8px;background:#1f77b4;border-radius:4px}
table{border-collapse:collapse;font-size:13px;margin:4px 0}
td,th{border:1px solid #ccc;padding:3px 7px;text-align:left;vertical-align:top}
th{background:#f4f4f4} td.num{text-align:right;font-variant-numeric:tabular-nums}
.cols{display:flex;flex-wrap:wrap;gap:14px;align-items:flex-start}
.verdict{font-size:15px;padding:8px 10px;border:1px solid #ccc;border-radius:6px;
margin:8px 0;background:#fafafa}
small,.note{color:#666;font-size:12px}
"""


def _finite(obj: Any) -> Any:
    """NaN and inf as null: the embedded block must be valid JSON."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items() if not k.startswith("_")}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    if isinstance(obj, np.generic):
        return _finite(obj.item())
    return obj


def _td(value: float | None, text: str | None = None) -> str:
    v = "" if value is None or not math.isfinite(value) else f' data-value="{float(value)!r}"'
    return f'<td class="num"{v}>{esc(text if text is not None else fmt(value))}</td>'


def _pm(mean: float, sem: float) -> str:
    """'mean ± SE', or the mean alone while the SE is not known yet."""
    if not math.isfinite(mean):
        return "–"
    return f"{fmt(mean)} ± {fmt(sem, 2)}" if math.isfinite(sem) else fmt(mean)


def _trend(slope: float, tstat: float) -> str:
    return f"{fmt(slope, 3)}, t = {fmt(tstat, 3)}" if math.isfinite(tstat) else "–"


def _row(key: str, label: str, value: float | None, text: str) -> str:
    return f'<tr data-key="{esc(key)}"><th>{esc(label)}</th>{_td(value, text)}</tr>'


def _now_table(d: dict[str, Any]) -> str:
    n0 = d["n_particles_initial"]
    inbox = d["particles_in_box"]
    rows = [
        _row("simulated_s", "simulated time (reduced)", d["simulated_s"],
             f"{fmt(d['simulated_s'])} of {fmt(d['end_time_s'])} s ({d['progress']:.1%})"),
        _row("solver_time_s", "solver at", d["solver_time_s"],
             f"t = {fmt(d['solver_time_s'], 6)} s, {ago(d['last_step_age_s'])}"),
        _row("n_snapshots", "snapshots reduced", d["n_snapshots"], str(d["n_snapshots"])),
        _row("particles_in_box", "particles in the box", inbox,
             "–" if inbox is None else f"{inbox} of {n0}"
             + (f" ({d['particles_lost']} lost)" if d["particles_lost"] else "")),
        _row("wall_per_simulated_s", "wall time per simulated second",
             d["wall_per_simulated_s"], duration(d["wall_per_simulated_s"])
             + since_text(d)),
        _row("wall_per_step_s", "wall time per step", d["wall_per_step_s"],
             f"{fmt(d['wall_per_step_s'], 3)} s (dt = {fmt(d['dt_s'])} s)"
             if math.isfinite(d["wall_per_step_s"]) else "–"),
        _row("expected_end_s", "expected end", d["expected_end_s"],
             f"t = {fmt(d['expected_end_s'])} s: {d['expected_end_note']}"),
        _row("eta_s", "time left (ETA)", d["eta_s"],
             "done" if d["status"] == "finished" else
             (duration(d["eta_s"]) + (f" → {d['eta_utc']}" if d["eta_utc"] else "")
              + ("" if d["status"] == "running" else " of running"))),
        _row("last_snapshot_age_s", "last snapshot", d["last_snapshot_age_s"],
             ago(d["last_snapshot_age_s"])),
        _row("wall_s_json", "wall time of the run so far (wall_s.json)",
             d["wall_s_json"], duration(d["wall_s_json"])),
        _row("bed_weight_Pa", "bed weight / area (less buoyancy)", d["bed_weight_Pa"],
             f"{fmt(d['bed_weight_Pa'])} Pa"),
    ]
    if "pressure_last_Pa" in d:
        rows.append(_row("pressure_last_Pa", "Δp now", d["pressure_last_Pa"],
                         f"{fmt(d['pressure_last_Pa'])} Pa"))
    if d.get("page_refreshes"):
        rows.append(_row("page_cpu_s_last", "this page's cost", d["page_cpu_s_last"],
                         f"{d['page_cpu_s_last'] * 1e3:.0f} ms CPU per refresh "
                         f"({d['page_refreshes']} so far)"))
    return '<table id="now"><tbody>' + "".join(rows) + "</tbody></table>"


def _stats_table(d: dict[str, Any]) -> str:
    head = ("<thead><tr><th>quantity</th><th>n</th><th>window mean ± SE</th><th>std</th>"
            "<th>trend (/s), t</th><th>verdict</th></tr></thead>")
    body = []
    for s in d["stats"]:
        unit = s["unit"]
        scale, shown = (1e3, "mm") if unit == "m" else (1.0, unit)
        mean = s["mean"] * scale if s["mean"] is not None else math.nan
        sem = s["sem"] * scale if s["sem"] is not None else math.nan
        body.append(
            f'<tr data-key="{esc(s["key"])}"><th>{esc(s["name"])} ({esc(shown)})</th>'
            f'{_td(s["n"], str(s["n"]))}'
            f'<td class="num" data-mean="{s["mean"]!r}" data-sem="{s["sem"]!r}">'
            f'{_pm(mean, sem)}</td>'
            f'{_td(s["std"], fmt(s["std"] * scale if math.isfinite(s["std"]) else math.nan))}'
            f'{_td(s["slope_t"], _trend(s["slope"] * scale, s["slope_t"]))}'
            f'<td class="{esc(s["verdict"].replace(" ", "-"))}" title="{esc(s["reason"])}">'
            f'{esc(s["verdict"])}</td></tr>')
    return f'<table id="stats">{head}<tbody>{"".join(body)}</tbody></table>'


def _batch_table(d: dict[str, Any]) -> str:
    s = next(x for x in d["stats"] if x["key"] == "mean_bed_height")
    if not s["batch_means"]:
        return ""
    edges = s["batch_edges"]
    rows = "".join(f'<tr><th>{k + 1}</th><td class="num">{fmt(edges[k])}–{fmt(edges[k + 1])}'
                   f'</td><td class="num" data-value="{m!r}">{m * 1e3:.2f}</td></tr>'
                   for k, m in enumerate(s["batch_means"]))
    return ('<table id="batches"><thead><tr><th>batch</th><th>t (s)</th>'
            f'<th>&lt;h_p&gt; (mm)</th></tr></thead><tbody>{rows}</tbody></table>')


def _energy_table(d: dict[str, Any]) -> str:
    shares = d["energy_shares_pct"]
    if not shares:
        return ""
    paper = d["paper"]
    rows = []
    for k in ("E_pot", "E_conv", "E_gran", "E_rot"):
        ref = paper.get(f"paper_DPMFoam_{k}_pct")
        rows.append(f'<tr data-key="{k}_pct"><th>{k}</th>{_td(shares[f"{k}_pct"])}'
                    f'{_td(ref, fmt(ref) if ref is not None else "–")}</tr>')
    return ('<table id="energy"><thead><tr><th>share of E_tot (%)</th><th>this run, window'
            '</th><th>paper DPMFoam (Table 5)</th></tr></thead><tbody>' + "".join(rows)
            + "</tbody></table>")


def _arr(d: dict[str, Any], key: str) -> np.ndarray:
    return np.array([np.nan if v is None else v for v in d["series"][key]], float)


def _plots(state: LiveState) -> list[str]:
    d = state.data
    t = _arr(d, "time")
    w0, w1 = d["window"]
    stats = {s["key"]: s for s in d["stats"]}
    out = []
    h = stats["mean_bed_height"]
    xlim = (0.0, max(d["simulated_s"], 1e-9))
    p = Plot("mean particle height <h_p>(t) (Eq. 32)", "t (s)", "<h_p> (mm)", xlim=xlim,
             pid="plot-height")
    rule = d["window_rule"]
    if rule["n"]:  # the window the rule decided (metrics.stationarity)
        p.vspan(w0, w1, "stationary window" if rule["decided"] else "window (not decided)")
    p.line(t, _arr(d, "mean_height_m") * 1e3, "this run")
    if h["batch_means"]:
        e = h["batch_edges"]
        p.segments(e[:-1], e[1:], [m * 1e3 for m in h["batch_means"]], "batch means",
                   COLORS[3])
    if rule["switch_at"] is not None:
        p.vline(rule["switch_at"], "last switch")
    if rule["mser_drop"]:
        p.vline(rule["start"], "MSER-5 cut")
    p.hline((d["paper"].get("paper_DPMFoam_mean_bed_height_m") or math.nan) * 1e3,
            "paper DPMFoam", COLORS[1])
    p.hline((d["paper"].get("paper_Experiment_mean_bed_height_m") or math.nan) * 1e3,
            "experiment", COLORS[2], "2 3")
    out.append(p.render())

    p = Plot("bed pressure drop Δp(t)", "t (s)", "p_bottom − p_top (Pa)", xlim=xlim,
             pid="plot-dp")
    if "_pressure" in d:
        pt, dp = d["_pressure"]
        xm, ym, lo, hi = thin(pt, dp)
        p.band(xm, lo, hi, COLORS[0], "per step: min–max")
        p.line(xm, ym, "per step (mean per pixel)", COLORS[0], 1.0)
        p.line(t, _arr(d, "dp_interval_Pa"), "mean per snapshot interval", COLORS[4], 1.2)
        if len(dp) > 10:  # the start-up spike would hide the rest (as the report's figure)
            sample = dp[::max(1, len(dp) // 100_000)]  # percentiles of 1e6 steps: a sample
            top = 1.2 * max(float(np.percentile(sample, 99)), d["bed_weight_Pa"])
            p.ylim = (min(0.0, float(np.percentile(sample, 1))), top)
    p.hline(d["bed_weight_Pa"], "bed weight / area")
    out.append(p.render())

    p = Plot("energy shares of E_tot (Eqs. 33-38)", "t (s)", "% of E_tot", logy=True,
             xlim=xlim, pid="plot-energy")
    if d["window_rule"]["n"]:
        p.vspan(w0, w1)
    tot = _arr(d, "E_tot_J")
    for k, c in (("E_conv", COLORS[1]), ("E_gran", COLORS[2]), ("E_rot", COLORS[3])):
        with np.errstate(invalid="ignore", divide="ignore"):
            p.line(t, 100 * _arr(d, f"{k}_J") / tot, k, c)
        ref = d["paper"].get(f"paper_DPMFoam_{k}_pct")
        if ref:
            p.hline(ref, "", c, "2 3")
    out.append(p.render())
    return out


def render_page(state: LiveState) -> str:
    d = state.data
    status = d["status"]
    refresh = (f'<meta http-equiv="refresh" content="{RELOAD_S}">'
               if status != "finished" else "")
    name = Path(d["case"]).name
    parent = Path(d["case"]).parent.name
    hstat = next(s for s in d["stats"] if s["key"] == "mean_bed_height")
    mean = (_pm(hstat["mean"] * 1e3, (hstat["sem"] or math.nan) * 1e3) + " mm"
            if hstat["n"] else "–")
    rule = d["window_rule"]
    cls = ("stationary" if rule["decided"] else
           "too-short" if rule["verdict"] in ("stationary", "too short") else rule["verdict"])
    shown = ("decided: Tables 4-5 verdicts apply" if rule["decided"] else
             f"Tables 4-5 verdicts n/a until the stationary window holds "
             f"{fmt(rule['min_window_s'])} s")
    verdict = (f'<div class="verdict" id="verdict">{esc(rule["status"][:1].upper())}'
               f'{esc(rule["status"][1:])}: &lt;h_p&gt; = {esc(mean)} — '
               f'<span class="{esc(cls)}">{esc(rule["verdict"])}</span>: '
               f'{esc(rule["reason"])}; {esc(shown)}.</div>')
    mapfig = ""
    if state.solid_fraction is not None:
        mapfig = map_svg(state.solid_fraction, 1e3 * d["width_m"], 1e3 * d["height_m"],
                         f"solid fraction, t = {fmt(d['snapshot_time_s'])} s (Fig. 7 style)",
                         pid="map")
    plots = _plots(state) if d["n_snapshots"] else []
    blob = json.dumps(_finite(d), separators=(",", ":")).replace("</", "<\\/")
    parts = [
        "<!doctype html>", '<html lang="en"><head><meta charset="utf-8">', refresh,
        f"<title>dpmval live: {esc(parent)}/{esc(name)} — {esc(status)}</title>",
        f"<style>{STYLE}</style></head><body>",
        f"<h1>Fluidized bed, {fmt(d['u_over_umf'])} U<sub>mf</sub> — live</h1>",
        f'<div class="note">{esc(d["case"])}</div>',
        f'<div class="status" id="status"><span class="badge {esc(status)}">{esc(status)}'
        f'</span> {esc(d["status_reason"])} · t = {fmt(d["simulated_s"])} of '
        f'{fmt(d["end_time_s"])} s · {d["np"]} rank(s) · page {esc(d["generated_utc"])}</div>',
        f'<div class="bar"><div style="width:{min(d["progress"], 1) * 100:.1f}%"></div></div>',
        verdict,
        '<div class="cols"><div>', "<h2>Now</h2>", _now_table(d),
        "<h2>Running statistics</h2>", _stats_table(d),
        '<div class="note">The window: after the last recorded switch, from where MSER-5 on '
        "&lt;h_p&gt; puts the end of the transient, no trend in its 10 batch means "
        "(dpmval/metrics/stationarity.py, the rule of the report and bed_summary.csv too); "
        "SE from 0.5 s batch means, as the report's; a trace's verdict is its own trend over "
        "the window (10 batch means). Hover "
        "a verdict for its reason.</div>",
        "</div>", f"<div>{mapfig}</div>", "</div>",
        '<div class="cols">', *plots[:2], "</div>",
        '<div class="cols">', *plots[2:],
        "<div><h2>Energy split over the window (Table 5)</h2>",
        _energy_table(d) or "<p>–</p>", "</div>",
        "<div><h2>Batch means of &lt;h_p&gt;</h2>", _batch_table(d) or "<p>–</p>", "</div>",
        "</div>",
        f'<p class="note">Read from {esc(d["case"])}/reduced (series.csv, snap/*.npz), '
        "postProcessing (pressure), reduced/wall_s.json and case.json; written by "
        "dpmval.live.</p>",
        f'<script type="application/json" id="live-data">{blob}</script>',
        "</body></html>", ""]
    return "\n".join(x for x in parts if x)


class LivePage:
    """Builds and writes the page of one case; keeps the pressure reader between calls."""

    def __init__(self, case: Path | str, params: dict[str, Any] | None = None,
                 out: Path | str | None = None):
        self.case = Path(case)
        self.params = params if params is not None else load_params(self.case)
        self.out = Path(out) if out is not None else self.case / PAGE
        self.pressure = PressureTail(self.case)
        self.cpu_s: list[float] = []  # CPU seconds (this thread) of each write

    def state(self) -> LiveState:
        return live_state(self.case, self.params, self.pressure)

    def write(self) -> LiveState:
        """Build and write the page; it reports what the earlier refreshes cost."""
        c0 = time.thread_time()
        st = self.state()
        st.data["page_refreshes"] = len(self.cpu_s)
        st.data["page_cpu_s_total"] = float(sum(self.cpu_s))
        st.data["page_cpu_s_last"] = self.cpu_s[-1] if self.cpu_s else math.nan
        write_atomic(self.out, render_page(st))
        self.cpu_s.append(time.thread_time() - c0)
        return st


class LiveHook:
    """The reducer's callback: refresh the page after polls that reduced something.

    At most once per ``min_interval_s``, and never more often than a ``CPU_BUDGET``
    share of one core (a refresh that cost c CPU seconds waits c / budget). A final
    poll always refreshes. Errors are logged and swallowed: the run goes on.
    """

    def __init__(self, case: Path | str, params: dict[str, Any],
                 min_interval_s: float = DEFAULT_INTERVAL_S):
        self.page = LivePage(case, params)
        self.min_interval_s = min_interval_s
        self.dirty = True  # a resumed case shows its page at the first poll
        self.last = -math.inf
        self.failed = False

    def __call__(self, reduced: int, final: bool = False) -> None:
        self.dirty = self.dirty or reduced > 0
        if not self.dirty:
            return
        cpu = self.page.cpu_s
        wait = max(self.min_interval_s, cpu[-1] / CPU_BUDGET if cpu else 0.0)
        if not final and time.monotonic() - self.last < wait:
            return
        try:
            self.page.write()
        except Exception as exc:  # a page must never stop a run
            if not self.failed:
                log.warning("live page %s: %s", self.page.out, exc)
            self.failed = True
        self.last = time.monotonic()
        self.dirty = False


def hook_from_env(case: Path | str, params: dict[str, Any]) -> LiveHook | None:
    """The hook a bed run's caller hands its reducer (``on_poll``): ``case/live.html``
    refreshed as snapshots arrive; on unless ``DPMVAL_LIVE=0``, interval from
    ``DPMVAL_LIVE_INTERVAL`` (seconds, default 30). None (and a warning) when the page
    cannot be set up: no page rather than no run."""
    if os.environ.get(ENV_SWITCH, "1").strip().lower() in ("0", "no", "off", "false"):
        return None
    try:
        interval = float(os.environ.get(ENV_INTERVAL, DEFAULT_INTERVAL_S))
    except ValueError:
        log.warning("%s=%r is not a number; using %g s", ENV_INTERVAL,
                    os.environ.get(ENV_INTERVAL), DEFAULT_INTERVAL_S)
        interval = DEFAULT_INTERVAL_S
    try:
        return LiveHook(case, params, min_interval_s=max(interval, 0.0))
    except Exception as exc:  # noqa: BLE001 - no page rather than no run
        log.warning("bed reducer: no live page: %s", exc)
        return None
