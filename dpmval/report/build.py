"""Build ``reports/index.html`` (one self-contained file) and ``reports/validation.pdf``.

``build_report(results, out)`` never raises because results are missing or partial: each
section either shows its tables and figures or says what is missing and which command
produces it. Every table shows where its numbers came from and when they were computed.
"""

from __future__ import annotations

import html
import logging
import os
import re
import shutil
import subprocess
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import jinja2
import markupsafe
import numpy as np
import pandas as pd

import dpmval
from dpmval import paper as paper_data
from dpmval.report import bed_quick as BQ
from dpmval.report import data as D
from dpmval.report import ergun as RE
from dpmval.report import figures as F
from dpmval.report import oblique as RO
from dpmval.report import paths
from dpmval.report import reference_bed as RB
from dpmval.report.fmt import fixed, is_num, pct, seconds, short_key, sig, when

log = logging.getLogger(__name__)

TEMPLATES = Path(__file__).resolve().parent / "templates"
# bed images that are solid-fraction / velocity maps (Figs. 7-9); the rest are plots
# bench CSVs that are derived views of another CSV (their producer draws them as PNGs)
BENCH_SKIP = re.compile(r"pareto", re.I)
MAP_WORDS = re.compile(r"solid|fraction|alpha|velocity|map|snapshot", re.I)


@dataclass
class Table:
    """A rendered table: the template draws every Table the same way (tests parse it)."""

    id: str
    caption: str
    columns: list[str]
    rows: list[list[dict[str, Any]]] = field(default_factory=list)
    note: str = ""
    groups: list[tuple[str, int]] = field(default_factory=list)  # header row above columns

    def add(self, cells: list[Any], cls: str = "") -> None:
        row = [c if isinstance(c, dict) else {"text": c} for c in cells]
        if cls:
            for c in row:
                c["cls"] = (c.get("cls", "") + " " + cls).strip()
        self.rows.append(row)


def cell(text: Any, cls: str = "", title: str = "") -> dict[str, Any]:
    return {"text": "–" if text is None else str(text), "cls": cls, "title": title}


def dev_cell(value: Any, tol: float | None, decimals: int = 2) -> dict[str, Any]:
    """A signed percentage, red when outside ``tol`` (if given)."""
    if not is_num(value):
        return cell("–")
    cls = "num"
    if tol is not None:
        cls += " bad" if abs(float(value)) > tol else " good"
    return cell(pct(value, decimals), cls)


def num(value: Any, n: int = 4) -> dict[str, Any]:
    return cell(sig(value, n), "num")


@dataclass
class Figure:
    id: str
    uri: str
    caption: str


FIGURES_ON = True  # collect(figures=False) turns plotting off (checks-only callers, tests)


def _safe_fig(fid: str, caption: str, fn: Any, *args: Any, **kw: Any) -> Figure | None:
    if not FIGURES_ON:
        return None
    try:
        uri = fn(*args, **kw)
    except Exception as exc:  # noqa: BLE001 - a broken plot must not break the report
        log.warning("figure %s failed: %s: %s", fid, type(exc).__name__, exc)
        return None
    return Figure(fid, uri, caption) if uri else None


def _embedded(images: list[Path], root: Path, prefix: str) -> list[Figure]:
    out = []
    for i, p in enumerate(images):
        uri = F.file_uri(p)
        if uri:
            rel = p.relative_to(root) if p.is_relative_to(root) else p
            out.append(Figure(f"{prefix}-img{i}", uri, f"{p.stem.replace('_', ' ')} "
                              f"(from {rel})"))
    return out


# ---------------------------------------------------------------------------- sections

def collision_tables(sec: D.SectionData) -> list[Table]:
    df = sec.df
    tables = []
    specs = {1: ("Table 1 analogue: normal collision (cases 1–25)", False),
             2: ("Table 2 analogue: tangential collision (cases 26–37)", True)}
    for tab, (caption, tangential) in specs.items():
        sub = df[df["table"] == tab]
        if sub.empty:
            continue
        cols = ["#", "Δt (s)", "CED (J/m³)", "E (Pa)", "CRS"]
        if tangential:
            cols.append("μ")
        groups = [("paper's set-up", len(cols)), ("Interp_max (m)", 3), ("e_estimated", 3),
                  ("t_collision (s)", 3), ("Impulse (N·s)", 3), ("Impulse error vs m·Δv", 2)]
        cols += ["run", "paper", "dev.", "run", "paper", "Δe", "run", "paper", "dev.",
                 "run", "paper", "dev.", "run", "paper"]
        t = Table(f"table-collisions-{tab}", caption, cols, groups=groups)
        for _, r in sub.iterrows():
            exempt = int(r["case"]) in D.IMPULSE_EXEMPT
            cells = [cell(int(r["case"]), "num"), num(r.get("p_dt_s"), 2),
                     num(r.get("p_ced_J_m3"), 2), num(r.get("p_youngs_modulus_Pa"), 2),
                     cell(int(r["p_collision_resolution_steps"]) if is_num(
                         r.get("p_collision_resolution_steps")) else "–", "num")]
            if tangential:
                cells.append(num(r.get("p_friction_mu"), 2))
            def checked(value: Any, tol: float, exempt: bool = exempt) -> dict[str, Any]:
                c = dev_cell(value, None if exempt else tol)
                if exempt:
                    c["title"] = "cases 8–10 are exempt: the paper reports an inaccurate impulse"
                    c["cls"] += " exempt"
                return c
            cells += [num(r.get("interp_max_m"), 4), num(r.get("paper_interp_max_m"), 4),
                      checked(r.get("dev_interp_pct"), D.TOL_INTERP_PAPER_PCT),
                      num(r.get("e_estimated"), 5), num(r.get("paper_e_estimated"), 5),
                      cell(f"{float(r['dev_e']):+.4f}" if is_num(r.get("dev_e")) else "–",
                           "num"),
                      num(r.get("t_collision_s"), 3), num(r.get("paper_t_collision_s"), 3),
                      dev_cell(r.get("dev_t_pct"), None, 1),
                      num(r.get("impulse_Ns"), 5), num(r.get("paper_impulse_Ns"), 5),
                      checked(r.get("dev_impulse_pct"), D.TOL_IMPULSE_PAPER_PCT),
                      checked(r.get("impulse_error_pct"), D.TOL_IMPULSE_THEORY_PCT),
                      dev_cell(r.get("paper_own_error_pct"), None)]
            t.add(cells)
        t.note = ("run = this DPMFoam run; paper = the paper's table; dev. = (run − paper) / "
                  "paper; Δe = run − paper. Red: outside the check's tolerance "
                  "(interpenetration ±2 %, impulse vs paper ±1 %, impulse vs m·Δv ±2 %); "
                  "cases 8–10 are exempt from these checks and shown grey.")
        tables.append(t)
    return tables


