"""The HTML page: each section's view (its tables and figures) and the Jinja template.

Rendering only: :func:`context` receives the loaded results, the evaluated checks and a
:class:`~dpmval.report.figures.FigureMaker` (which draws the figures, or none) and
returns what ``templates/index.html.j2`` needs; :func:`render_html` fills the template.
"""

from __future__ import annotations

import html
import logging
import re
import time
from pathlib import Path
from typing import Any

import jinja2
import markupsafe

import dpmval
from dpmval import paper as paper_data
from dpmval.baseline import Baseline
from dpmval.metrics.tables45 import u_label
from dpmval.report import figures as F
from dpmval.report import paths
from dpmval.report import reference_figures as RF
from dpmval.report.baseline import counts as baseline_counts
from dpmval.report.baseline import gate, sentence
from dpmval.report.checks import (
    BED_WEIGHT_ABOVE_UMF,
    ERGUN_BELOW_UMF,
    IMPULSE_EXEMPT,
    MIN_WINDOW_S,
    TOL_IMPULSE_THEORY_PCT,
    summary,
)
from dpmval.report.figures import FigureMaker, embedded
from dpmval.report.fmt import fixed, pct, seconds, short_key, sig, when
from dpmval.report.load.collisions import THEORY_IMPULSE_NORMAL, THEORY_IMPULSE_TANGENTIAL
from dpmval.report.model import Check, Results, SectionData, col
from dpmval.report.provenance import foam_info, git_info, provenance_rows
from dpmval.report.tables import bed as TB
from dpmval.report.tables import bench as TN
from dpmval.report.tables import collisions as TC
from dpmval.report.tables import ergun as TE
from dpmval.report.tables import oblique as TO
from dpmval.report.tables import reference as TR

log = logging.getLogger(__name__)

TEMPLATES = Path(__file__).resolve().parent / "templates"
# bench CSVs that are derived views of another CSV (their producer draws them as PNGs)
BENCH_SKIP = re.compile(r"pareto", re.I)
# bed images that are solid-fraction / velocity maps (Figs. 7-9); the rest are plots
MAP_WORDS = re.compile(r"solid|fraction|alpha|velocity|map|snapshot", re.I)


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


def freshness_view(sec: SectionData, root: Path) -> dict[str, Any]:
    """Where a section's numbers came from and when, as the template prints it."""
    fr = sec.freshness
    rel = (sec.table_path.relative_to(root) if sec.table_path and
           sec.table_path.is_relative_to(root) else sec.table_path)
    view = {"file": str(rel) if rel else "", "written": when(fr.written_at),
            "run": (f"{when(fr.run_at[0])} – {when(fr.run_at[1])}" if fr.run_at and
                    fr.run_at[0] != fr.run_at[1] else when(fr.run_at[0]) if fr.run_at
                    else ""),
            "stale": fr.stale, "code_file": fr.code_file, "code_at": when(fr.code_changed_at)}
    return view




# ---------------------------------------------------------------------------- sections

def banner(overall: str, checks: list[Check], base: Baseline | None) -> str:
    """The banner's colour: green all pass, red a failure the baseline does not know (or
    no baseline), blue-grey failures that are all known deviations, amber incomplete."""
    if overall == "fail" and base is not None and not gate(checks, "baseline"):
        return "known"
    return overall


