"""The collision suite: paper cases 1-37 (Tables 1-2), checked against their bounds.

:func:`run_collisions` writes ``DIR/collisions.csv`` (one row per case and backend),
``DIR/checks.csv``, ``DIR/force_time.csv`` and the Fig. 5 analogues
``DIR/fig5a_no_cohesion.png`` / ``DIR/fig5b_cohesion.png``. Cases run concurrently (each is
a separate small DPMFoam) through an executor, so an unchanged case is a cache hit.
:func:`run_impact` is one impact with any parameters (``dpmval collision``). A library
module (``dpmval collisions`` parses its arguments and calls it; the reference DEM's
agreement data and the collisions benchmark run it too).
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import logging
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from dpmval.errors import CheckFailed
from dpmval.execution import CaseJob
from dpmval.execution.local import LocalExecutor
from dpmval.metrics.collision import force_curve
from dpmval.metrics.trace import CollisionTrace
from dpmval.plotting import kept_figures, pyplot
from dpmval.scenes.collision.paper_cases import PAPER_FIT_SPEED, load_cases
from dpmval.scenes.collision.scene import CollisionScene

log = logging.getLogger(__name__)

ROW_FIELDS = (
    "case", "table", "backend", "key", "impulse_Ns", "impulse_theory_Ns",
    "impulse_error_pct", "paper_impulse_Ns", "paper_impulse_theory_Ns",
    "impulse_vs_paper_pct", "interp_max_m", "paper_interp_max_m", "interp_vs_paper_pct",
    "e_estimated", "paper_e_estimated", "t_collision_s", "paper_t_collision_s",
    "peak_force_N", "impulse_total_Ns", "impulse_tangential_Ns", "impulse_momentum_Ns",
    "paper_impulse_error_pct", "e_normal",
    "rebound_angle_deg", "spin1_rad_s", "contact_samples",
    # friction (collision_oblique.oblique_fields): J_t against rigid-body theory
    "regime", "psi1", "psi2", "jt_Ns", "jt_theory_Ns", "jt_error_pct", "spin1_axial_rad_s",
    "spin1_theory_rad_s", "et_centre", "beta_contact", "rebound_angle_theory_deg",
    "vn_in_m_s", "slip_in_m_s", "hertz_t_contact_s", "wall_s",
    "cached", "checks_passed", "failed_checks",
)


def annotate(case: Any, result: dict[str, Any], backend: str) -> dict[str, Any]:
    """Add the paper's values for ``case``, the deviations from them and the checks."""
    result = dict(result)
    result.update(case=case.case, table=case.table, backend=backend,
                  paper_impulse_Ns=case.paper["impulse_Ns"],
                  paper_impulse_theory_Ns=case.paper["impulse_theory_Ns"],
                  paper_interp_max_m=case.paper["interp_max_m"],
                  paper_e_estimated=case.paper["e_estimated"],
                  paper_t_collision_s=case.paper["t_collision_s"])
    result["paper_impulse_error_pct"] = 100 * (result["impulse_Ns"]
                                               / case.paper["impulse_theory_Ns"] - 1)
    result["impulse_vs_paper_pct"] = 100 * (result["impulse_Ns"] / case.paper["impulse_Ns"] - 1)
    result["interp_vs_paper_pct"] = 100 * (result["interp_max_m"]
                                           / case.paper["interp_max_m"] - 1)
    result["check_results"] = [c.evaluate(result) for c in case.checks]
    failed = [c["check"] for c in result["check_results"] if not c["passed"]]
    result["checks_passed"] = not failed
    result["failed_checks"] = ";".join(failed)
    return result


