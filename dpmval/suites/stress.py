"""The stress sweeps: push each scene until it breaks, and map where it does.

Collision sweeps (DPMFoam by default; ``backend="refdem"`` for the reference DEM,
``refdem-kept`` for it with the tangential spring kept at the Coulomb limit), on paper
case 1's head-on impact: dt x E at CRS 12 (paper cases 8-10 sit at E = 5e10,
dt = 1e-5), CRS x E at dt = 1e-5 (tiny CRS), approach speed x E (high velocity); and
oblique, CRS x incidence at mu 0.1 (Table 2's friction; sticking at 30 deg, sliding at 60
and 85), where the tangential impulse and spin count as errors beside the normal ones
(:func:`dpmval.suites.oblique.tangential_errors`) under the backend's tangential model,
which each row names (DPMFoam's reset gets them worse as the sub-step is refined).
Bed sweeps on a small bed (6 x 2 x 18 cells of the paper's size, ~400 particles, so a
run takes seconds): dt (gas Courant), E at the tutorial's dt, tiny CRS, inlet velocity up
to beyond the terminal velocity, and start positions overlapping by up to 30% of d
(rendered without the scene's overlap check, which would refuse them).

The cases of the chosen sweeps run together through the executor (local: up to the free
cores; SLURM: one job array), and a case that fails (a solver error, or on SLURM a task
without a result) is a classified row like the others. ``values`` runs a few points of a
sweep. Every run is classified by :mod:`dpmval.stability.classify` (stable /
inaccurate / unstable) next to what :func:`dpmval.scenes.predict.predict` said before it
ran. :func:`run_stress` is the whole of ``dpmval stress``; its outputs in ``out/``:
``stress.csv`` (every run), ``boundary.csv`` (per sweep and E: the largest value still
stable), and ``map_<sweep>.png`` (status over the swept parameters).
"""

from __future__ import annotations

import csv
import logging
import math
import time
from collections.abc import Iterable
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from dpmval.errors import HarnessError, ParameterError
from dpmval.execution import CaseJob
from dpmval.execution.local import LocalExecutor
from dpmval.foam.logs import read_solver_log
from dpmval.foam.readers import read_case_cloud
from dpmval.metrics.bed import sphere_mass
from dpmval.metrics.trace import CollisionTrace
from dpmval.outdir import write_rows
from dpmval.plotting import pyplot
from dpmval.scenes.bed.scene import OverlapBedScene
from dpmval.scenes.collision.paper_cases import impact_base_params as base_params
from dpmval.scenes.collision.scene import CollisionScene
from dpmval.scenes.predict import bed_particle_speed, predict
from dpmval.stability.classify import classify_bed, classify_collision
from dpmval.stability.predict import positions_overlap_fraction, worst
from dpmval.suites.oblique import TANGENTIAL_MODEL, tangential_errors

log = logging.getLogger(__name__)

COLLISION_SWEEPS: dict[str, dict[str, Any]] = {
    "collision_dt_E": {"x": ("dt", (1e-7, 1e-6, 5e-6, 1e-5, 2e-5, 5e-5)),
                       "y": ("youngs_modulus", (1e7, 1e8, 1e9, 1e10, 5e10, 1e11, 1e12)),
                       "fixed": {"collision_resolution_steps": 12}},
    "collision_crs_E": {"x": ("collision_resolution_steps", (1, 2, 3, 6, 12)),
                        "y": ("youngs_modulus", (1e8, 1e9, 1e10, 5e10, 1e11)),
                        "fixed": {"dt": 1e-5}},
    "collision_speed_E": {"x": ("speed", (1.0, 5.0, 10.0, 20.0, 50.0, 100.0)),
                          "y": ("youngs_modulus", (1e7, 1e8, 5e10)),
                          "fixed": {"dt": 1e-5, "collision_resolution_steps": 12}},
    # friction: ~9 steps per contact at CRS <= 5 up to ~1 700 sub-steps at CRS 1000
    "collision_crs_angle": {"x": ("collision_resolution_steps", (1, 3, 12, 100, 1000)),
                            "y": ("impact_angle_deg", (30.0, 60.0, 85.0)),
                            "fixed": {"dt": 1e-5, "youngs_modulus": 1e8, "friction": 0.1}},
}