def collision_run_table(sec: D.SectionData) -> Table:
    t = Table("table-collisions-runs", "Collision runs: peak force, wall time, case keys",
              ["#", "peak force (N)", "backend", "wall time", "case key"])
    for _, r in sec.df.iterrows():
        key = r.get("key") if isinstance(r.get("key"), str) else None
        t.add([cell(int(r["case"]), "num"), num(r.get("peak_force_N"), 4),
               cell(r.get("backend", "–")), cell(seconds(r.get("wall_s")), "num"),
               cell(short_key(key), "key", key or "")])
    return t


def scene_check_table(failed: pd.DataFrame, limit: int = 40) -> Table:
    cols = [c for c in ("case", "backend", "check", "metric", "value", "reference",
                        "diff_pct", "tol_pct", "kind") if c in failed.columns]
    t = Table("table-collisions-scene-checks", "Failing checks of the collision scene "
              "(checks.csv)", cols)
    for _, r in failed.head(limit).iterrows():
        t.add([num(r[c], 5) if is_num(r[c]) and c not in ("case",) else cell(r[c])
               for c in cols], cls="")
    if len(failed) > limit:
        t.note = f"{len(failed) - limit} more not shown; see checks.csv."
    return t


def agreement_table(agree: pd.DataFrame) -> Table:
    t = Table("table-refdem", "Reference DEM vs DPMFoam: largest relative difference per case",
              ["#", "max relative difference", "quantity", "within 1e-6", "source"])
    for _, r in agree.sort_values("case", na_position="last").iterrows():
        v = float(r["max_rel_diff"])
        ok = v <= D.TOL_REFDEM_REL
        t.add([cell(int(r["case"]) if is_num(r.get("case")) else "–", "num"),
               cell(sig(v, 3), "num " + ("good" if ok else "bad")), cell(r.get("quantity")),
               cell("yes" if ok else "no", "good" if ok else "bad"), cell(r.get("source"))])
    return t


def pnum(r: dict[str, Any], m: str, n: int) -> dict[str, Any]:
    """A paper value as the paper prints it, or this run's value to ``n`` figures."""
    text = (r.get("raw") or {}).get(m)
    if text not in (None, ""):
        return cell(text, "num")
    return num(r.get(m), n)


def bed_tables(sec: D.SectionData, paper: dict[str, pd.DataFrame]) -> tuple[list[Table], dict]:
    rows4 = D.bed_comparison(sec, paper, "table4", ("mean_bed_height_m", "rms_bed_height_m",
                                                    "expansion_frequency_Hz"))
    rows5 = D.bed_comparison(sec, paper, "table5", ("E_tot_J", "E_pot_pct", "E_gran_pct",
                                                    "E_conv_pct", "E_rot_pct"))
    t4 = Table("table-bed-4", "Table 4 analogue: bed expansion dynamics",
               ["source", "U/Umf", "⟨h_p⟩_t (m)", "dev.", "RMS⟨h_p⟩ (m)", "dev.",
                "expansion freq. (Hz)", "dev.", "simulated (s)"])
    for r in rows4:
        run = r["kind"] == "run"
        dev = r.get("dev", {})
        t4.add([cell(_source_label(r)), num(r["u"], 3),
                pnum(r, "mean_bed_height_m", 3),
                dev_cell(dev.get("mean_bed_height_m"), None, 1) if run else cell(""),
                pnum(r, "rms_bed_height_m", 2),
                dev_cell(dev.get("rms_bed_height_m"), None, 0) if run else cell(""),
                pnum(r, "expansion_frequency_Hz", 2),
                dev_cell(dev.get("expansion_frequency_Hz"), None, 0) if run else cell(""),
                num(r.get("simulated_s"), 3) if run else cell("20 (avg. 5)" if
                                                              r["source"] != "Experiment"
                                                              else "")],
               cls="run" if run else "")
    t4.note = ("Experiment, DPM, TFM: Goldschmidt via the paper; DPMFoam (paper): the paper's "
               "run; dev. = this run vs the paper's DPMFoam; paper values as printed.")
    if any(r.get("paper_setup") in ("no", "material-differs") for r in rows4):
        t4.note += " † this run's set-up differs from the paper's (see Bed runs)."
    t5 = Table("table-bed-5", "Table 5 analogue: particle-phase energy",
               ["source", "U/Umf", "E_tot (J)", "dev.", "E_pot/E_tot (%)", "E_gran/E_tot (%)",
                "E_conv/E_tot (%)", "E_rot/E_tot (%)"])
    for r in rows5:
        run = r["kind"] == "run"
        dev = r.get("dev", {})
        t5.add([cell(_source_label(r)), num(r["u"], 3), pnum(r, "E_tot_J", 3),
                dev_cell(dev.get("E_tot_J"), None, 1) if run else cell(""),
                pnum(r, "E_pot_pct", 3), pnum(r, "E_gran_pct", 2),
                pnum(r, "E_conv_pct", 3), pnum(r, "E_rot_pct", 2)],
               cls="run" if run else "")
    t5.note = "TFM has no rotational energy (–)."
    return [t4, t5], {"rows4": rows4, "rows5": rows5}


