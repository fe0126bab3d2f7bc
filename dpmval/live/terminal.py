"""The live page's numbers as a plain-text table, for ``dpmval watch --terminal``."""

from __future__ import annotations

import math
from typing import Any

from dpmval.live.state import LiveState, ago, duration, since_text
from dpmval.live.svg import fmt

CLEAR = "\x1b[H\x1b[2J"  # cursor home, clear screen (a terminal that updates in place)


def _grid(rows: list[list[str]], head: list[str] | None = None) -> list[str]:
    allrows = ([head] if head else []) + rows
    widths = [max(len(r[i]) for r in allrows) for i in range(len(allrows[0]))]
    out = []
    for k, r in enumerate(allrows):
        out.append("  ".join(c.ljust(w) if i == 0 else c.rjust(w)
                             for i, (c, w) in enumerate(zip(r, widths, strict=True))).rstrip())
        if head and k == 0:
            out.append("  ".join("-" * w for w in widths))
    return out


def _pm(mean: float | None, sem: float | None, scale: float) -> str:
    if mean is None or not math.isfinite(mean):
        return "–"
    if sem is None or not math.isfinite(sem):
        return fmt(mean * scale)
    return f"{fmt(mean * scale)} ± {fmt(sem * scale, 2)}"


def table(state: LiveState) -> str:
    d: dict[str, Any] = state.data
    lines = [f"{d['case']}  [{d['status']}] {d['status_reason']}  ({d['generated_utc']})"]
    inbox = d["particles_in_box"]
    now = [
        ["simulated time", f"{fmt(d['simulated_s'])} of {fmt(d['end_time_s'])} s "
                           f"({d['progress']:.1%})"],
        ["solver at", f"t = {fmt(d['solver_time_s'], 6)} s, {ago(d['last_step_age_s'])}"],
        ["snapshots reduced", str(d["n_snapshots"])],
        ["particles in the box", "–" if inbox is None else
         f"{inbox} of {d['n_particles_initial']}"],
        ["wall per simulated s", duration(d["wall_per_simulated_s"]) + since_text(d)],
        ["wall per step", f"{fmt(d['wall_per_step_s'], 3)} s"
         if math.isfinite(d["wall_per_step_s"]) else "–"],
        ["expected end", f"t = {fmt(d['expected_end_s'])} s: {d['expected_end_note']}"],
        ["time left (ETA)", duration(d["eta_s"]) + (f" -> {d['eta_utc']}"
                                                    if d["eta_utc"] else "")],
        ["last snapshot", ago(d["last_snapshot_age_s"])],
        ["wall so far", duration(d["wall_s_json"])],
        ["bed weight / area", f"{fmt(d['bed_weight_Pa'])} Pa"],
    ]
    if "pressure_last_Pa" in d:
        now.append(["dp now", f"{fmt(d['pressure_last_Pa'])} Pa"])
    lines += _grid(now)
    lines += ["", d["window_rule"]["status"]]
    rows = []
    for s in d["stats"]:
        scale, unit = (1e3, "mm") if s["unit"] == "m" else (1.0, s["unit"])
        rows.append([f"{s['name']} ({unit})", str(s["n"]), _pm(s["mean"], s["sem"], scale),
                     fmt(s["slope_t"], 3), s["verdict"]])
    lines += _grid(rows, ["quantity", "n", "mean ± SE", "trend t", "verdict"])
    h = next(s for s in d["stats"] if s["key"] == "mean_bed_height")
    if h["batch_means"]:
        lines.append("batch means <h_p> (mm): "
                     + " ".join(f"{m * 1e3:.2f}" for m in h["batch_means"]))
    rule = d["window_rule"]
    lines.append(f"verdict <h_p>: {rule['verdict']}: {rule['reason']}"
                 + ("" if rule["decided"] else
                    f"; Tables 4-5 n/a until the window holds {fmt(rule['min_window_s'])} s"))
    shares = d["energy_shares_pct"]
    if shares:
        lines.append("energy shares (% of E_tot): " + ", ".join(
            f"{k[:-4]} {fmt(v, 3)}" for k, v in shares.items()))
    return "\n".join(lines)