SMALL_BED = {"width": 0.03, "cells_width": 6, "height": 0.09, "cells_height": 18,
             "n_particles": 400, "bed_height": 0.015, "end_time": 0.02,
             "write_interval": 0.005, "np": 1, "particle_store_interval": 0.0,
             "u_over_umf": 2.0}
BED_SWEEPS: dict[str, dict[str, Any]] = {
    "bed_dt": {"x": ("dt", (2e-5, 1e-3, 3e-3)), "fixed": {}},
    "bed_E": {"x": ("youngs_modulus", (1e6, 5e10)), "fixed": {}},
    "bed_crs": {"x": ("collision_resolution_steps", (1, 12)),
                "fixed": {"dt": 1e-4, "youngs_modulus": 5e10}},
    "bed_inlet": {"x": ("inlet_velocity", (6.0, 30.0)), "fixed": {}},
    "bed_overlap": {"x": ("initial_overlap", (0.02, 0.1, 0.3)), "fixed": {}},
}

FIELDS = ("scene", "sweep", "backend", "youngs_modulus", "dt", "collision_resolution_steps",
          "speed", "impact_angle_deg", "inlet_velocity", "initial_overlap", "predicted",
          "predicted_reasons", "status", "reasons", "impulse_error_pct", "e_estimated",
          "overlap_frac", "regime", "jt_error_pct", "spin_error_pct", "tangential_model",
          "courant_max", "particles_lost", "height_frac", "wall_s")


def parse_values(items: list[str]) -> dict[str, tuple[float, ...]]:
    """``["dt=1e-5,2e-5"]`` -> ``{"dt": (1e-5, 2e-5)}``; only names some sweep sweeps,
    each value of that axis's type (CRS stays an integer)."""
    axes = {sw[a][0]: type(sw[a][1][0])
            for sw in (*COLLISION_SWEEPS.values(), *BED_SWEEPS.values())
            for a in ("x", "y") if a in sw}
    out: dict[str, tuple[float, ...]] = {}
    for item in items:
        name, _, text = (t.strip() for t in item.partition("="))
        try:
            vals = tuple(axes[name](float(v)) for v in text.split(",") if v.strip())
        except (KeyError, ValueError):
            vals = ()
        if not vals:
            raise ParameterError("values", item, "NAME=V1,V2,... with NAME among "
                                 + ", ".join(sorted(axes)))
        out[name] = vals
    return out


SCENES = ("collision", "bed")


def run_stress(scenes: Iterable[str], out: Path, *, backend: str = "openfoam",
               sweeps: str = "", values: Iterable[str] = (), executor: Any = None
               ) -> tuple[list[dict[str, Any]], str]:
    """Run the sweeps of ``scenes`` ("collision", "bed" or "all"), write the outputs to
    ``out`` and return every run's row with a summary for the terminal.

    ``sweeps``: a comma list of sweep names (default: all of the scenes'); ``values``:
    ``NAME=V1,V2,...`` items that restrict a swept parameter (:func:`parse_values`).
    """
    scenes = list(scenes)
    scenes = list(SCENES) if scenes == ["all"] else scenes
    for s in scenes:
        if s not in SCENES:
            raise ParameterError("scene", s, "collision, bed or all")
    only = {s.strip() for s in sweeps.split(",") if s.strip()}
    unknown = only - set(COLLISION_SWEEPS) - set(BED_SWEEPS)
    if unknown:
        raise ParameterError("sweeps", sweeps,
                             "names among " + ", ".join([*COLLISION_SWEEPS, *BED_SWEEPS]))
    chosen = parse_values(list(values))
    out.mkdir(parents=True, exist_ok=True)
    rows: list[dict[str, Any]] = []
    t0 = time.monotonic()
    if "collision" in scenes:
        rows += collision_sweeps(out, backend, only, executor=executor, values=chosen)
    if "bed" in scenes:
        rows += bed_sweeps(out, only, executor=executor, values=chosen)
    write_outputs(rows, out, merge=True)
    counts: dict[str, int] = {}
    for r in rows:
        counts[r["status"]] = counts.get(r["status"], 0) + 1
    lines = [f"{len(rows)} runs in {time.monotonic() - t0:.0f} s: {counts}"]
    for b in boundary(rows):
        where = f" {b['y_name']}={b['y']:g}" if b["y_name"] != "-" else ""
        lines.append(f"  {b['sweep']}{where}: largest stable {b['x_name']} = "
                     f"{b['largest_stable']}, first unstable = {b['first_unstable']}")
    lines.append(f"wrote {out / 'stress.csv'}, {out / 'boundary.csv'} and maps")
    return rows, "\n".join(lines)