def run_collisions(numbers: list[int], out_dir: Path, *,
                   backends: tuple[str, ...] = ("openfoam",), force: bool = False,
                   executor: Any = None, approach_speed: float | None = None,
                   cache: Any = None) -> list[dict[str, Any]]:
    """Run (or fetch from the cache) every case and write the CSVs and figures.

    Cases go to ``executor`` (default: concurrently on this machine's cores; SLURM with
    ``--executor slurm``). The outputs are rewritten only when a result changed (their
    digest is kept in ``DIR/.outputs-digest``): redrawing two figures would otherwise
    dominate a warm run. When the cases the figures plot are all run afresh, the figures
    are drawn as soon as those are done, while the rest still run (:func:`start_order`
    starts them first): drawn after the last case, they were the suite's serial end
    (~1 CPU-s, a quarter of the 37 cases' wall on two free cores). Data drawn before by
    the same code come from their kept copy instead (:func:`figures`): pyplot is then
    not even imported.
    """
    cases = load_cases(approach_speed=approach_speed or PAPER_FIT_SPEED)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    stamp = out_dir / ".outputs-digest"
    executor = executor or LocalExecutor(cache=cache, progress=False)
    scene = CollisionScene()
    tasks = [(cases[n], b) for n in numbers for b in backends]
    jobs = [CaseJob("collision", scene.resolve(c.params),
                    out_dir / "cases" / f"case{c.case:02d}-{b}", backend=b, force=force,
                    label=f"case{c.case:02d}-{b}")
            for c, b in tasks]
    order = start_order([c.table for c, _ in tasks],
                        [scene.n_steps(j.params) for j in jobs])
    early = _EarlyFigures([i for i, (c, _) in enumerate(tasks) if c.table == FIGURE_TABLE])
    t0 = time.monotonic()
    try:
        done = executor.run_streaming(
            [jobs[i] for i in order],
            lambda k, r: early.add(order[k], annotate(tasks[order[k]][0], r,
                                                      tasks[order[k]][1])))
    finally:
        early.join()
    drawn = early.drawn()
    raw: list[dict[str, Any]] = [{}] * len(jobs)
    for i, r in zip(order, done, strict=True):
        raw[i] = r
    results = [annotate(c, r, b) for (c, b), r in zip(tasks, raw, strict=True)]
    log.info("%d case runs in %.2f s (%s)", len(results), time.monotonic() - t0,
             type(executor).__name__)
    digest = hashlib.sha256(json.dumps(
        [(r["case"], r["backend"], r["key"], r["checks_passed"])
         for r in results]).encode()).hexdigest()
    outputs = ("collisions.csv", "checks.csv", "force_time.csv")
    fresh = all(not r.get("cached") for r in results)
    if (fresh or not stamp.is_file() or stamp.read_text(encoding="utf-8") != digest
            or not all((out_dir / n).is_file() for n in outputs)):
        write_outputs(results, out_dir, figures_drawn=drawn)
        stamp.write_text(digest, encoding="utf-8")
    return results


#: the paper's table whose cases the Fig. 5 analogues plot
FIGURE_TABLE = 1


def start_order(tables: list[int], steps: list[int]) -> list[int]:
    """The indices of cases (their paper table, their fluid steps) in the order they
    start: the cases a figure plots first, then the others, each group longest first.

    Longest first (a case's cost is its solver's start plus its steps), so the last to
    finish is a short one and no core idles behind a long case at the end (in case
    order case 37, the longest, ran alone for the last ~10 % of the suite); the figure
    cases first, so the figures are drawn while the others run (Table 2's 12 cases are
    ~40 % of the suite's solver time, several times the figures' CPU, and its longest,
    case 37, still starts with more than its own length of work left for the other
    core: 6.7 s of solver time against its 2.6 s).
    Ties keep the case order."""
    return sorted(range(len(steps)),
                  key=lambda i: (tables[i] != FIGURE_TABLE, -steps[i]))


class _EarlyFigures:
    """Draws the figures in a thread of their own once every case they plot has a fresh
    result (a cached one means the outputs may stay as they are: nothing is drawn ahead).
    The PNGs are kept in memory until :func:`write_outputs` decides to write them."""

    def __init__(self, plotted: list[int]):
        self.waiting = set(plotted)
        self.results: dict[int, dict[str, Any]] = {}
        self.lock = threading.Lock()
        self.thread: threading.Thread | None = None
        self.pngs: dict[str, bytes] | None = None
        self.error: BaseException | None = None

    def add(self, index: int, result: dict[str, Any]) -> None:
        """Case ``index``'s annotated result (called from the executor's threads)."""
        with self.lock:
            if index not in self.waiting or self.thread is not None:
                return
            if result.get("cached"):
                self.waiting.clear()  # no figures ahead
                return
            self.results[index] = result
            if len(self.results) < len(self.waiting):
                return
            sel = [self.results[i] for i in sorted(self.results)]  # the cases' order
            self.thread = threading.Thread(target=self._draw, args=(sel,),
                                           name="dpmval-figures")
        self.thread.start()

    def _draw(self, results: list[dict[str, Any]]) -> None:
        try:
            self.pngs = figures(results, force_curves(results))
        except BaseException as exc:  # noqa: B036 - raised by drawn() in the caller
            self.error = exc

    def join(self) -> None:
        if self.thread is not None:
            self.thread.join()

    def drawn(self) -> dict[str, bytes] | None:
        """The PNGs drawn ahead (None: none were), once :meth:`join` returned."""
        if self.error is not None:
            raise self.error
        return self.pngs


