"""The reference runs' tables: Tables 4-5 in the paper's layout (a block per velocity:
experiment, DPM, DPMFoam, TFM from the paper, then this project ± SE and its verdict per
column), the window each velocity was averaged over, and the 2.0 Umf momentum budget.
"""

from __future__ import annotations

import math
from typing import Any

from dpmval.metrics.tables45 import BY_KEY, COLUMNS, VELOCITIES, u_label
from dpmval.report.fmt import (
    pct,
    sig,
)
from dpmval.report.tables.cells import Table, cell, num

SOURCES = ("Experiment", "DPM", "DPMFoam", "TFM")
TABLE_COLUMNS = {"table4": [c for c in COLUMNS if c.table == "table4"],
                 "table5": [c for c in COLUMNS if c.table == "table5"]}
DIGITS = {"mean_bed_height_m": 4, "rms_bed_height_m": 3, "expansion_frequency_Hz": 3,
          "E_tot_J": 4, "E_pot_pct": 3, "E_gran_pct": 3, "E_conv_pct": 3, "E_rot_pct": 2}
HEADS = {"mean_bed_height_m": "⟨h_p⟩_t (m)", "rms_bed_height_m": "RMS⟨h_p⟩ (m)",
         "expansion_frequency_Hz": "expansion freq. (Hz)", "E_tot_J": "E_tot (J)",
         "E_pot_pct": "E_pot (%)", "E_gran_pct": "E_gran (%)", "E_conv_pct": "E_conv (%)",
         "E_rot_pct": "E_rot (%)"}


def _fin(v: Any) -> bool:
    return isinstance(v, int | float) and math.isfinite(float(v))


# Why a value has no SE: the frequency's SE is the frequency study's, which covers windows
# of 2-5 s (metrics.frequency.frequency_se); every other SE is from 0.5 s batch means
NO_SE = {"expansion_frequency_Hz": "no SE: the frequency study covers windows of 2–5 s"}
NO_SE_BATCHES = "no SE: the window holds fewer than two 0.5 s batch means"


def _value(st: dict[str, Any], key: str, se_key: str) -> dict[str, Any]:
    """A project cell: the value ± its SE, or the value marked "(no SE)" with why."""
    v, se = st.get(key), st.get(se_key)
    if not _fin(v):
        return cell("–", "num")
    if _fin(se):
        return cell(f"{sig(v, DIGITS[key])} ± {sig(se, 2)}", "num")
    return cell(f"{sig(v, DIGITS[key])} (no SE)", "num", NO_SE.get(key, NO_SE_BATCHES))


def _verdict_cell(v: dict[str, Any]) -> dict[str, Any]:
    """dev. against the paper's DPMFoam, the tolerance and the verdict of one column."""
    if not _fin(v["dev_pct"]):
        return cell("n/a", "num", v["detail"])
    text = f"{pct(v['dev_pct'], 1)} (±{v['tol_pct']:.1f} %) {v['status']}"
    cls = {"pass": "num good", "fail": "num bad"}.get(v["status"], "num")
    return cell(text, cls, f"{v['basis']}: {v['detail']}")


def velocity_label(run: dict[str, Any] | None) -> str:
    """The project's row label: what it is and how far the run has got."""
    if run is None:
        return "this project: not run yet"
    w = run["window"]
    return (f"this project ({run['t_last']:.2f} s simulated; "
            + (f"window {w['start']:.2f}–{w['end']:.2f} s)" if w["n"] else "no window)"))


def window_note(run: dict[str, Any] | None, u: float, min_s: float) -> str:
    if run is None:
        return f"{u_label(u)} Umf: not run yet."
    w = run["window"]
    text = f"{u_label(u)} Umf: {w['status']}: {w['reason']}"
    if not run["decided"]:
        text += f"; its verdicts are n/a until the stationary window holds {min_s:g} s"
    changes = run["changes"]
    if changes:  # a run that switched a setting half-way says where
        text += "; settings switched: " + "; ".join(
            f"from {c['at_s']:g} s " + ", ".join(f"{k} {v[0]:g} → {v[1]:g}"
                                                   if all(isinstance(x, int | float) for x in v)
                                                   else f"{k} {v[0]} → {v[1]}"
                                                   for k, v in c["changed"].items())
            for c in changes)
    return text + "."