# -- collision --------------------------------------------------------------------------

def collision_job(values: dict[str, Any], backend: str, work: Path
                  ) -> tuple[dict[str, Any], Any]:
    """One impact of the stress sweeps: its row (with the prediction) and its case, or
    None for a setting refused before running (e.g. too many steps)."""
    over = dict(values)
    speed = over.pop("speed", 1.0)
    over.update(u1=(speed, 0.0, 0.0), u2=(-speed, 0.0, 0.0))
    row: dict[str, Any] = {"scene": "collision", "backend": backend, "speed": speed,
                           **{k: v for k, v in values.items() if k != "speed"}}
    try:
        params = CollisionScene().resolve({**base_params(), **over})
    except HarnessError as exc:
        row.update(predicted="refused", status="refused", reasons=str(exc))
        return row, None
    warns = predict("collision", params)
    row.update(predicted=worst(warns), predicted_reasons="; ".join(w.code for w in warns))
    tag = _tag(values)
    return row, CaseJob("collision", params, work / backend / tag, backend=backend,
                        timeout=300, label=tag)


def classify_collision_row(row: dict[str, Any], job: Any, outcome: Any) -> dict[str, Any]:
    """The row of one impact, from its result or the error it failed with."""
    if isinstance(outcome, BaseException):
        return _failed_row(row, outcome, classify_collision)
    res = outcome
    trace = CollisionTrace.from_arrays(res["arrays"]) if "arrays" in res else None
    tangential = tangential_errors(res)  # {} head-on: the normal errors only
    v = classify_collision(trace, res, e_input=res.get("e_input"), tangential=tangential)
    row.update(status=v.status, reasons="; ".join(v.reasons), wall_s=res.get("wall_s"),
               impulse_error_pct=res.get("impulse_error_pct"),
               e_estimated=res.get("e_estimated"),
               overlap_frac=res["interp_max_m"] / job.params["d1"],
               regime=res.get("regime"), **tangential,
               tangential_model=TANGENTIAL_MODEL[job.backend].split(":")[0]
               if tangential else "")
    return row


def _tag(values: dict[str, Any]) -> str:
    return "-".join(f"{k}{values[k]:g}" for k in sorted(values))


def _failed_row(row: dict[str, Any], exc: BaseException, classify: Any, **kw: Any
                ) -> dict[str, Any]:
    """A run that raised a HarnessError is a classified row; anything else is a bug."""
    if not isinstance(exc, HarnessError):
        raise exc
    v = classify(error=exc, **kw)
    row.update(status=v.status, reasons="; ".join(v.reasons))
    return row


def _swept(name: str, default: tuple, values: dict[str, tuple[float, ...]] | None) -> tuple:
    """A sweep axis: its own values, or the ones given with ``--values NAME=...``."""
    return (values or {}).get(name, default)


def _run_rows(items: list[tuple[dict[str, Any], Any]], executor: Any,
              classify: Any, needs_log: bool = False) -> list[dict[str, Any]]:
    """Run every case of ``items`` at once (one job array on SLURM), classify each row;
    a failed case stays a row. With ``needs_log`` (the checks read the solver log)
    cache hits, which leave no log, run again."""
    executor = executor or LocalExecutor(progress=False)
    todo = [(row, job) for row, job in items if job is not None]
    jobs = [job for _, job in todo]
    outcomes = executor.run_each(jobs)
    again = [i for i, (job, o) in enumerate(zip(jobs, outcomes, strict=True))
             if needs_log and not isinstance(o, BaseException)
             and not (job.case_dir / "log.DPMFoam").is_file()]
    if again:
        rerun = executor.run_each([replace(jobs[i], force=True) for i in again])
        for i, o in zip(again, rerun, strict=True):
            outcomes[i] = o
    for (row, job), outcome in zip(todo, outcomes, strict=True):
        classify(row, job, outcome)
    return [row for row, _ in items]