def reference_tables(ref: dict[str, Any]) -> list[Table]:
    """Tables 4-5 of the reference run (± SE) under the paper's four rows at 2.0 Umf."""
    st, rows = ref["stats"], RB.paper_rows()
    label = f"this project's reference run ({ref['t_last']:.2f} s simulated)"
    t4 = Table("table-bed-ref-4", "Reference run, Table 4 at 2.0 Umf: bed expansion",
               ["source", "⟨h_p⟩_t (m)", "± SE", "dev.", "RMS⟨h_p⟩ (m)", "± SE", "dev.",
                "frequency (Hz)", "± SE", "dev."])
    t5 = Table("table-bed-ref-5", "Reference run, Table 5 at 2.0 Umf: particle-phase energy",
               ["source", "E_tot (J)", "± SE", "dev.", "E_pot (%)", "± SE", "E_gran (%)",
                "± SE", "E_conv (%)", "± SE", "E_rot (%)", "± SE"])
    for src in ("Experiment", "DPM", "DPMFoam", "TFM"):
        r = rows.get(src, {})
        if "mean_bed_height_m" in r:
            t4.add([cell(src if src != "DPMFoam" else "DPMFoam (paper)"),
                    cell(r["mean_bed_height_m"], "num"), cell(""), cell(""),
                    cell(r["rms_bed_height_m"], "num"), cell(""), cell(""),
                    cell(r["expansion_frequency_Hz"], "num"), cell(""), cell("")])
        if "E_tot_J" in r:
            t5.add([cell(src if src != "DPMFoam" else "DPMFoam (paper)"),
                    cell(r["E_tot_J"], "num"), cell(""), cell("")]
                   + [c for k in ("E_pot", "E_gran", "E_conv", "E_rot")
                      for c in (cell(r.get(f"{k}_pct") or "–", "num"), cell(""))])
    foam = rows["DPMFoam"]

    def dev(key: str) -> dict[str, Any]:
        return dev_cell(RB.deviation(st[key], float(foam[key])), None, 1)

    t4.add([cell(label), num(st["mean_bed_height_m"], 4), num(st["mean_bed_height_se_m"], 2),
            dev("mean_bed_height_m"), num(st["rms_bed_height_m"], 3),
            num(st["rms_bed_height_se_m"], 2), dev("rms_bed_height_m"),
            num(st["expansion_frequency_Hz"], 3), num(st["expansion_frequency_se_Hz"], 2),
            dev("expansion_frequency_Hz")], cls="run")
    t5.add([cell(label), num(st["E_tot_J"], 4), num(st["E_tot_se_J"], 2), dev("E_tot_J")]
           + [c for k in ("E_pot", "E_gran", "E_conv", "E_rot")
              for c in (num(st[f"{k}_pct"], 3), num(st[f"{k}_se_pct"], 2))], cls="run")
    note = (f"Window {st['window_start_s']:.2f}–{st['window_end_s']:.2f} s "
            f"({st['window_s']:.2f} s; the paper averages 15–20 s). SE: batch means over "
            f"{st['n_batches']} batches of 0.5 s (frequency: batches of 1 s). dev. = against "
            "the paper's DPMFoam row.")
    t4.note = note
    t5.note = (f"Δp {sig(st.get('pressure_drop_Pa'), 4)} ± "
               f"{sig(st.get('pressure_drop_se_Pa'), 2)} Pa; less the particles' momentum "
               f"change {sig(st.get('pressure_drop_corrected_Pa'), 4)} Pa against the bed "
               f"weight {sig(st['bed_weight_pressure_Pa'], 4)} Pa "
               f"({pct(st.get('pressure_drop_vs_weight_pct'), 1)}). TFM has no rotational "
               "energy.")
    return [t4, t5]