def context(res: Results, checks: list[Check], fig: FigureMaker,
            base: Baseline | None = None) -> dict[str, Any]:
    """Everything the template needs, from the loaded results and evaluated checks (each
    judged against ``base`` already, :func:`dpmval.report.baseline.compare`)."""
    results, paper, secs = res.root, res.paper, res.sections
    counts, overall = summary(checks)
    by_section: dict[str, list[Check]] = {}
    for c in checks:
        by_section.setdefault(c.section, []).append(c)
    ctx: dict[str, Any] = {"checks": checks, "problems": res.problems, "sections": {},
                           "counts": counts, "overall": overall,
                           "sentence": sentence(checks, base), "section_checks": by_section,
                           "bcounts": baseline_counts(checks),
                           "banner": banner(overall, checks, base),
                           "baseline": {"label": base.label, "path": base.path,
                                        "file": Path(base.path).name,
                                        "provenance": base.provenance} if base else None,
                           "theory_impulse": {"normal": THEORY_IMPULSE_NORMAL,
                                              "tangential": THEORY_IMPULSE_TANGENTIAL}}
    ctx["sections"]["collisions"] = collisions_view(secs["collisions"], paper, results, fig)
    ctx["sections"]["oblique"] = oblique_view(res.oblique)
    ctx["sections"]["bed"] = bed_view(secs["bed"], res.references, results, fig)
    ctx["sections"]["ergun"] = ergun_view(secs["ergun"], results, fig)
    ctx["sections"]["bench"] = bench_view(secs["bench"], results, fig)
    ctx["provenance"] = provenance_rows(secs)
    ctx["git"] = git_info()
    ctx["foam"] = foam_info()
    ctx["paper_dir"] = paper_data.location()
    ctx["results_dir"] = str(results.resolve())
    ctx["version"] = dpmval.__version__
    ctx["generated"] = time.strftime("%Y-%m-%d %H:%M:%S %Z")
    ctx["commands"] = {n: s.command for n, s in paths.SECTIONS.items()}
    return ctx


def collisions_view(c: SectionData, paper: dict[str, Any], results: Path,
                    fig: FigureMaker) -> dict[str, Any]:
    cv: dict[str, Any] = {"data": c, "fresh": freshness_view(c, results), "tables": [],
                          "figures": [], "images": embedded(c.images, results, "col"),
                          "overlay": None, "agreement": None, "theory": "",
                          "scene_checks": None,
                          "notes": markdown_lite(c.extra["inferences"])
                          if c.extra.get("inferences") else None}
    if c.present:
        cv["tables"] = TC.collision_tables(c) + [TC.collision_run_table(c)]
        params = {int(r["case"]): {k[2:]: r[k] for k in r.index if k.startswith("p_")}
                  for _, r in c.frame.iterrows()}
        for p in (paper.get("table1"), paper.get("table2")):
            if p is not None:
                for _, r in p.iterrows():
                    params.setdefault(int(r["case"]), r.to_dict())
        main = c.extra.get("main_backend", "openfoam")
        cv["figures"] = [f for f in (
            fig("fig-impulse", "Impulse error against the theoretical m·Δv per case: "
                "this run (bars) and the paper (diamonds); the band is the "
                f"±{TOL_IMPULSE_THEORY_PCT:g} % tolerance.", F.impulse_errors, c.frame,
                TOL_IMPULSE_THEORY_PCT, IMPULSE_EXEMPT),
            fig("fig-force", "Fig. 5 analogue: contact force against time from the "
                "force–time curves.", F.force_curves, c.extra.get("curves", []), params,
                main),
        ) if f]
        cv["overlay"] = fig("fig-overlay", "DPMFoam (solid) against the reference DEM "
                            "(dashed); bottom: pointwise difference relative to the "
                            "peak force.", F.refdem_overlay, c.extra.get("curves", []),
                            main)
        agree = c.extra.get("agreement")
        if agree is not None and not agree.empty:
            cv["agreement"] = TC.agreement_table(agree)
        theory = []
        for tab in (1, 2):
            vals = col(c.frame[c.frame["table"] == tab], "impulse_theory_Ns").dropna().unique()
            if len(vals):
                theory.append(f"{' / '.join(sig(v, 5) for v in sorted(vals)[:3])} N·s "
                              f"(Table {tab})")
        cv["theory"] = "; ".join(theory)
        sc = c.extra.get("scene_checks")
        if sc is not None and len(sc):
            failed = sc[~sc["passed"]]
            cv["scene_checks"] = {"n": len(sc), "passed": int(sc["passed"].sum()),
                                  "table": TC.scene_check_table(failed) if len(failed)
                                  else None}
    elif c.extra.get("curves"):
        cv["figures"] = [f for f in (fig("fig-force", "Force–time curves.",
                                         F.force_curves, c.extra["curves"], {}),) if f]
    return cv