def paper_layout_table(refs: dict[str, Any], table: str) -> Table:
    """Table 4 or 5 with a block per velocity (module docstring)."""
    cols = TABLE_COLUMNS[table]
    n = "4" if table == "table4" else "5"
    what = "bed expansion dynamics" if table == "table4" else "particle-phase energy"
    t = Table(f"table-bed-ref-{n}", f"Table {n} analogue, in the paper's layout: {what}",
              ["U/Umf", "source"] + [HEADS[c.key] for c in cols])
    runs = refs.get("runs") or {}
    for u in VELOCITIES:
        run = runs.get(u)
        rows = (refs.get("paper_rows") or {}).get(u) or {}
        for src in SOURCES:
            r = rows.get(src, {})
            if not any(c.key in r for c in cols):
                continue
            t.add([cell(u_label(u), "num"), cell("DPMFoam (paper)" if src == "DPMFoam" else src)]
                  + [cell((r.get(c.key) or "–").strip() or "–", "num") for c in cols])
        st = run["stats"] if run else {}
        t.add([cell(u_label(u), "num"), cell(velocity_label(run))]
              + [_value(st, c.key, c.se_key) for c in cols], cls="run")
        by_key = {v["key"]: v for v in run["verdicts"]} if run else {}
        t.add([cell(u_label(u), "num"), cell("  vs DPMFoam (paper): dev. (tolerance) verdict")]
              + [_verdict_cell(by_key[c.key]) if c.key in by_key
                 else cell("n/a", "num", "not run yet") for c in cols])
    return t


WINDOW_COLUMNS = ("mean_bed_height_m", "rms_bed_height_m", "expansion_frequency_Hz",
                  "E_tot_J", "E_gran_pct")


def window_table(refs: dict[str, Any]) -> Table:
    """What the window does: each velocity's columns over its window by the one rule and
    over its last 1, 2, 3, 5 s (those after its last switch), each with its SE."""
    cols = [BY_KEY[k] for k in WINDOW_COLUMNS]
    t = Table("table-bed-ref-windows", "What the window does: Tables 4–5 columns over the "
              "one rule's window and over the run's last 1, 2, 3 and 5 s",
              ["U/Umf", "window", "s", "inside the stationary window"]
              + [HEADS[c.key] for c in cols])
    for u in VELOCITIES:
        run = (refs.get("runs") or {}).get(u)
        for w in (run or {}).get("windows") or []:
            inside = ("the rule's own" if w["rule"] else "yes" if w["inside"]
                      else "no: reaches back into the transient")
            t.add([cell(u_label(u), "num"),
                   cell(f"{w['label']}: {w['start']:.2f}–{w['end']:.2f} s"),
                   cell(f"{w['end'] - w['start']:.2f}", "num"), cell(inside)]
                  + [_value(w["stats"], c.key, c.se_key) for c in cols],
                  cls="run" if w["rule"] else "")
    t.note = ("A column that moves by more than its SE between windows is the window's, "
              "not the bed's: the one rule's window (after the last switch, from MSER-5's "
              "cut, no trend) is the one the verdicts use; 5 s is the paper's protocol (a "
              "5 s average of 10–20 s simulated, Sect. 4.2). SE: batch means of 0.5 s; "
              "the frequency's from the frequency study (docs/bed.md).")
    return t


def _code_cell(c: dict[str, Any]) -> dict[str, Any]:
    """refdem − DPMFoam of one column, in combined SE, and its verdict (n/a: why)."""
    if c["status"] == "n/a":
        return cell("n/a", "num", c["detail"])
    text = f"{sig(c['diff'], 2)} ({abs(c['z']):.1f} SE) {c['status']}" if _fin(c["z"]) \
        else c["status"]
    return cell(text, {"pass": "num good", "fail": "num bad"}.get(c["status"], "num"),
                c["detail"])


def protocol_table(refs: dict[str, Any]) -> Table:
    """The paper's protocol on refdem (issue 30 item 5): per velocity refdem's last 5 s of
    20 s beside DPMFoam's run over its stationary window, every column within 2 combined
    SE (:func:`dpmval.report.load.reference.load_protocol`)."""
    proto = refs.get("protocol") or {}
    cols = list(COLUMNS)
    t = Table("table-bed-protocol", f"The paper's protocol on refdem: {proto.get('end_s', 20):g} s "
              f"simulated, statistics over the last {proto.get('window_s', 5):g} s, beside "
              "DPMFoam's runs over their stationary windows",
              ["U/Umf", "source"] + [HEADS[c.key] for c in cols])
    if "error" in proto:
        t.note = f"refdem's protocol runs could not be loaded: {proto['error']}."
        return t
    for u in VELOCITIES:
        row = (proto.get("rows") or {}).get(u)
        if row is None:
            continue
        dpm = row["dpmfoam"]
        t.add([cell(u_label(u), "num"), cell(f"refdem ({row['status']})")]
              + [_value(row["stats"] or {}, c.key, c.se_key) for c in cols], cls="run")
        t.add([cell(u_label(u), "num"), cell("DPMFoam: " + (dpm["window"]["status"] if dpm
                                                             else "not run yet"))]
              + [_value(dpm["stats"] if dpm else {}, c.key, c.se_key) for c in cols])
        t.add([cell(u_label(u), "num"), cell("  refdem − DPMFoam (combined SE) verdict")]
              + [_code_cell(c) for c in row["columns"]])
    t.note = ("refdem runs the paper's protocol where DPMFoam cannot here (20 s take ~5 h "
              "of a 2-core machine on refdem, 42–61 h on DPMFoam at its 7 500–11 000 s of "
              "wall per simulated second): dpmval bed --backend "
              "refdem --profile paper --u-umf U --set end_time=20 with the reference runs' "
              "settings, saved with dpmval bed-state save (docs/refdem-cfd.md). A column "
              "passes when the two codes differ by at most 2 combined SE (bed_codes_se); it "
              "is n/a until refdem's run reaches 20 s and DPMFoam's window holds 3 s.")
    return t


