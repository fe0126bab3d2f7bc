"""Collision cost against error: a dt x collisionResolutionSteps x E grid on both backends.

Every grid point is one of two impacts with one (dt, CRS, E): the paper's head-on impact
(case 1's set-up) and its oblique one (Table 2's: line of centres at 30 deg, mu 0.1);
the errors are the impulse vs m·Δv, the peak force and the maximum overlap vs the finest
run of the same impact, E and backend (smallest dt, largest CRS), e vs its input and,
oblique, the tangential impulse and spin against their theory
(:func:`dpmval.suites.oblique.tangential_errors`): a point is within a budget only on
all of them. The tangential errors are those of the backend's tangential model
(:data:`dpmval.suites.oblique.TANGENTIAL_MODEL`; both backends here run DPMFoam's, the
spring reset when the contact slides), which every summary entry names. The cost
is measured in this run (``force``: no cached timings): the solver's wall time and its
CPU time (children's rusage for DPMFoam, process time for refdem) - the CPU time is the
Pareto axis because this machine is shared and wall time moves with the others' load.
With ``--executor slurm`` the DPMFoam points go as one job array and their cost is the
node's (solver wall time, ExecutionTime of the log); refdem's stay here.

Outputs in ``OUT/collision_grid/``: ``grid.csv`` (every point), ``pareto.csv`` (the
non-dominated points per backend and E: no other point is both cheaper and more
accurate), ``pareto.png``.
"""

from __future__ import annotations

import csv
import itertools
import logging
import math
import time
from pathlib import Path
from typing import Any

from dpmval.bench import iter_timed, node_cpu_s
from dpmval.cache import ResultCache
from dpmval.errors import HarnessError
from dpmval.execution import CaseJob
from dpmval.foam.logs import read_solver_log
from dpmval.metrics.trace import CollisionTrace
from dpmval.physics import pair_e_star, sub_cycles
from dpmval.plotting import pyplot
from dpmval.scenes.collision.paper_cases import impact_base_params as base_params
from dpmval.scenes.collision.paper_cases import load_cases
from dpmval.scenes.collision.scene import CollisionScene
from dpmval.scenes.predict import predict
from dpmval.stability import worst
from dpmval.stability.classify import classify_collision, collision_errors
from dpmval.suites.oblique import TANGENTIAL_MODEL, tangential_errors

log = logging.getLogger(__name__)

DTS = (1e-7, 1e-6, 5e-6, 1e-5, 2e-5)
CRSS = (1, 3, 12, 100, 1000)
ES = (1e7, 1e8, 1e9, 5e10)
BACKENDS = ("refdem", "openfoam")
#: the impacts of the grid: paper case 1's head-on one and Table 2's oblique set-up (its
#: line of centres and friction: sticking, psi1 ~ 4.6)
IMPACTS: dict[str, dict[str, Any]] = {
    "head-on": {},
    "oblique": {k: load_cases()[26].params[k] for k in ("impact_angle_deg", "friction")},
}

FIELDS = ("impact", "backend", "youngs_modulus", "dt", "collision_resolution_steps",
          "status", "reasons", "predicted", "error_pct", "normal_error_pct",
          "tangential_error_pct", "impulse_error_pct", "peak_force_error_pct",
          "overlap_error_pct", "e_error_pct", "jt_error_pct", "spin_error_pct", "regime",
          "impulse_Ns", "peak_force_N", "interp_max_m", "e_estimated", "substeps_total",
          "wall_s", "cpu_s", "pareto_cpu", "pareto_substeps")