def oblique_view(ob: dict[str, Any]) -> dict[str, Any]:
    """What the template's oblique block draws (its problems listed, never raised)."""
    try:
        if ob.get("error") is not None:
            raise ob["error"]
        return _oblique_view(ob)
    except Exception as exc:  # noqa: BLE001 - a broken section must not break the report
        log.exception("oblique section failed")
        return {"present": False, "command": ob["command"], "tables": [], "figures": [],
                "table2": None, "problems": [*ob["problems"], f"could not build the "
                                             f"section: {type(exc).__name__}: {exc}"]}


def _oblique_view(ob: dict[str, Any]) -> dict[str, Any]:
    v: dict[str, Any] = {"present": ob["present"], "command": ob["command"], "tables": [],
                         "figures": [], "problems": ob["problems"], "table2": None}
    if ob["table2"] is not None:
        v["table2"] = TO.oblique_table2(ob["table2"], ob["table2_params"])
    if not ob["present"]:
        return v
    df, summ = ob["df"], ob["summary"]
    v.update(file=str(ob["table"]), written=ob["written"], profile=summ.get("profile"),
             n_runs=len(df))
    v["figures"] = [F.Figure(f"fig-oblique-{i}", uri, cap)
                    for i, (p, cap) in enumerate(ob["images"]) if (uri := F.file_uri(p))]
    v["tables"] = [TO.oblique_ab_table(summ), TO.oblique_verdict_table(summ),
                   TO.oblique_sliding_table(df)]
    return v


def bed_view(b: SectionData, references: dict[str, Any] | None, results: Path,
             fig: FigureMaker) -> dict[str, Any]:
    # maps grouped by kind, so one quantity's maps at each velocity sit side by side
    maps = sorted((p for p in b.images if MAP_WORDS.search(p.stem)),
                  key=lambda p: (p.stem, str(p)))
    bv: dict[str, Any] = {"data": b, "fresh": freshness_view(b, results), "tables": [],
                          "figures": [], "images": embedded(maps, results, "bedmap"),
                          "other_images": embedded([p for p in b.images if p not in maps],
                                                   results, "bedimg")}
    rows = b.extra["comparison"]
    bed_tabs = TB.bed_tables(rows["rows4"], rows["rows5"])
    if b.present:
        bv["tables"] = bed_tabs + [TB.bed_run_table(b)]
        bv["figures"] = [f for f in (
            fig("fig-bed-h", "Table 4: ⟨h_p⟩_t by source.", F.bed_bars, rows["rows4"],
                "mean_bed_height_m", "⟨h_p⟩_t (mm)", 1e3),
            fig("fig-bed-e", "Table 5: E_tot by source.", F.bed_bars, rows["rows5"],
                "E_tot_J", "E_tot (J)"),
        ) if f]
        sim = col(b.frame, "simulated_s")
        bv["short"] = float(sim.max()) if sim.notna().any() and sim.max() < 10 else None
    else:
        bv["paper_tables"] = bed_tabs  # still worth showing what the run will be held to
    bv["series_figures"] = [f for f in (
        fig("fig-bed-height", "Fig. 10 analogue: mean particle height ⟨h_p⟩ (Eq. 32) "
            "against time.", F.bed_heights, b.extra.get("heights", [])),
        fig("fig-bed-energy", "Fig. 11 analogue: particle-phase energies (Eqs. 33–38) "
            "against time, log scale so granular and rotational parts are visible.",
            F.bed_energies, b.extra.get("energies", [])),
    ) if f]
    if references is not None:
        bv["reference"] = reference_view(references, fig)
    return bv