def _source_label(r: dict[str, Any]) -> str:
    if r["kind"] == "run":
        label = f"this run ({r['profile']})" if r.get("profile") else "this run (DPMFoam)"
        return label + (" †" if r.get("paper_setup") in ("no", "material-differs") else "")
    return "DPMFoam (paper)" if r["source"] == "DPMFoam" else str(r["source"])


def bed_run_table(sec: D.SectionData) -> Table:
    cols = [c for c in ("u_over_umf", "label", "profile", "paper_setup", "n_particles",
                        "particles_lost", "np", "dt", "youngs_modulus", "simulated_s",
                        "wall_s", "wall_s_per_simulated_s", "key") if c in sec.df.columns]
    labels = {"u_over_umf": "U/Umf", "n_particles": "particles", "np": "MPI ranks",
              "simulated_s": "simulated (s)", "wall_s": "wall time", "key": "case key",
              "label": "run", "profile": "profile", "paper_setup": "paper's set-up?",
              "particles_lost": "lost", "dt": "Δt (s)", "youngs_modulus": "E (Pa)",
              "wall_s_per_simulated_s": "wall s per simulated s"}
    t = Table("table-bed-runs", "Bed runs", [labels[c] for c in cols])
    for _, r in sec.df.iterrows():
        row = []
        for c in cols:
            v = r.get(c)
            if c == "wall_s":
                row.append(cell(seconds(v), "num"))
            elif c == "key":
                k = v if isinstance(v, str) else None
                row.append(cell(short_key(k), "key", k or ""))
            elif c in ("n_particles", "np", "particles_lost"):
                row.append(cell(int(v) if is_num(v) else "–", "num"))
            elif c in ("label", "profile", "paper_setup"):
                row.append(cell(v if isinstance(v, str) else "–"))
            else:
                row.append(num(v, 4))
        t.add(row)
    return t


def ergun_table(sec: D.SectionData) -> Table:
    t = Table("table-ergun", "Fig. 12 data: bed pressure drop against gas velocity",
              ["U (m/s)", "U/Umf", "Δp (Pa)", "std (Pa)", "Ergun (Pa)", "dev.",
               "bed weight (Pa)", "dev.", "voidage", "regime", "checked against", "wall time"])
    for _, r in sec.df.iterrows():
        chk = r.get("check", "")
        t.add([num(r.get("u_m_s"), 4), num(r.get("u_over_umf"), 3), num(r.get("dp_Pa"), 4),
               num(r.get("dp_std_Pa"), 2), num(r.get("dp_ergun_Pa"), 4),
               dev_cell(r.get("dev_ergun_pct"), D.TOL_ERGUN_PCT if chk == "ergun" else None, 1),
               num(r.get("dp_bed_weight_Pa"), 4),
               dev_cell(r.get("dev_weight_pct"), D.TOL_BED_WEIGHT_PCT if chk == "weight"
                        else None, 1),
               num(r.get("voidage"), 4), cell(r.get("regime", "–")),
               cell({"ergun": f"Ergun ±{D.TOL_ERGUN_PCT:g} %",
                     "weight": f"bed weight ±{D.TOL_BED_WEIGHT_PCT:g} %"}.get(chk, "–")),
               cell(seconds(r.get("wall_s")), "num")])
    t.note = (f"Points below {D.ERGUN_BELOW_UMF:g} Umf are checked against Ergun's Eq. 41, "
              f"points above {D.BED_WEIGHT_ABOVE_UMF:g} Umf against the bed weight (Eq. 40); "
              "points in between (around fluidisation) are shown but not checked.")
    return t


def bench_tables(sec: D.SectionData) -> list[Table]:
    tables = []
    for i, e in enumerate(sec.extra.get("entries", [])):
        obj = e.get("obj")
        nested = {}
        items = e["items"]
        if isinstance(obj, dict):
            # a dict of uniform dicts (e.g. one entry per backend/stiffness) -> its own table
            nested = {k: v for k, v in obj.items() if isinstance(v, dict) and v
                      and all(isinstance(x, dict) for x in v.values())
                      and len({tuple(x) for x in v.values()}) == 1}
            items = D._flatten({k: v for k, v in obj.items() if k not in nested})
        t = Table(f"table-bench-{i}", f"Benchmark {e['name']} ({e['path'].name}, "
                  f"{when(e['mtime'])})", ["quantity", "value"])
        for k, v in items:
            t.add([cell(k), cell(sig(v, 4) if is_num(v) else v, "num" if is_num(v) else "")])
        tables.append(t)
        for j, (name, sub) in enumerate(nested.items()):
            inner = list(next(iter(sub.values())))
            st = Table(f"table-bench-{i}-{j}", f"{e['name']}: {name}", [""] + inner)
            for rk, rv in sub.items():
                st.add([cell(rk)] + [num(rv.get(c), 4) if is_num(rv.get(c)) else
                                     cell(rv.get(c)) for c in inner])
            tables.append(st)
    return tables


def csv_table(tid: str, caption: str, df: pd.DataFrame, max_cols: int = 14) -> Table:
    """Any small CSV as a table (numbers to 4 significant figures)."""
    cols = list(df.columns[:max_cols])
    t = Table(tid, caption, cols)
    for _, r in df.iterrows():
        t.add([num(r[c], 4) if is_num(r[c]) and not isinstance(r[c], np.bool_)
               else cell("" if pd.isna(r[c]) else r[c])
               for c in cols])
    if len(df.columns) > max_cols:
        t.note = f"{len(df.columns) - max_cols} more column(s) in the CSV."
    return t