def reference_tables(refs: dict[str, Any]) -> list[Table]:
    """Tables 4 and 5 in the paper's layout, then the 2.0 Umf run's momentum budget."""
    runs = refs.get("runs") or {}
    min_s = refs.get("min_window_s", 3.0)
    t4, t5 = paper_layout_table(refs, "table4"), paper_layout_table(refs, "table5")
    windows = " ".join(window_note(runs.get(u), u, min_s) for u in VELOCITIES)
    t4.note = (f"Windows by the one rule (after a run's last switch, from where MSER-5 on "
               f"⟨h_p⟩ puts the end of the transient, no trend; dpmval/metrics/"
               f"stationarity.py): {windows} SE: batch means of 0.5 s. Frequency: "
               "the estimator the frequency study chose, with its SE from that study "
               "(docs/bed.md). Tolerance per column: max(5 %, the paper's three models' "
               "spread at that velocity, 2 SE) of the paper's DPMFoam (tolerances.csv); "
               "hover a verdict for which part set it. Paper values as printed.")
    t5.note = "TFM has no rotational energy (–). " + " ".join(
        _pressure_note(runs[u]["stats"], u) for u in VELOCITIES if runs.get(u))
    budget = (runs.get(2.0) or {}).get("budget")
    windows_t = window_table(refs)
    return [t4, t5] + ([windows_t] if windows_t.rows else []) + \
        ([budget_table(budget)] if budget and budget["batches"] else []) + \
        ([protocol_table(refs)] if refs.get("protocol") else [])


def _pressure_note(st: dict[str, Any], u: float) -> str:
    return (f"{u_label(u)} Umf: Δp {sig(st.get('pressure_drop_Pa'), 4)} ± "
            f"{sig(st.get('pressure_drop_se_Pa'), 2)} Pa; less the particles' momentum "
            f"change {sig(st.get('pressure_drop_corrected_Pa'), 4)} Pa against the bed "
            f"weight {sig(st['bed_weight_pressure_Pa'], 4)} Pa "
            f"({pct(st.get('pressure_drop_vs_weight_pct'), 1)}).")


def budget_table(b: dict[str, Any]) -> Table:
    """The reference run's Δp·A − (W + dP/dt) split into where it goes (docs/bed.md)."""
    w = b["weight"]
    t = Table("table-bed-ref-budget",
              f"Reference run at 2.0 Umf: where Δp·A − (W + dP/dt) goes, {b['start_s']:.2f}–"
              f"{b['end_s']:.2f} s", ["term", "N", "% of W", "± SE (% of W)"])

    def row(label: str, value: float, se: float | None) -> None:
        t.add([cell(label), num(value, 4), num(100 * value / w, 3),
               num(100 * se / w, 2) if se is not None else cell("")])

    row("Δp·A (time mean)", b["dp_area"], b["dp_area_se"])
    row("W + dP_z/dt (the particles' weight and momentum change)", b["weight_plus_dPdt"],
        b["weight_plus_dPdt_se"])
    row("drag on the particles, −ΣUTrans/Δt", b["drag"], b["drag_se"])
    row("= Δp·A − (W + dP_z/dt)", b["excess"], b["excess_se"])
    row("  gas weight (ρ g A H)", b["gas_weight"], None)
    row("  gas side: Δp·A − gas weight − drag", b["gas_gap"], b["gas_gap_se"])
    row("    of which the 1/A face weighting", b["transmission"], b["transmission_se"])
    row("  − walls' contact forces Σ f_z", -b["walls"], b["walls_se"])
    row("  − unrecorded force on the particles (front/back rebound friction)",
        -b["unrecorded"], b["unrecorded_se"])
    t.note = (f"{int(b['batches'])} batches of {b['batch_s']:g} s (SE: batch means; none "
              "below 4); drag, its transmission and Σ f_z are one sample per 0.01 s "
              "snapshot, kept by the run's reducer (reduced/coupling.csv, from 2.49 s on). "
              "The unrecorded force is W + dP_z/dt − drag − Σ f_z: DPMFoam's rebound on the "
              "symmetry front/back planes (U −= μ·U_t at each centre hit) is the one force "
              "on the particles outside both (docs/bed.md).")
    return t