def collision_sweeps(out: Path, backend: str, only: set[str] | None = None, *,
                     executor: Any = None, values: dict[str, tuple[float, ...]] | None = None
                     ) -> list[dict[str, Any]]:
    items = []
    for name, sw in COLLISION_SWEEPS.items():
        if only and name not in only:
            continue
        (xn, xs), (yn, ys) = sw["x"], sw["y"]
        for y in _swept(yn, ys, values):
            for x in _swept(xn, xs, values):
                row, job = collision_job({**sw["fixed"], xn: x, yn: y}, backend,
                                         out / "cases" / name)
                row["sweep"] = name
                items.append((row, job))
    rows = _run_rows(items, executor, classify_collision_row)
    for r in rows:
        sw = COLLISION_SWEEPS[r["sweep"]]  # every collision sweep has both axes
        xn, yn = sw["x"][0], sw["y"][0]
        log.info("%s %s=%g %s=%g: %s (predicted %s)", r["sweep"], xn, r[xn], yn, r[yn],
                 r["status"], r["predicted"])
    return rows


# -- bed --------------------------------------------------------------------------------

def overlapping_positions(params: dict[str, Any], overlap: float) -> np.ndarray:
    """A simple cubic lattice at spacing (1 - overlap) d from the floor up."""
    d = params["particle_diameter"]
    s = (1.0 - overlap) * d
    nx = max(int((params["depth"] - d) // s) + 1, 1)
    ny = max(int((params["width"] - d) // s) + 1, 1)
    k = np.arange(params["n_particles"])
    ix, iy, iz = k % nx, (k // nx) % ny, k // (nx * ny)
    x = -params["depth"] / 2 + d / 2 + ix * s
    y = -params["width"] / 2 + d / 2 + iy * s
    z = d / 2 + iz * s
    return np.column_stack([x, y, z])


def bed_job(values: dict[str, Any], work: Path) -> tuple[dict[str, Any], Any]:
    """One small-bed run of the stress sweeps: its row and its case. Overlapping starts
    run as the ``bed-overlap`` scene (the bed without its start-overlap refusal)."""
    over = dict(values)
    overlap = over.pop("initial_overlap", 0.0)
    row: dict[str, Any] = {"scene": "bed", "backend": "openfoam", **values}
    scene = OverlapBedScene()
    if overlap > 0:
        pos_file = work / f"positions-{overlap:g}.txt"
        pos_file.parent.mkdir(parents=True, exist_ok=True)
        base = scene.resolve({**SMALL_BED, **over})
        np.savetxt(pos_file, overlapping_positions(base, overlap))
        over.update(packing="file", positions_file=str(pos_file.resolve()))
    params = scene.resolve({**SMALL_BED, **over})
    warns = predict("bed", params)
    row.update(predicted=worst(warns), predicted_reasons="; ".join(w.code for w in warns))
    tag = _tag(values)
    return row, CaseJob(scene.name, params, work / tag, timeout=900, label=tag)


def classify_bed_row(row: dict[str, Any], job: Any, outcome: Any) -> dict[str, Any]:
    """The row of one bed run, from its result and solver log, or the error it raised."""
    params, case = job.params, job.case_dir
    if isinstance(outcome, BaseException):
        return _failed_row(row, outcome, classify_bed, n_particles=params["n_particles"],
                           particle_mass=1, speed_limit=1)
    res = outcome
    df = read_solver_log(case / "log.DPMFoam")
    frac = None
    try:
        frac = positions_overlap_fraction(read_case_cloud(case, fields=())["xyz"],
                                          params["particle_diameter"])
    except (FileNotFoundError, OSError, KeyError):
        pass
    v = classify_bed(df, n_particles=params["n_particles"],
                     particle_mass=float(sphere_mass(params["particle_diameter"],
                                                     params["particle_density"])),
                     speed_limit=bed_particle_speed(params), max_overlap_fraction=frac,
                     particles_lost=res.get("particles_lost"),
                     mean_height_fraction=_height_fraction(res, params))
    row.update(status=v.status, reasons="; ".join(v.reasons), wall_s=res.get("wall_s"),
               overlap_frac=frac, particles_lost=res.get("particles_lost"),
               height_frac=_height_fraction(res, params),
               courant_max=float(df["courant_max"].max()) if "courant_max" in df else None)
    return row


def _height_fraction(res: dict[str, Any], params: dict[str, Any]) -> float | None:
    h = res.get("arrays", {}).get("series_mean_height_m")
    if h is None or not len(h):
        return None
    return float(np.max(h)) / params["height"]


def bed_sweeps(out: Path, only: set[str] | None = None, *, executor: Any = None,
               values: dict[str, tuple[float, ...]] | None = None) -> list[dict[str, Any]]:
    items = []
    for name, sw in BED_SWEEPS.items():
        if only and name not in only:
            continue
        xn, xs = sw["x"]
        for x in _swept(xn, xs, values):
            row, job = bed_job({**sw["fixed"], xn: x}, out / "cases" / name)
            row["sweep"] = name
            items.append((row, job))
    rows = _run_rows(items, executor, classify_bed_row, needs_log=True)
    for r in rows:
        xn, _ = _sweep_axes(r["sweep"])
        log.info("%s %s=%g: %s (predicted %s) %s", r["sweep"], xn, r[xn], r["status"],
                 r["predicted"], r.get("reasons", ""))
    return rows


# -- outputs ----------------------------------------------------------------------------

def _sweep_axes(sweep: str) -> tuple[str, str | None]:
    sw = COLLISION_SWEEPS.get(sweep) or BED_SWEEPS[sweep]
    return sw["x"][0], (sw["y"][0] if "y" in sw else None)


def boundary(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per sweep (and E): the largest swept value still stable and the first unstable one."""
    out = []
    groups: dict[tuple[str, Any], list[dict[str, Any]]] = {}
    for r in rows:
        xn, yn = _sweep_axes(r["sweep"])
        groups.setdefault((r["sweep"], r.get(yn) if yn else None), []).append(r)
    for (sweep, y), group in groups.items():
        xn, yn = _sweep_axes(sweep)
        group = sorted(group, key=lambda r: r[xn])
        stable = [r[xn] for r in group if r["status"] == "stable"]
        unstable = [r[xn] for r in group if r["status"] == "unstable"]
        out.append({"sweep": sweep, "x_name": xn, "y_name": yn or "-",
                    "y": y if y is not None else math.nan,
                    "largest_stable": max(stable) if stable else None,
                    "smallest_stable": min(stable) if stable else None,
                    "first_unstable": min(unstable) if unstable else None})
    return out


def write_outputs(rows: list[dict[str, Any]], out: Path, merge: bool = False) -> None:
    """stress.csv (merged with earlier sweeps' rows), boundary.csv and the maps."""
    path = out / "stress.csv"
    if merge and path.is_file():
        sweeps = {r["sweep"] for r in rows}
        with open(path, encoding="utf-8", newline="") as fh:
            old = [dict(r) for r in csv.DictReader(fh) if r["sweep"] not in sweeps]
        for r in old:
            for k in ("youngs_modulus", "dt", "collision_resolution_steps", "speed",
                      "inlet_velocity", "initial_overlap"):
                if r.get(k) not in (None, ""):
                    r[k] = float(r[k])
        rows = old + rows
    write_rows(path, rows, FIELDS)
    with open(out / "boundary.csv", "w", encoding="utf-8", newline="") as fh:
        b = boundary(rows)
        w = csv.DictWriter(fh, fieldnames=("sweep", "y_name", "y", "x_name",
                                           "smallest_stable", "largest_stable",
                                           "first_unstable"))
        w.writeheader()
        w.writerows(b)
    for sweep in {r["sweep"] for r in rows}:
        plot_map([r for r in rows if r["sweep"] == sweep], sweep, out / f"map_{sweep}.png")


COLORS = {"stable": "tab:green", "inaccurate": "tab:orange", "unstable": "tab:red",
          "refused": "0.6"}


def plot_map(rows: list[dict[str, Any]], sweep: str, path: Path) -> None:
    """Measured status as filled markers, the prediction as the marker's edge colour."""
    plt = pyplot()
    xn, yn = _sweep_axes(sweep)
    fig, ax = plt.subplots(figsize=(6.4, 4.2 if yn else 2.6))
    for r in rows:
        y = float(r[yn]) if yn else 0.0
        ax.scatter(float(r[xn]), y, s=180, color=COLORS.get(r["status"], "k"),
                   edgecolors=COLORS.get(r.get("predicted", ""), "k"), linewidths=2.5)
    for status, c in COLORS.items():
        ax.scatter([], [], color=c, label=status, s=60)
    log_axes = ("dt", "youngs_modulus", "speed", "collision_resolution_steps")
    ax.set_xscale("log" if xn in log_axes else "linear")
    if yn:
        ax.set_yscale("log" if yn in log_axes else "linear")
        ax.set_ylabel(yn)
    else:
        ax.set_yticks([])
    ax.set_xlabel(xn)
    ax.set_title(f"{sweep}: fill = measured, ring = predicted", fontsize=10)
    ax.legend(fontsize=7, loc="best")
    ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