def markdown_lite(text: str) -> str:
    """Headings, lists, pipe tables, paragraphs, `code`, **bold**, *em*: enough for notes."""
    out: list[str] = []
    para: list[str] = []
    table: list[str] = []
    in_list = False

    def inline(s: str) -> str:
        s = html.escape(s)
        s = re.sub(r"`([^`]+)`", r"<code>\1</code>", s)
        s = re.sub(r"\*\*([^*]+)\*\*", r"<strong>\1</strong>", s)
        return re.sub(r"(?<![\w*])\*([^*\s][^*]*)\*(?![\w*])", r"<em>\1</em>", s)

    def flush() -> None:
        nonlocal para, table, in_list
        if para:
            out.append("<p>" + inline(" ".join(para)) + "</p>")
            para = []
        if table:
            rows = [[c.strip() for c in r.strip().strip("|").split("|")] for r in table
                    if not re.fullmatch(r"\|?[\s:|-]+\|?", r.strip())]
            if rows:
                out.append('<table class="md"><thead><tr>' + "".join(
                    f"<th>{inline(c)}</th>" for c in rows[0]) + "</tr></thead><tbody>")
                for r in rows[1:]:
                    out.append("<tr>" + "".join(f"<td>{inline(c)}</td>" for c in r) + "</tr>")
                out.append("</tbody></table>")
            table = []
        if in_list:
            out.append("</ul>")
            in_list = False

    for line in text.splitlines():
        s = line.strip()
        if not s:
            flush()
            continue
        m = re.match(r"(#+)\s+(.*)", s)
        if s.startswith("|"):
            if para or in_list:
                flush()
            table.append(s)
        elif m:
            flush()
            level = min(len(m.group(1)) + 3, 6)
            out.append(f"<h{level}>{inline(m.group(2))}</h{level}>")
        elif re.match(r"([-*]|\d+\.)\s+", s):
            if para or table:
                flush()
            if not in_list:
                out.append("<ul>")
                in_list = True
            out.append("<li>" + inline(re.sub(r"^([-*]|\d+\.)\s+", "", s)) + "</li>")
        elif in_list and line.startswith("  "):
            out[-1] = out[-1][:-5] + " " + inline(s) + "</li>"
        else:
            if table:
                flush()
            para.append(s)
    flush()
    return "\n".join(out)


def freshness_view(sec: D.SectionData, root: Path) -> dict[str, Any]:
    fr = sec.freshness
    rel = (sec.table_path.relative_to(root) if sec.table_path and
           sec.table_path.is_relative_to(root) else sec.table_path)
    view = {"file": str(rel) if rel else "", "written": when(fr.written_at),
            "run": (f"{when(fr.run_at[0])} – {when(fr.run_at[1])}" if fr.run_at and
                    fr.run_at[0] != fr.run_at[1] else when(fr.run_at[0]) if fr.run_at
                    else ""),
            "stale": fr.stale, "code_file": fr.code_file, "code_at": when(fr.code_changed_at)}
    return view


# ---------------------------------------------------------------------------- build

def collect(results: Path, *, figures: bool = True) -> dict[str, Any]:
    """Everything the template needs, from whatever results exist under ``results``."""
    global FIGURES_ON
    FIGURES_ON = figures
    try:
        return _collect(Path(results))
    finally:
        FIGURES_ON = True