def point_job(overrides: dict[str, Any], backend: str, work: Path, *, force: bool = True,
              base: dict[str, Any] | None = None) -> tuple[dict[str, Any], Any]:
    """One impact on ``base`` (default: case 1) + ``overrides``: its row and its case."""
    params = CollisionScene().resolve({**(base_params() if base is None else base),
                                       **overrides})
    tag = "-".join(f"{k}{v:g}" if isinstance(v, float) else f"{k}{v}"
                   for k, v in sorted(overrides.items()) if not isinstance(v, tuple))
    tag = tag.replace("collision_resolution_steps", "crs").replace("youngs_modulus", "E")
    row: dict[str, Any] = {"backend": backend, **{k: params[k] for k in
                           ("youngs_modulus", "dt", "collision_resolution_steps")}}
    row["impact"] = next((name for name, over in IMPACTS.items() if over and all(
        overrides.get(k) == v for k, v in over.items())), "head-on")
    row["predicted"] = worst(predict("collision", params))
    return row, CaseJob("collision", params, work / backend / (tag or "base"), force=force,
                        backend=backend, label=f"{backend}-{tag or 'base'}")


def point_row(row: dict[str, Any], job: Any, timed: Any) -> dict[str, Any]:
    """The row of one impact from its outcome; a failure is a row too. The cost is the
    one measured here, or on a cluster the node's (solver wall and the log's CPU)."""
    outcome = timed.outcome
    if isinstance(outcome, BaseException):
        if not isinstance(outcome, HarnessError):
            raise outcome
        row.update(status="unstable", reasons=classify_collision(error=outcome).reasons[0],
                   wall_s=timed.wall_s)
        return row
    result = outcome
    if timed.wall_s is None:  # run on a node
        wall, cpu = result.get("wall_s"), node_cpu_s(job.case_dir)
    else:
        wall = timed.wall_s
        cpu = timed.cpu_children_s if job.backend == "openfoam" else timed.cpu_self_s
    row.update({k: result.get(k) for k in ("impulse_Ns", "peak_force_N", "interp_max_m",
                                           "e_estimated", "impulse_error_pct", "regime")})
    row.update(wall_s=wall, cpu_s=cpu, e_input=result.get("e_input"),
               substeps_total=_substeps(job.case_dir, job.params, job.backend))
    row["_result"] = result
    log.info("%s E=%g dt=%g crs=%d: %.3g s", job.backend, row["youngs_modulus"], row["dt"],
             row["collision_resolution_steps"], wall or 0)
    return row


def run_points(points: list[tuple[dict[str, Any], str]], work: Path, *, force: bool = True,
               cache: Any = None, base: dict[str, Any] | None = None,
               executor: Any = None) -> list[dict[str, Any]]:
    """Rows of ``(overrides, backend)`` impacts: here one at a time (timings must not
    compete), DPMFoam's all at once on a cluster; refdem always here."""
    pairs = [point_job(o, b, work, force=force, base=base) for o, b in points]
    timed = iter_timed([job for _, job in pairs], executor, cache,
                       here=lambda job: job.backend == "refdem")
    return [point_row(row, job, t) for (row, job), t in zip(pairs, timed, strict=True)]


def run_point(overrides: dict[str, Any], backend: str, work: Path, *,
              force: bool = True, cache: Any = None,
              base: dict[str, Any] | None = None, executor: Any = None) -> dict[str, Any]:
    """One impact on ``base`` (default: case 1) + ``overrides``; a failure is a row too."""
    return run_points([(overrides, backend)], work, force=force, cache=cache, base=base,
                      executor=executor)[0]


def _substeps(case_dir: Path, params: dict[str, Any], backend: str) -> float:
    """Total move-collide sub-steps of the run: the deterministic part of the cost."""
    n = CollisionScene().n_steps(params)
    log_path = case_dir / "log.DPMFoam"
    if backend == "openfoam" and log_path.is_file():
        df = read_solver_log(log_path)
        if "subcycles" in df:
            return float(df["subcycles"].fillna(1).sum())
        return float(len(df))
    es = pair_e_star(params["youngs_modulus"], params["poisson_ratio"])
    return float(n * sub_cycles(params["dt"], params["d1"] / 4, params["rho1"], es,
                                2.0, params["collision_resolution_steps"]))


