"""Error-budget tuner: the cheapest numerical settings whose error stays within a budget.

Collision (:func:`tune_collision`): the physics (E, velocities, e, ...) is fixed by the
user's parameters; the tuner searches the numerical knobs, dt and
collisionResolutionSteps, on the reference DEM (milliseconds a run), costs each candidate
by its move-collide sub-steps (the work that scales with the particle count in a real
bed; measured on the run, not estimated), measures its error against the finest refdem
run (impulse vs m·Δv, e vs input, peak force and overlap vs finest) and, for an oblique
impact with friction, the tangential impulse's and spin's against their theory
(:func:`dpmval.suites.oblique.tangential_errors`), takes the cheapest within the budget
on all of them, then confirms it on DPMFoam and reports both errors and costs. The
tangential errors are those of the backend's tangential model: the search runs refdem,
DPMFoam's own (the spring reset when the contact slides), whose friction gets worse as
the step is refined, so for a sliding impact the budget may pick a coarse step or none;
the result names the model and, where it differs, what the normal errors alone would
have picked.

Bed (:func:`tune_bed`): there is no reference DEM for a fluidized bed, so the search
space is the lever table measured by ``dpmval bench bed-levers`` (statistics vs the
stock settings in the same run); with ``confirm`` the winner and the stock settings are
rerun side by side on DPMFoam.

It lives with the benchmarks because it is built of them: the collision search runs the
collision-grid bench's timed points, the bed search reads the bed-levers bench's tables.
"""

from __future__ import annotations

import csv
import json
import logging
import math
import time
from pathlib import Path
from typing import Any

from dpmval.bench import bed_levers as bl
from dpmval.bench import collision_grid as cg
from dpmval.errors import CheckFailed, HarnessError, ParameterError
from dpmval.scenes.collision.scene import CollisionScene
from dpmval.stability.classify import classify_collision, collision_errors
from dpmval.suites.oblique import TANGENTIAL_MODEL, tangential_errors

log = logging.getLogger(__name__)

DT_FRACTIONS = (1.5, 1, 1 / 2, 1 / 3, 1 / 4, 1 / 6, 1 / 8, 1 / 12, 1 / 16, 1 / 24, 1 / 32,
                1 / 50, 1 / 100)       # dt as a fraction of the Hertz contact time
CRS_CHOICES = (1, 2, 3, 6, 12, 25, 50, 100)
FINEST_DT_FRACTION = 1 / 500
FINEST_CRS = 1000
LEVERS_TABLE = Path("results/bench/bed_levers/levers.csv")  # `dpmval bench bed-levers`


def parse_budget(text: str | float) -> float:
    """"1%" or "1" -> 1.0 (percent)."""
    try:
        value = float(str(text).strip().rstrip("%"))
    except ValueError:
        raise ParameterError("max-error", text, "a percentage, e.g. 1% or 0.5") from None
    if not value > 0:
        raise ParameterError("max-error", text, "a percentage > 0")
    return value


def _nice(x: float) -> float:
    """Round dt to 2 significant digits: readable settings, same cost class."""
    return float(f"{x:.2g}")


def _evaluate(params: dict[str, Any], backend: str, work: Path,
              reference: dict[str, Any] | None) -> dict[str, Any]:
    """Run one candidate here; its errors against ``reference`` (the finest refdem run)."""
    over = {k: params[k] for k in ("dt", "collision_resolution_steps")}
    return _score(cg.run_point(over, backend, work, force=backend == "openfoam", base=params),
                  reference)


def _score(row: dict[str, Any], reference: dict[str, Any] | None) -> dict[str, Any]:
    """A candidate's errors against ``reference`` and its stability class: the normal
    ones (impulse, e, peak force, overlap) and the tangential impulse's and spin's
    (:func:`dpmval.suites.oblique.tangential_errors`; none head-on), all in one budget."""
    if "_result" in row and reference is not None:
        res = row["_result"]
        tangential = tangential_errors(res)
        errs = collision_errors(res, e_input=res.get("e_input"), reference=reference,
                                tangential=tangential)
        row.update(errs)
        row["error_pct"] = cg.worst_error(list(errs.values()))
        row["normal_error_pct"] = cg.worst_error([v for k, v in errs.items()
                                                  if k not in tangential])
        row["tangential_error_pct"] = cg.worst_error(list(tangential.values()))
        row["regime"] = res.get("regime")
        v = classify_collision(None, res, e_input=res.get("e_input"), reference=reference,
                               tangential=tangential)
        row["status"] = v.status
    elif "_result" in row:
        cg.classify_rows([row])
    return row