def _collect(results: Path) -> dict[str, Any]:
    layout = paths.Layout(results)
    problems: list[str] = []
    paper = D.load_paper()
    secs: dict[str, D.SectionData] = {}
    for name, loader in (("collisions", lambda: D.load_collisions(layout, paper)),
                         ("bed", lambda: D.load_bed(layout)),
                         ("ergun", lambda: D.load_ergun(layout)),
                         ("bench", lambda: D.load_bench(layout))):
        try:
            secs[name] = loader()
        except Exception as exc:  # noqa: BLE001 - a broken section must not break the rest
            log.exception("loading %s results failed", name)
            s = D.SectionData(name, paths.SECTIONS[name].command)
            s.problems.append(f"could not load the results: {type(exc).__name__}: {exc}")
            secs[name] = s
    checks: list[D.Check] = []
    for name, fn in (("collisions", D.collision_checks), ("bed", D.bed_checks),
                     ("ergun", D.ergun_checks)):
        try:
            new = fn(secs[name])
        except Exception as exc:  # noqa: BLE001
            log.exception("checks of %s failed", name)
            new = [D.Check(name, f"{name} checks", "–", "fail",
                           detail=f"evaluating the checks raised {type(exc).__name__}: {exc}",
                           anchor=name)]
        for c in new:
            c.stale = secs[name].freshness.stale and c.status in ("pass", "fail")
            c.computed = when(secs[name].freshness.written_at) if c.status in (
                "pass", "fail", "n/a") else ""
        checks.extend(new)

    try:
        reference = RB.load()
    except Exception as exc:  # noqa: BLE001 - a broken state must not break the report
        log.exception("loading the reference bed run failed")
        problems.append(f"reference bed run: {type(exc).__name__}: {exc}")
        reference = None
    checks.extend(RB.checks(reference))
    try:
        checks.extend(BQ.checks(results))
    except Exception as exc:  # noqa: BLE001 - a broken check must not break the report
        log.exception("quick bed checks failed")
        checks.append(D.Check("bed", "quick bed checks", "–", "fail",
                              detail=f"evaluating them raised {type(exc).__name__}: {exc}",
                              anchor="bed"))
    oblique = RO.load(results)  # dpmval oblique (friction), Table 2's tangential impulse
    checks.extend(RO.checks(oblique, secs["collisions"]))

    ctx: dict[str, Any] = {"checks": checks, "problems": problems, "sections": {}}
    counts = {s: sum(1 for c in checks if c.status == s) for s in ("pass", "fail", "missing",
                                                                     "n/a")}
    counts["stale"] = sum(1 for c in checks if getattr(c, "stale", False))
    ctx["counts"] = counts
    ctx["overall"] = ("fail" if counts["fail"] else "incomplete" if counts["missing"] or
                      counts["stale"] else "pass")

    # collisions
    c = secs["collisions"]
    cv: dict[str, Any] = {"data": c, "fresh": freshness_view(c, results), "tables": [],
                          "figures": [], "images": _embedded(c.images, results, "col"),
                          "overlay": None, "agreement": None, "theory": "",
                          "scene_checks": None,
                          "notes": markdown_lite(c.extra["inferences"])
                          if c.extra.get("inferences") else None}
    if c.present:
        cv["tables"] = collision_tables(c) + [collision_run_table(c)]
        params = {int(r["case"]): {k[2:]: r[k] for k in r.index if k.startswith("p_")}
                  for _, r in c.df.iterrows()}
        for p in (paper.get("table1"), paper.get("table2")):
            if p is not None:
                for _, r in p.iterrows():
                    params.setdefault(int(r["case"]), r.to_dict())
        main = c.extra.get("main_backend", "openfoam")
        cv["figures"] = [f for f in (
            _safe_fig("fig-impulse", "Impulse error against the theoretical m·Δv per case: "
                      "this run (bars) and the paper (diamonds); the band is the ±2 % "
                      "tolerance.", F.impulse_errors, c.df, D.TOL_IMPULSE_THEORY_PCT,
                      D.IMPULSE_EXEMPT),
            _safe_fig("fig-force", "Fig. 5 analogue: contact force against time from the "
                      "force–time curves.", F.force_curves, c.extra.get("curves", []), params,
                      main),
        ) if f]
        cv["overlay"] = _safe_fig("fig-overlay", "DPMFoam (solid) against the reference DEM "
                                  "(dashed); bottom: pointwise difference relative to the "
                                  "peak force.", F.refdem_overlay, c.extra.get("curves", []),
                                  main)
        agree = c.extra.get("agreement")
        if agree is not None and not agree.empty:
            cv["agreement"] = agreement_table(agree)
        theory = []
        for tab in (1, 2):
            vals = D.col(c.df[c.df["table"] == tab], "impulse_theory_Ns").dropna().unique()
            if len(vals):
                theory.append(f"{' / '.join(sig(v, 5) for v in sorted(vals)[:3])} N·s "
                              f"(Table {tab})")
        cv["theory"] = "; ".join(theory)
        sc = c.extra.get("scene_checks")
        if sc is not None and len(sc):
            failed = sc[~sc["passed"]]
            cv["scene_checks"] = {"n": len(sc), "passed": int(sc["passed"].sum()),
                                  "table": scene_check_table(failed) if len(failed) else None}
    elif c.extra.get("curves"):
        cv["figures"] = [f for f in (_safe_fig("fig-force", "Force–time curves.",
                                               F.force_curves, c.extra["curves"], {}),) if f]
    ctx["sections"]["collisions"] = cv
    ctx["sections"]["oblique"] = RO.view(oblique, secs["collisions"], Table, num, cell,
                                         dev_cell)

    # bed
    b = secs["bed"]
    # maps grouped by kind, so one quantity's maps at each velocity sit side by side
    maps = sorted((p for p in b.images if MAP_WORDS.search(p.stem)),
                  key=lambda p: (p.stem, str(p)))
    bv: dict[str, Any] = {"data": b, "fresh": freshness_view(b, results), "tables": [],
                          "figures": [], "images": _embedded(maps, results, "bedmap"),
                          "other_images": _embedded([p for p in b.images if p not in maps],
                                                    results, "bedimg")}
    bed_tabs, rows = bed_tables(b, paper)
    if b.present:
        bv["tables"] = bed_tabs + [bed_run_table(b)]
        bv["figures"] = [f for f in (
            _safe_fig("fig-bed-h", "Table 4: ⟨h_p⟩_t by source.", F.bed_bars, rows["rows4"],
                      "mean_bed_height_m", "⟨h_p⟩_t (mm)", 1e3),
            _safe_fig("fig-bed-e", "Table 5: E_tot by source.", F.bed_bars, rows["rows5"],
                      "E_tot_J", "E_tot (J)"),
        ) if f]
        sim = D.col(b.df, "simulated_s")
        bv["short"] = float(sim.max()) if sim.notna().any() and sim.max() < 10 else None
    else:
        bv["paper_tables"] = bed_tabs  # still worth showing what the run will be held to
    bv["series_figures"] = [f for f in (
        _safe_fig("fig-bed-height", "Fig. 10 analogue: mean particle height ⟨h_p⟩ (Eq. 32) "
                  "against time.", F.bed_heights, b.extra.get("heights", [])),
        _safe_fig("fig-bed-energy", "Fig. 11 analogue: particle-phase energies (Eqs. 33–38) "
                  "against time, log scale so granular and rotational parts are visible.",
                  F.bed_energies, b.extra.get("energies", [])),
    ) if f]
    if reference is not None:
        bv["reference"] = {
            "tables": reference_tables(reference),
            "figures": [f for f in (_safe_fig(
                "fig-bed-ref", "Reference run at 2.0 Umf: ⟨h_p⟩ against time with the "
                "averaging window, and the window's time-averaged solid fraction and vertical "
                "particle velocity (Figs. 8–10 analogues).", RB.figure, reference),) if f],
            "state": reference["state"], "dir": reference["dir"],
            "t_last": reference["t_last"], "decided": reference["decided"]}
    ctx["sections"]["bed"] = bv

    # ergun
    e = secs["ergun"]
    ev: dict[str, Any] = {"data": e, "fresh": freshness_view(e, results), "tables": [],
                          "figures": [], "images": _embedded(e.images, results, "erg")}
    if e.present:
        ev["tables"] = [ergun_table(e)] + RE.tables(e, Table, num, cell, dev_cell, seconds,
                                                    D.TOL_ERGUN_PCT)
        ev["figures"] = [f for f in (_safe_fig(
            "fig-ergun", "Fig. 12 analogue: bed pressure drop against superficial velocity, "
            "with Ergun's correlation and the bed weight per unit area.", F.ergun, e.df,
            D.ERGUN_BELOW_UMF, D.BED_WEIGHT_ABOVE_UMF),) if f]
    ctx["sections"]["ergun"] = ev

    # bench
    bn = secs["bench"]
    nv: dict[str, Any] = {"data": bn, "fresh": freshness_view(bn, results),
                          "tables": bench_tables(bn) if bn.present else [], "figures": [],
                          "images": _embedded(bn.images, results, "bench")}
    for i, t in enumerate(bn.extra.get("tables", [])):
        if BENCH_SKIP.search(t["path"].name):
            continue
        rel = t["path"].relative_to(results / "bench") if t["path"].is_relative_to(
            results / "bench") else Path(t["path"].name)
        for fn, what in ((F.runtime_vs_error, "run time against error"),
                         (F.stability_map, "stability map")):
            f = _safe_fig(f"fig-bench-{i}-{what[:4]}", f"{what.capitalize()} from "
                          f"bench/{rel}.", fn, t["df"], str(rel.with_suffix("")))
            if f:
                nv["figures"].append(f)
        if len(t["df"]) <= 30:
            nv["tables"].append(csv_table(f"table-bench-csv-{i}", f"bench/{rel}", t["df"]))
    ctx["sections"]["bench"] = nv

    # provenance
    ctx["provenance"] = D.provenance_rows(secs)
    ctx["git"] = D.git_info()
    ctx["foam"] = D.foam_info()
    ctx["paper_dir"] = paper_data.location()
    ctx["results_dir"] = str(results.resolve())
    ctx["version"] = dpmval.__version__
    ctx["generated"] = time.strftime("%Y-%m-%d %H:%M:%S %Z")
    ctx["commands"] = {n: s.command for n, s in paths.SECTIONS.items()}
    return ctx