def write_outputs(results: list[dict[str, Any]], out_dir: Path,
                  figures_drawn: dict[str, bytes] | None = None) -> None:
    """collisions.csv, checks.csv, force_time.csv and the two Fig. 5 analogues (drawn now
    unless ``figures_drawn`` holds them, drawn ahead from these same results)."""
    with open(out_dir / "collisions.csv", "w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, fieldnames=ROW_FIELDS, extrasaction="ignore")
        w.writeheader()
        for r in results:
            w.writerow({k: r.get(k) for k in ROW_FIELDS})
    with open(out_dir / "checks.csv", "w", newline="", encoding="utf-8") as fh:
        fields = ("case", "backend", "check", "metric", "value", "reference", "diff_pct",
                  "tol_pct", "kind", "passed")
        w = csv.DictWriter(fh, fieldnames=fields)
        w.writeheader()
        for r in results:
            for c in r["check_results"]:
                w.writerow({"case": r["case"], "backend": r["backend"], **c})
    curves = force_curves(results)
    with open(out_dir / "force_time.csv", "w", newline="", encoding="utf-8") as fh:
        cw = csv.writer(fh)
        cw.writerow(("case", "backend", "t_s", "force_N", "normal_force_N", "overlap_m"))
        for r in results:
            curve = curves.get((r["case"], r["backend"]))
            if curve is None:
                continue
            for row in zip(curve["t_s"], curve["force_N"], curve["normal_force_N"],
                           curve["overlap_m"], strict=True):
                cw.writerow((r["case"], r["backend"], *(f"{v:.9g}" for v in row)))
    pngs = figures(results, curves) if figures_drawn is None else figures_drawn
    for name, png in pngs.items():
        (out_dir / name).write_bytes(png)


def force_curves(results: list[dict[str, Any]]) -> dict[tuple[int, str], dict[str, Any]]:
    """Each result's force curve (of those that carry their arrays), by (case, backend)."""
    return {(r["case"], r["backend"]): force_curve(CollisionTrace.from_arrays(r["arrays"]))
            for r in results if "arrays" in r}


def figures(results: list[dict[str, Any]], curves: dict) -> dict[str, bytes]:
    """The Fig. 5 analogues of ``results`` (Table 1's), as PNG bytes by file name: drawn,
    or their kept copy when the same data were drawn by the same code before
    (:func:`dpmval.plotting.kept_figures`)."""
    spec, arrays = figure_spec(results, curves)
    return kept_figures(spec, arrays, draw_figures, code=[Path(__file__)])


def figure_spec(results: list[dict[str, Any]], curves: dict
                ) -> tuple[list[dict[str, Any]], list[np.ndarray]]:
    """Everything :func:`draw_figures` draws: per figure its panels (one per Young's
    modulus) and lines (label, indices of its time and force arrays), as plain data, and
    the arrays."""
    arrays: list[np.ndarray] = []
    spec = []
    groups = {"fig5a_no_cohesion.png": ("Normal collision, no cohesion", False),
              "fig5b_cohesion.png": ("Normal collision, with cohesion", True)}
    for name, (title, cohesive) in groups.items():
        sel = [r for r in results if r["table"] == FIGURE_TABLE
               and (r["parameters"]["cohesion_energy_density"] > 0) == cohesive
               and (r["case"], r["backend"]) in curves]
        if not sel:
            continue
        panels = []
        for modulus in sorted({r["parameters"]["youngs_modulus"] for r in sel}):
            lines = []
            for r in (r for r in sel if r["parameters"]["youngs_modulus"] == modulus):
                c = curves[(r["case"], r["backend"])]
                p = r["parameters"]
                label = (f"{r['case']}: dt={p['dt']:g}, CRS={p['collision_resolution_steps']}"
                         + (f", CED={p['cohesion_energy_density']:g}" if cohesive else "")
                         + ("" if r["backend"] == "openfoam" else f" [{r['backend']}]"))
                arrays += [np.asarray(c["t_s"]), np.asarray(c["normal_force_N"])]
                lines.append({"label": label, "t": len(arrays) - 2, "f": len(arrays) - 1})
            left = -0.1 * max(r["hertz_t_contact_s"] for r in sel
                              if r["parameters"]["youngs_modulus"] == modulus) * 1e6
            panels.append({"modulus": float(modulus), "left": float(left), "lines": lines})
        spec.append({"name": name, "title": title, "panels": panels})
    return spec, arrays


def draw_figures(spec: list[dict[str, Any]], arrays: Sequence[np.ndarray]) -> dict[str, bytes]:
    """The PNGs of :func:`figure_spec`'s figures (reads nothing else)."""
    plt = pyplot()
    pngs = {}
    for fig_spec in spec:
        panels = fig_spec["panels"]
        fig, axes = plt.subplots(1, len(panels), figsize=(4.2 * len(panels), 4.2),
                                 squeeze=False)
        for ax, panel in zip(axes[0], panels, strict=True):
            for line in panel["lines"]:
                ax.plot(arrays[line["t"]] * 1e6, arrays[line["f"]], marker=".", ms=3, lw=1,
                        label=line["label"])
            ax.set_title(f"E = {panel['modulus']:g} Pa", fontsize=10)
            ax.set_xlabel("time from first contact sample [µs]")
            ax.set_xlim(left=panel["left"])
            ax.grid(alpha=0.3)
            # under the panel: inside, 16 entries covered the curves they name
            ax.legend(fontsize=6.5, loc="upper center", bbox_to_anchor=(0.5, -0.14),
                      frameon=False)
        axes[0][0].set_ylabel("normal contact force on particle 1 [N]")
        fig.suptitle(fig_spec["title"] + " (DPMFoam samples, one per time step)", fontsize=11)
        fig.tight_layout()
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=130, bbox_inches="tight")
        plt.close(fig)
        pngs[fig_spec["name"]] = buf.getvalue()
    return pngs