def cheapest(rows: list[dict[str, Any]], max_error_pct: float, tangential: bool
             ) -> tuple[dict[str, Any], dict[str, Any] | None]:
    """The fewest-sub-step row that is not unstable and within ``max_error_pct`` on every
    error (``error_pct``: the normal and, for an oblique impact, the tangential ones), and
    the row the normal errors alone would have picked where that is another (None
    otherwise): a setting that misses the tangential budget is not "within budget".
    CheckFailed when none is, saying how many meet the normal errors alone."""
    def cost(r: dict[str, Any]) -> tuple[float, float]:
        return (r["substeps_total"], r["error_pct"])

    ok = [r for r in rows if r.get("status") != "unstable"
          and r.get("error_pct", math.inf) <= max_error_pct]
    normal_ok = [r for r in rows if r.get("status") != "unstable"
                 and r.get("normal_error_pct", math.inf) <= max_error_pct]
    if not ok:
        what = "normal and tangential" if tangential else "normal"
        least = min((r.get("error_pct", math.inf) for r in rows), default=math.inf)
        raise CheckFailed(f"no (dt, CRS) in the search meets {max_error_pct:g}% on the "
                          f"{what} errors (best {least:.3g}%"
                          + (f"; {len(normal_ok)} meet it on the normal errors alone; "
                             f"tangential model: {TANGENTIAL_MODEL['refdem']}"
                             if tangential and normal_ok else "") + ")")
    best = min(ok, key=cost)
    alone = min(normal_ok, key=cost, default=None)
    return best, (alone if tangential and alone is not None and alone is not best else None)


def tune_collision(overrides: dict[str, Any], max_error_pct: float, work: Path, *,
                   confirm: bool = True, executor: Any = None) -> dict[str, Any]:
    """Cheapest (dt, CRS) within ``max_error_pct`` on refdem (here, in-process), confirmed
    on DPMFoam (the winner and the finest setting, through ``executor``)."""
    scene = CollisionScene()
    base = {**cg.base_params(), **overrides}
    params0 = scene.resolve(base)
    tc = scene.timing(params0)["tc_hertz"]
    physics = {k: v for k, v in base.items()
               if k not in ("dt", "collision_resolution_steps")}
    t0 = time.monotonic()
    finest = _evaluate(scene.resolve({**physics, "dt": _nice(tc * FINEST_DT_FRACTION),
                                      "collision_resolution_steps": FINEST_CRS}),
                       "refdem", work / "search", None)
    reference = finest["_result"]
    rows = []
    for frac in DT_FRACTIONS:
        for crs in CRS_CHOICES:
            cand = {**physics, "dt": _nice(tc * frac), "collision_resolution_steps": crs}
            try:
                p = scene.resolve(cand)
            except Exception:  # noqa: BLE001 - e.g. too many steps: not a candidate
                continue
            rows.append(_evaluate(p, "refdem", work / "search", reference))
    search_s = time.monotonic() - t0
    tangential = bool(tangential_errors(reference))  # an oblique impact with friction
    best, cheapest_normal = cheapest(rows, max_error_pct, tangential)
    out: dict[str, Any] = {
        "scene": "collision", "max_error_pct": max_error_pct, "hertz_tc_s": tc,
        "candidates": len(rows), "search_s": search_s,
        "settings": {"dt": best["dt"],
                     "collision_resolution_steps": best["collision_resolution_steps"]},
        # the budget covers the tangential impulse and spin of an oblique impact too,
        # with the tangential model of the backend it was measured on
        "budget": ("normal and tangential errors" if tangential else
                   "normal errors (head-on or frictionless: no tangential impulse)"),
        "regime": reference.get("regime"),
        "tangential_model": {"search (refdem)": TANGENTIAL_MODEL["refdem"],
                             "confirm (openfoam)": TANGENTIAL_MODEL["openfoam"]},
        "refdem": _summary(best),
        "finest": {"dt": finest["dt"],
                   "collision_resolution_steps": finest["collision_resolution_steps"],
                   "substeps_total": finest["substeps_total"],
                   "cpu_s": finest.get("cpu_s")},
        "work_ratio_vs_finest": finest["substeps_total"] / best["substeps_total"],
    }
    if cheapest_normal is not None:
        out["cheapest_on_normal_errors_alone"] = {
            "dt": cheapest_normal["dt"],
            "collision_resolution_steps": cheapest_normal["collision_resolution_steps"],
            **_summary(cheapest_normal)}
    if confirm:
        fine = {"dt": finest["dt"], "collision_resolution_steps": FINEST_CRS}
        of, of_fine = (_score(r, reference) for r in cg.run_points(
            [(out["settings"], "openfoam"), (fine, "openfoam")], work / "confirm",
            base=physics, executor=executor))
        out["openfoam"] = _summary(of)
        out["openfoam_finest"] = _summary(of_fine)
        if of.get("cpu_s") and of_fine.get("cpu_s"):
            out["openfoam_cpu_ratio_vs_finest"] = of_fine["cpu_s"] / of["cpu_s"]
        out["confirmed"] = (of.get("status") != "unstable"
                            and of.get("error_pct", math.inf) <= max_error_pct)
    return out