def reference_view(refs: dict[str, Any], fig: FigureMaker) -> dict[str, Any]:
    """The reference runs in the paper's layout: Tables 4-5 with a block per velocity,
    Figs. 10-11 at 1.5 Umf, Figs. 7-9 per velocity, the trend across velocities."""
    runs = refs["runs"]
    u10 = RF.FIG10_U

    def status(u: float) -> str:
        run = runs.get(u)
        return "not run yet" if run is None else run["window"]["status"]

    maps = []
    for u in TR.VELOCITIES:
        f = fig(f"fig-bed-maps-{u_label(u)}", f"Figs. 7–9 analogues at {u_label(u)} Umf: "
                "solid-fraction snapshots inside the window (Fig. 7), the window's "
                "time-averaged solid fraction (Fig. 8) and particle velocity per cell "
                "(Fig. 9; arrows (v_y, v_z), colour v_z), from the folded store's 0.1 s "
                f"blocks inside the window ({status(u)}).", RF.maps, runs.get(u))
        maps.append({"u": u, "figure": f, "status": status(u)})
    return {
        "tables": TR.reference_tables(refs),
        "fig10": fig("fig-bed-10", f"Fig. 10 analogue: ⟨h_p⟩(t) at {u_label(u10)} Umf with the "
                     "paper's time-averaged levels (experiment, DPM, DPMFoam, TFM) and this "
                     f"project's window mean ± SE ({status(u10)}).", RF.fig10, refs),
        "fig11": fig("fig-bed-11", f"Fig. 11 analogue: E_pot, E_kin, E_gran, E_rot against "
                     f"time at {u_label(u10)} Umf, and the close-up of E_gran and E_rot (Fig. 11c) "
                     f"({status(u10)}).", RF.fig11, refs),
        "trend": fig("fig-bed-trend", "⟨h_p⟩_t and E_tot against the inflow velocity: the "
                     "paper's four sources and this project (± 2 SE; an open marker: its "
                     "window is not decided yet).", RF.trend, refs),
        "maps": maps, "u10": u10, "status10": status(u10),
        "runs": [{"u": u, "run": runs.get(u), "status": status(u)} for u in TR.VELOCITIES],
        "min_window_s": refs.get("min_window_s", MIN_WINDOW_S)}


def ergun_view(e: SectionData, results: Path, fig: FigureMaker) -> dict[str, Any]:
    ev: dict[str, Any] = {"data": e, "fresh": freshness_view(e, results), "tables": [],
                          "figures": [], "images": embedded(e.images, results, "erg")}
    if e.present:
        ev["tables"] = [TE.ergun_table(e)] + TE.ergun_extra_tables(e)
        ev["figures"] = [f for f in (fig(
            "fig-ergun", "Fig. 12 analogue: bed pressure drop against superficial velocity, "
            "with Ergun's correlation and the bed weight per unit area.", F.ergun, e.frame,
            ERGUN_BELOW_UMF, BED_WEIGHT_ABOVE_UMF),) if f]
    return ev


def bench_view(bn: SectionData, results: Path, fig: FigureMaker) -> dict[str, Any]:
    nv: dict[str, Any] = {"data": bn, "fresh": freshness_view(bn, results),
                          "tables": TN.bench_tables(bn) if bn.present else [], "figures": [],
                          "images": embedded(bn.images, results, "bench")}
    for i, t in enumerate(bn.extra.get("tables", [])):
        if BENCH_SKIP.search(t["path"].name):
            continue
        rel = t["path"].relative_to(results / "bench") if t["path"].is_relative_to(
            results / "bench") else Path(t["path"].name)
        for fn, what in ((F.runtime_vs_error, "run time against error"),
                         (F.stability_map, "stability map")):
            f = fig(f"fig-bench-{i}-{what[:4]}", f"{what.capitalize()} from "
                    f"bench/{rel}.", fn, t["df"], str(rel.with_suffix("")))
            if f:
                nv["figures"].append(f)
        if len(t["df"]) <= 30:
            nv["tables"].append(TN.csv_table(f"table-bench-csv-{i}", f"bench/{rel}", t["df"]))
    return nv


# ---------------------------------------------------------------------------- template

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