def summary(results: list[dict[str, Any]]) -> str:
    """One line per case run: impulse and interpenetration against theory and paper."""
    lines = [f"{'case':>4} {'backend':>8} {'impulse':>11} {'err%':>7} {'vs paper%':>9} "
             f"{'interp':>10} {'vs paper%':>9} {'e':>8} {'t_coll':>9} {'wall_s':>6} ok"]
    for r in results:
        lines.append(
            f"{r['case']:>4} {r['backend']:>8} {r['impulse_Ns']:11.5g} "
            f"{r['impulse_error_pct']:7.2f} {r['impulse_vs_paper_pct']:9.2f} "
            f"{r['interp_max_m']:10.4g} {r['interp_vs_paper_pct']:9.2f} "
            f"{r['e_estimated']:8.5f} {r['t_collision_s']:9.3g} {r['wall_s']:6.2f} "
            + ("yes" if r["checks_passed"] else "NO " + r["failed_checks"]))
    return "\n".join(lines)


def check_bounds(results: list[dict[str, Any]]) -> None:
    """:class:`CheckFailed` naming every case run outside its paper bounds."""
    failed = [f"{r['case']}/{r['backend']}: {r['failed_checks']}" for r in results
              if not r["checks_passed"]]
    if failed:
        raise CheckFailed("cases outside their bounds: " + ", ".join(failed))


# what `dpmval collision` prints of a result (the rest: --json)
SHOWN = ("impulse_Ns", "impulse_theory_Ns", "impulse_error_pct", "interp_max_m",
         "hertz_delta_max_m", "e_estimated", "e_input", "e_normal", "t_collision_s",
         "hertz_t_contact_s", "peak_force_N", "hertz_f_max_N", "impulse_tangential_Ns",
         "rebound_angle_deg", "spin1_rad_s", "spin2_rad_s", "samples", "wall_s", "cached",
         "key",
         # friction (collision_oblique.oblique_fields), against rigid-body theory
         "regime", "psi1", "psi2", "jt_Ns", "jt_theory_Ns", "jt_error_pct",
         "spin1_axial_rad_s", "spin1_theory_rad_s", "spin1_error_pct", "et_centre",
         "et_centre_theory", "beta_contact", "beta_contact_theory",
         "rebound_angle_theory_deg")


def run_impact(params: dict[str, Any], out_dir: Path, *,
               backends: tuple[str, ...] = ("openfoam",), force: bool = False,
               timeout: float | None = None, executor: Any = None
               ) -> list[tuple[str, dict[str, Any]]]:
    """One two-body impact of the collision scene (``params``: resolved by its spec, so
    checked before anything is written or run) on each backend (case
    ``out_dir/<backend>``), through ``executor`` and the result cache."""
    jobs = [CaseJob(CollisionScene.name, params, Path(out_dir) / b, force=force,
                    timeout=timeout, backend=b) for b in backends]
    executor = executor or LocalExecutor(progress=False)
    return list(zip(backends, executor.run(jobs), strict=True))


def impact_lines(backend: str, case_dir: Path, result: dict[str, Any]) -> list[str]:
    """What ``dpmval collision`` prints of one backend's result (:data:`SHOWN`)."""
    lines = [f"[{backend}] {case_dir}"]
    for k in SHOWN:
        if k in result:
            v = result[k]
            lines.append(f"  {k:24s} {v:.6g}" if isinstance(v, float) else f"  {k:24s} {v}")
    return lines