def ticks(text: Any) -> markupsafe.Markup:
    """Escape, then show `command` spans as code."""
    escaped = str(markupsafe.escape(text))
    return markupsafe.Markup(re.sub(r"`([^`]+)`", r"<code>\1</code>", escaped))


def _env() -> jinja2.Environment:
    env = jinja2.Environment(loader=jinja2.FileSystemLoader(str(TEMPLATES)),
                             autoescape=jinja2.select_autoescape(["html", "j2"]),
                             undefined=jinja2.StrictUndefined, trim_blocks=True,
                             lstrip_blocks=True)
    env.filters.update(sig=sig, pct=pct, fixed=fixed, seconds=seconds, when=when,
                       short_key=short_key, ticks=ticks)
    return env


def render_html(ctx: dict[str, Any]) -> str:
    return _env().get_template("index.html.j2").render(**ctx)


# ---------------------------------------------------------------------------- PDF
#
# Why headless Chromium: the PDF is then the very same document as index.html (one
# template, one stylesheet with @media print), it renders the embedded base64 figures
# exactly as a browser does, and it is a single Debian package (`chromium`) that the tests
# need anyway for the screenshot. WeasyPrint would add pango/cairo and a fast-moving API;
# LaTeX is far heavier. If no Chromium is available or it fails, a matplotlib PdfPages
# fallback (no extra dependency) still writes a figure+summary PDF, so `make report`
# never fails for want of a browser.

CHROMIUM_NAMES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")
CHROMIUM_FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                  "--no-first-run", "--disable-background-networking",
                  "--disable-component-update", "--disable-sync", "--disable-dev-shm-usage",
                  "--disable-extensions", "--hide-scrollbars", "--mute-audio")


def find_chromium() -> str | None:
    env = os.environ.get("DPMVAL_CHROMIUM")
    if env:
        return env if shutil.which(env) or Path(env).is_file() else None
    for name in CHROMIUM_NAMES:
        path = shutil.which(name)
        if path:
            return path
    return None