def _summary(row: dict[str, Any]) -> dict[str, Any]:
    keys = ("status", "error_pct", "normal_error_pct", "tangential_error_pct",
            "impulse_error_pct", "e_error_pct", "peak_force_error_pct", "overlap_error_pct",
            "jt_error_pct", "spin_error_pct", "substeps_total", "cpu_s", "wall_s")
    return {k: row.get(k) for k in keys}


def tune_bed(max_error_pct: float, levers_csv: Path | list[Path], *, confirm: bool = False,
             work: Path | None = None, executor: Any = None) -> dict[str, Any]:
    """Fastest measured lever setting whose statistics stay within the budget of stock
    (``confirm``: rerun with stock through ``executor``). Several lever tables may be
    given: each row's speedup and deviations are against the stock runs of its own
    bench run, so rows of different runs compare."""
    tables = [levers_csv] if isinstance(levers_csv, Path) else list(levers_csv)
    rows = []
    for table in tables:
        if not table.is_file():
            raise HarnessError(f"{table} not found: run `dpmval bench bed-levers` first")
        with open(table, encoding="utf-8", newline="") as fh:
            rows += [dict(r, _source=str(table)) for r in csv.DictReader(fh)]

    def num(v: str | None) -> float:
        try:
            return float(v) if v not in (None, "") else math.nan
        except ValueError:
            return math.nan

    ok = [r for r in rows if not str(r.get("status")).startswith("unstable")
          and num(r.get("max_dev_pct")) <= max_error_pct and math.isfinite(num(r["speedup"]))]
    if not ok:
        raise CheckFailed(f"no measured bed setting stays within {max_error_pct:g}% of stock")
    best = max(ok, key=lambda r: num(r["speedup"]))
    out: dict[str, Any] = {"scene": "bed", "max_error_pct": max_error_pct,
                           "source": best["_source"], "setting": best["setting"],
                           "speedup": num(best["speedup"]),
                           "cpu_speedup": num(best.get("cpu_speedup")),
                           "max_dev_pct": num(best["max_dev_pct"]),
                           "deviations_pct": {k: num(v) for k, v in best.items()
                                              if k.endswith("_dev_pct")}}
    if confirm:
        overrides = dict(bl.SETTINGS)[best["setting"]]
        work = work or Path("results/tune/bed")
        rows2 = list(bl.iter_settings([("stock", {}), (best["setting"], overrides)], work,
                                      executor=executor))
        bl.finish(rows2, tol_pct=max_error_pct)
        out["confirm"] = {k: rows2[1].get(k) for k in ("status", "speedup", "max_dev_pct")}
    return out


def run_tune(scene: str, max_error: str | float, out: Path, *,
             overrides: dict[str, Any] | None = None, confirm: bool = True,
             bed_confirm: bool = False, tables: list[Path] | None = None,
             executor: Any = None) -> tuple[dict[str, Any], Path]:
    """``dpmval tune SCENE``: :func:`tune_collision` (in ``out/collision``) or
    :func:`tune_bed` (``tables``, default :data:`LEVERS_TABLE`); the result also goes to
    ``out/tune_<scene>.json``, whose path is returned with it."""
    budget = parse_budget(max_error)
    if scene == "collision":
        result = tune_collision(overrides or {}, budget, out / "collision", confirm=confirm,
                                executor=executor)
    else:
        result = tune_bed(budget, tables or [LEVERS_TABLE], confirm=bed_confirm,
                          work=out / "bed", executor=executor)
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"tune_{scene}.json"
    path.write_text(json.dumps(result, indent=2, default=str), encoding="utf-8")
    return result, path