def worst_error(errors: list[float]) -> float:
    """The largest |error| (inf for one that is not a number: it cannot be within a
    budget); nan for none."""
    return max(((abs(e) if math.isfinite(e) else math.inf) for e in errors),
               default=math.nan)


def classify_rows(rows: list[dict[str, Any]], tol_pct: float = 2.0) -> None:
    """Errors vs the finest run of each (impact, backend, E) and the tangential ones
    against theory, then the stability class; ``error_pct`` is the worst of all,
    ``normal_error_pct`` and ``tangential_error_pct`` of each kind."""
    groups: dict[tuple[str, str, float], list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault((r.get("impact", "head-on"), r["backend"], r["youngs_modulus"]),
                          []).append(r)
    for group in groups.values():
        ok = [r for r in group if "_result" in r]
        finest = min(ok, key=lambda r: (r["dt"], -r["collision_resolution_steps"]),
                     default=None)
        for r in group:
            if "_result" not in r:
                continue
            res = r["_result"]
            ref = finest["_result"] if finest is not None else None
            tangential = tangential_errors(res)
            errs = collision_errors(res, e_input=res.get("e_input"), reference=ref,
                                    tangential=tangential)
            r.update(errs)
            trace = CollisionTrace.from_arrays(res["arrays"]) if "arrays" in res else None
            v = classify_collision(trace, res, e_input=res.get("e_input"), reference=ref,
                                   tol_pct=tol_pct, tangential=tangential)
            r.update(status=v.status, reasons="; ".join(v.reasons))
            r["error_pct"] = worst_error(list(errs.values()))
            r["normal_error_pct"] = worst_error([e for k, e in errs.items()
                                                 if k not in tangential])
            r["tangential_error_pct"] = worst_error(list(tangential.values()))


def pareto(rows: list[dict[str, Any]], cost: str = "cpu_s", error: str = "error_pct"
           ) -> list[dict[str, Any]]:
    """Points no other point beats on both cost and error (ties kept), cheapest first."""
    pts = [r for r in rows if r.get(cost) is not None and r.get(error) is not None
           and math.isfinite(r[error]) and r.get("status") != "unstable"]
    front = []
    for r in pts:
        dominated = any(o is not r and o[cost] <= r[cost] and o[error] <= r[error]
                        and (o[cost] < r[cost] or o[error] < r[error]) for o in pts)
        if not dominated:
            front.append(r)
    return sorted(front, key=lambda r: r[cost])


def write_csv(path: Path, rows: list[dict[str, Any]], fields: tuple[str, ...] = FIELDS
              ) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", encoding="utf-8", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=fields, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({k: _fmt(r.get(k)) for k in fields})


def _fmt(v: Any) -> Any:
    return f"{v:.6g}" if isinstance(v, float) else v


COSTS = (("cpu_s", "solver CPU time per impact [s]"),
         ("substeps_total", "move-collide sub-steps per impact (work)"))


STYLES = {"head-on": ("o", "-"), "oblique": ("^", "--")}  # marker, front line


def plot(rows: list[dict[str, Any]],
         fronts: dict[tuple[str, str, str, float], list[dict[str, Any]]], path: Path
         ) -> None:
    """Error against each cost, one panel per backend and cost, fronts as lines (the
    oblique impact's dashed, its error the worst of the normal and tangential ones)."""
    plt = pyplot()

    fig, axes = plt.subplots(len(COSTS), len(BACKENDS), figsize=(12, 9), sharey=True)
    colors = dict(zip(ES, ("tab:blue", "tab:orange", "tab:green", "tab:red"), strict=True))
    for (ci, (cost, label)), (bi, backend) in itertools.product(enumerate(COSTS),
                                                               enumerate(BACKENDS)):
        ax = axes[ci][bi]
        for (impact, (marker, line)), E in itertools.product(STYLES.items(), ES):
            pts = [r for r in _select(rows, impact, backend, E)
                   if _num(r.get(cost)) and _num(r.get("error_pct"))]
            if not pts:
                continue
            ax.scatter([max(r[cost], 1e-4) for r in pts],
                       [max(r["error_pct"], 1e-4) for r in pts], s=14, alpha=0.45,
                       color=colors[E], marker=marker)
            front = fronts.get((cost, impact, backend, E), [])
            ax.plot([max(r[cost], 1e-4) for r in front],
                    [max(r["error_pct"], 1e-4) for r in front], line, color=colors[E],
                    label=f"{impact}, E = {E:g} Pa")
        ax.axhline(1.0, color="k", lw=0.8, ls="--")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(label)
        ax.set_title(f"{backend}: error vs cost (Pareto fronts)", fontsize=10)
        ax.grid(alpha=0.3, which="both")
    for ci in range(len(COSTS)):
        axes[ci][0].set_ylabel("max |error| (impulse, peak F, overlap, e; J_t, spin) [%]")
    axes[0][0].legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _num(v: Any) -> bool:
    return isinstance(v, (int, float)) and math.isfinite(v)


def summarize(rows: list[dict[str, Any]], out: Path) -> dict[str, Any]:
    """Fronts per (cost, impact, backend, E), the CSVs, the plot and the cheapest <= 1 %
    settings (on every error; beside them, where cheaper, what the normal errors alone
    would pick), each naming the tangential model its errors are of."""
    scene = CollisionScene()
    for r in rows:  # the prediction as the current thresholds make it
        impact = IMPACTS.get(r.get("impact") or "head-on", {})
        params = scene.resolve({**base_params(), **impact, **{k: r[k] for k in (
            "youngs_modulus", "dt", "collision_resolution_steps")}})
        r["predicted"] = worst(predict("collision", params))
    fronts: dict[tuple[str, str, str, float], list[dict[str, Any]]] = {}
    for (cost, _), impact, backend, E in itertools.product(COSTS, IMPACTS, BACKENDS, ES):
        sel = _select(rows, impact, backend, E)
        fronts[(cost, impact, backend, E)] = pareto(sel, cost=cost)
        for r in fronts[(cost, impact, backend, E)]:
            r["pareto_" + cost.split("_")[0]] = True
    write_csv(out / "grid.csv", rows)
    front_rows = [dict(r, cost_axis=cost) for (cost, *_), f in fronts.items() for r in f]
    write_csv(out / "pareto.csv", front_rows, ("cost_axis",) + FIELDS)
    plot(rows, fronts, out / "pareto.png")
    summary: dict[str, Any] = {"points": len(rows), "csv": str(out / "grid.csv"),
                               "pareto_csv": str(out / "pareto.csv"),
                               "plot": str(out / "pareto.png"),
                               "tangential_model": {b: TANGENTIAL_MODEL[b] for b in BACKENDS},
                               "cheapest_within_1pct": {}}
    for impact, backend, E in itertools.product(IMPACTS, BACKENDS, ES):
        sel = [r for r in _select(rows, impact, backend, E) if _num(r.get("substeps_total"))]
        best = _cheapest(sel, "error_pct", 1.0)
        normal = _cheapest(sel, "normal_error_pct", 1.0)
        if best is None and normal is None:
            continue
        finest = min(sel, key=lambda r: (r["dt"], -r["collision_resolution_steps"]))
        entry: dict[str, Any] = {"model": TANGENTIAL_MODEL[backend].split(":")[0]}
        if best is not None:
            entry.update(
                dt=best["dt"], crs=best["collision_resolution_steps"],
                error_pct=best["error_pct"], normal_error_pct=best.get("normal_error_pct"),
                tangential_error_pct=best.get("tangential_error_pct"),
                substeps=best["substeps_total"], cpu_s=best.get("cpu_s"),
                work_ratio_vs_finest=finest["substeps_total"] / best["substeps_total"],
                cpu_ratio_vs_finest=(finest["cpu_s"] / best["cpu_s"]
                                     if _num(best.get("cpu_s")) and _num(finest.get("cpu_s"))
                                     else None))
        else:
            entry["none_within_1pct"] = "on the normal and tangential errors together"
        if normal is not None and normal is not best:
            entry["on_normal_errors_alone"] = {
                "dt": normal["dt"], "crs": normal["collision_resolution_steps"],
                "normal_error_pct": normal.get("normal_error_pct"),
                "tangential_error_pct": normal.get("tangential_error_pct"),
                "substeps": normal["substeps_total"]}
        summary["cheapest_within_1pct"][f"{impact}/{backend}/E={E:g}"] = entry
    status: dict[str, int] = {}
    agree: dict[str, int] = {}
    for r in rows:
        status[r["status"]] = status.get(r["status"], 0) + 1
        key = f"predicted {r.get('predicted')} / measured {r['status']}"
        agree[key] = agree.get(key, 0) + 1
    summary["status_counts"] = status
    summary["prediction_vs_measured"] = agree
    return summary


def _select(rows: list[dict[str, Any]], impact: str, backend: str, E: float
            ) -> list[dict[str, Any]]:
    return [r for r in rows if (r.get("impact") or "head-on") == impact
            and r["backend"] == backend and r["youngs_modulus"] == E]


def _cheapest(rows: list[dict[str, Any]], error: str, budget: float
              ) -> dict[str, Any] | None:
    """The fewest sub-steps among the stable rows whose ``error`` is within ``budget``."""
    ok = [r for r in rows if r.get("status") != "unstable" and _num(r.get(error))
          and r[error] <= budget]
    return min(ok, key=lambda r: (r["substeps_total"], r[error]), default=None)


def rows_from_csv(path: Path) -> list[dict[str, Any]]:
    """Re-read grid.csv (numbers back to floats) to re-summarize without re-running."""
    out = []
    with open(path, encoding="utf-8", newline="") as fh:
        for raw in csv.DictReader(fh):
            row: dict[str, Any] = {}
            for k, v in raw.items():
                if k in ("pareto", "pareto_cpu", "pareto_substeps"):
                    continue
                try:
                    row[k] = float(v) if v not in ("", None) else None
                except ValueError:
                    row[k] = v
            row["collision_resolution_steps"] = int(row["collision_resolution_steps"])
            out.append(row)
    return out


def run_grid(out: Path, *, dts: tuple[float, ...] = DTS, crss: tuple[int, ...] = CRSS,
             es: tuple[float, ...] = ES, backends: tuple[str, ...] = BACKENDS,
             impacts: tuple[str, ...] = tuple(IMPACTS), executor: Any = None
             ) -> list[dict[str, Any]]:
    """Run every grid point (here sequentially: timings must not compete with each
    other; on a cluster DPMFoam's points as one job array, timed by the nodes)."""
    work = out / "cases"
    cache = ResultCache(out / "cache")  # private: timings of this run only
    if "refdem" in backends:  # pay numba's compilation before timing anything
        run_point({"dt": 1e-5}, "refdem", work / "warmup", cache=cache)
    grid = [({**IMPACTS[impact], "youngs_modulus": E, "dt": dt,
              "collision_resolution_steps": crs}, backend)
             for impact, backend, E, dt, crs in itertools.product(impacts, backends, es, dts,
                                                                   crss)]
    rows = run_points(grid, work, cache=cache, executor=executor)
    classify_rows(rows)
    return rows


def bench_collision_grid(out_dir: Path, executor: Any = None) -> dict[str, Any]:
    """``dpmval bench collision-grid``: grid.csv, pareto.csv, pareto.png and a summary."""
    out = Path(out_dir) / "collision_grid"
    t0 = time.monotonic()
    rows = run_grid(out, executor=executor)
    summary = summarize(rows, out)
    summary.update(benchmark="collision-grid", elapsed_s=time.monotonic() - t0)
    return summary