def chromium(args: list[str], timeout: float = 180) -> subprocess.CompletedProcess:
    """Run headless Chromium with a throw-away profile."""
    exe = find_chromium()
    if exe is None:
        raise FileNotFoundError("no chromium on PATH (Debian: apt-get install chromium)")
    with tempfile.TemporaryDirectory(prefix="dpmval-chromium-") as profile:
        cmd = [exe, *CHROMIUM_FLAGS, f"--user-data-dir={profile}", *args]
        return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout,
                              stdin=subprocess.DEVNULL, env={**os.environ, "HOME": profile})


def pdf_chromium(html_path: Path, pdf_path: Path) -> None:
    tmp = pdf_path.with_suffix(".pdf.tmp")
    tmp.unlink(missing_ok=True)
    proc = chromium(["--no-pdf-header-footer", "--print-to-pdf-no-header",
                     "--run-all-compositor-stages-before-draw", "--virtual-time-budget=10000",
                     f"--print-to-pdf={tmp}", html_path.resolve().as_uri()])
    if not tmp.is_file() or tmp.stat().st_size < 1000 or tmp.read_bytes()[:4] != b"%PDF":
        tmp.unlink(missing_ok=True)
        raise RuntimeError(f"chromium wrote no PDF (exit {proc.returncode}): "
                           f"{proc.stderr.strip()[-400:]}")
    os.replace(tmp, pdf_path)


def pdf_matplotlib(ctx: dict[str, Any], pdf_path: Path) -> None:
    """Fallback PDF: a summary page with the checks, then every figure on its own page."""
    import base64
    import io
    import textwrap

    import matplotlib.image as mpimg
    import matplotlib.pyplot as plt
    from matplotlib.backends.backend_pdf import PdfPages

    with PdfPages(pdf_path) as pdf:
        fig = plt.figure(figsize=(8.27, 11.69))
        fig.text(0.07, 0.95, "DPMFoam validation report (Fernandes et al. 2018)",
                 fontsize=15, weight="bold")
        fig.text(0.07, 0.925, f"generated {ctx['generated']} · dpmval {ctx['version']} · "
                 f"commit {ctx['git']['commit'][:12]} · OpenFOAM {ctx['foam'].get('version')}",
                 fontsize=8)
        y = 0.88
        for c in ctx["checks"]:
            colour = {"pass": "#1e7b34", "fail": "#b3261e"}.get(c.status, "#8a6d00")
            fig.text(0.07, y, c.status.upper(), fontsize=9, color=colour, weight="bold")
            line = f"{c.name}  [{c.tolerance}]  {c.measured}  {c.detail}"
            for k, part in enumerate(textwrap.wrap(line, 105)[:2]):
                fig.text(0.17, y - k * 0.016, part, fontsize=8)
            y -= 0.04
        fig.text(0.07, 0.04, "Fallback PDF (Chromium unavailable): tables are in index.html.",
                 fontsize=8, style="italic")
        pdf.savefig(fig)
        plt.close(fig)
        for sec in ctx["sections"].values():
            for f in (sec.get("figures", []) + sec.get("series_figures", [])
                      + ([sec["overlay"]] if sec.get("overlay") else [])):
                if not f.uri.startswith("data:image/png"):
                    continue
                img = mpimg.imread(io.BytesIO(base64.b64decode(f.uri.split(",", 1)[1])))
                fig = plt.figure(figsize=(8.27, 11.69))
                ax = fig.add_axes([0.05, 0.3, 0.9, 0.62])
                ax.imshow(img)
                ax.axis("off")
                fig.text(0.07, 0.26, "\n".join(textwrap.wrap(f.caption, 100)), fontsize=9,
                         va="top")
                pdf.savefig(fig)
                plt.close(fig)


def build_report(results: Path | str, out: Path | str, *, pdf: bool = True,
                 figures: bool = True) -> dict[str, Any]:
    """Write ``out/index.html`` (and ``out/validation.pdf``); return a summary dict."""
    results, out = Path(results), Path(out)
    out.mkdir(parents=True, exist_ok=True)
    ctx = collect(results, figures=figures)
    html_text = render_html(ctx)
    html_path = out / "index.html"
    tmp = html_path.with_suffix(".html.tmp")
    tmp.write_text(html_text, encoding="utf-8")
    os.replace(tmp, html_path)
    summary: dict[str, Any] = {"html": html_path, "pdf": None, "pdf_engine": None,
                               "overall": ctx["overall"], "counts": ctx["counts"],
                               "checks": ctx["checks"]}
    if pdf:
        pdf_path = out / "validation.pdf"
        try:
            pdf_chromium(html_path, pdf_path)
            summary["pdf_engine"] = "chromium"
        except Exception as exc:  # noqa: BLE001
            log.warning("Chromium PDF failed (%s); writing the matplotlib fallback PDF", exc)
            try:
                pdf_matplotlib(ctx, pdf_path)
                summary["pdf_engine"] = "matplotlib (fallback)"
            except Exception as exc2:  # noqa: BLE001
                log.error("fallback PDF failed too: %s", exc2)
                pdf_path = None
        summary["pdf"] = pdf_path
    return summary
