"""``dpmval stress``: push each scene until it breaks, and map where it does.

Collision sweeps (DPMFoam by default; ``--backend refdem`` for the reference DEM), on
paper case 1's head-on impact: dt x E at CRS 12 (paper cases 8-10 sit at E = 5e10,
dt = 1e-5), CRS x E at dt = 1e-5 (tiny CRS), approach speed x E (high velocity).
Bed sweeps on a small bed (6 x 2 x 18 cells of the paper's size, ~400 particles, so a
run takes seconds): dt (gas Courant), E at the tutorial's dt, tiny CRS, inlet velocity up
to beyond the terminal velocity, and start positions overlapping by up to 30% of d
(rendered without the scene's overlap check, which would refuse them).

Every run is classified by :mod:`dpmval.metrics.stability` (stable / inaccurate /
unstable) next to what :func:`dpmval.stability.predict` said before it ran. Outputs in
``OUT/``: ``stress.csv`` (every run), ``boundary.csv`` (per sweep and E: the largest
value still stable), and ``map_<sweep>.png`` (status over the swept parameters).
"""

from __future__ import annotations

import argparse
import csv
import logging
import math
import time
from pathlib import Path
from typing import Any

import numpy as np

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
          "speed", "inlet_velocity", "initial_overlap", "predicted", "predicted_reasons",
          "status", "reasons", "impulse_error_pct", "e_estimated", "overlap_frac",
          "courant_max", "particles_lost", "height_frac", "wall_s")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("stress", help="stability stress tests: sweep until it breaks, "
                       "classify each run, map the boundary")
    p.add_argument("scenes", nargs="*", default=["collision"],
                   help="collision, bed or all (default: collision)")
    p.add_argument("--backend", default="openfoam", choices=("openfoam", "refdem"),
                   help="collision backend")
    p.add_argument("--sweeps", default="",
                   help="comma list of sweeps to run (default: all of the scenes'): "
                   + ", ".join([*COLLISION_SWEEPS, *BED_SWEEPS]))
    p.add_argument("--out", type=Path, default=Path("results/stress"))
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from dpmval.errors import ParameterError

    scenes = ["collision", "bed"] if args.scenes == ["all"] else args.scenes
    for s in scenes:
        if s not in ("collision", "bed"):
            raise ParameterError("scene", s, "collision, bed or all")
    only = {s.strip() for s in args.sweeps.split(",") if s.strip()}
    unknown = only - set(COLLISION_SWEEPS) - set(BED_SWEEPS)
    if unknown:
        raise ParameterError("sweeps", args.sweeps,
                             "names among " + ", ".join([*COLLISION_SWEEPS, *BED_SWEEPS]))
    args.out.mkdir(parents=True, exist_ok=True)
    rows: list[dict[str, Any]] = []
    t0 = time.monotonic()
    if "collision" in scenes:
        rows += collision_sweeps(args.out, args.backend, only)
    if "bed" in scenes:
        rows += bed_sweeps(args.out, only)
    write_outputs(rows, args.out, merge=True)
    counts: dict[str, int] = {}
    for r in rows:
        counts[r["status"]] = counts.get(r["status"], 0) + 1
    print(f"{len(rows)} runs in {time.monotonic() - t0:.0f} s: {counts}")
    for b in boundary(rows):
        where = f" {b['y_name']}={b['y']:g}" if b["y_name"] != "-" else ""
        print(f"  {b['sweep']}{where}: largest stable {b['x_name']} = "
              f"{b['largest_stable']}, first unstable = {b['first_unstable']}")
    print(f"wrote {args.out / 'stress.csv'}, {args.out / 'boundary.csv'} and maps")
    return 0


# -- collision --------------------------------------------------------------------------

def collision_point(values: dict[str, Any], backend: str, work: Path) -> dict[str, Any]:
    """One impact of the stress sweeps, classified (a failed run is a row, not a crash)."""
    from dpmval.bench.collision_grid import base_params
    from dpmval.errors import HarnessError
    from dpmval.execute import execute
    from dpmval.metrics.collision import CollisionTrace
    from dpmval.metrics.stability import classify_collision
    from dpmval.scenes.collision import CollisionScene
    from dpmval.stability import predict, worst

    scene = CollisionScene()
    over = dict(values)
    speed = over.pop("speed", 1.0)
    over.update(u1=(speed, 0.0, 0.0), u2=(-speed, 0.0, 0.0))
    row: dict[str, Any] = {"scene": "collision", "backend": backend, "speed": speed,
                           **{k: v for k, v in values.items() if k != "speed"}}
    try:
        params = scene.resolve({**base_params(), **over})
    except HarnessError as exc:  # refused before running (e.g. too many steps)
        row.update(predicted="refused", status="refused", reasons=str(exc))
        return row
    warns = predict("collision", params)
    row.update(predicted=worst(warns), predicted_reasons="; ".join(w.code for w in warns))
    tag = "-".join(f"{k}{values[k]:g}" for k in sorted(values))
    t0 = time.monotonic()
    try:
        res = execute(scene, params, work / backend / tag, progress=False, backend=backend,
                      timeout=300)
    except HarnessError as exc:
        v = classify_collision(error=exc)
        row.update(status=v.status, reasons="; ".join(v.reasons),
                   wall_s=time.monotonic() - t0)
        return row
    trace = CollisionTrace.from_arrays(res["arrays"]) if "arrays" in res else None
    v = classify_collision(trace, res, e_input=res.get("e_input"))
    row.update(status=v.status, reasons="; ".join(v.reasons), wall_s=res.get("wall_s"),
               impulse_error_pct=res.get("impulse_error_pct"),
               e_estimated=res.get("e_estimated"),
               overlap_frac=res["interp_max_m"] / params["d1"])
    return row


def collision_sweeps(out: Path, backend: str, only: set[str] | None = None
                     ) -> list[dict[str, Any]]:
    rows = []
    for name, sw in COLLISION_SWEEPS.items():
        if only and name not in only:
            continue
        (xn, xs), (yn, ys) = sw["x"], sw["y"]
        for y in ys:
            for x in xs:
                row = collision_point({**sw["fixed"], xn: x, yn: y}, backend,
                                      out / "cases" / name)
                row["sweep"] = name
                rows.append(row)
                log.info("%s %s=%g %s=%g: %s (predicted %s)", name, xn, x, yn, y,
                         row["status"], row["predicted"])
    return rows


# -- bed --------------------------------------------------------------------------------

def _overlap_bed_scene() -> Any:
    """The bed scene without its start-overlap refusal: stress runs need overlapping starts."""
    from dpmval.scenes.bed import BedScene

    class OverlapBed(BedScene):
        def check(self, params: dict[str, Any]) -> None:
            from dpmval.scenes.bed import decomposition

            decomposition(params)

    return OverlapBed()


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


def bed_point(values: dict[str, Any], work: Path) -> dict[str, Any]:
    """One small-bed run of the stress sweeps, classified."""
    from dpmval.errors import HarnessError
    from dpmval.execute import execute
    from dpmval.foam.logs import read_solver_log
    from dpmval.metrics.bed import sphere_mass
    from dpmval.metrics.stability import classify_bed
    from dpmval.stability import bed_particle_speed, positions_overlap_fraction, predict, worst

    over = dict(values)
    overlap = over.pop("initial_overlap", 0.0)
    tag = "-".join(f"{k}{values[k]:g}" for k in sorted(values))
    case = work / tag
    row: dict[str, Any] = {"scene": "bed", "backend": "openfoam", **values}
    scene = _overlap_bed_scene()
    if overlap > 0:
        pos_file = work / f"positions-{overlap:g}.txt"
        pos_file.parent.mkdir(parents=True, exist_ok=True)
        base = scene.resolve({**SMALL_BED, **over})
        pts = overlapping_positions(base, overlap)
        np.savetxt(pos_file, pts)
        over.update(packing="file", positions_file=str(pos_file.resolve()))
    params = scene.resolve({**SMALL_BED, **over})
    warns = predict("bed", params)
    row.update(predicted=worst(warns), predicted_reasons="; ".join(w.code for w in warns))
    t0 = time.monotonic()
    try:
        res = execute(scene, params, case, np=1, progress=False, timeout=900)
        if not (case / "log.DPMFoam").is_file():  # a cache hit: the log checks need a run
            res = execute(scene, params, case, np=1, progress=False, timeout=900,
                          force=True)
    except HarnessError as exc:
        v = classify_bed(error=exc, n_particles=params["n_particles"], particle_mass=1,
                         speed_limit=1)
        row.update(status=v.status, reasons="; ".join(v.reasons),
                   wall_s=time.monotonic() - t0)
        return row
    df = read_solver_log(case / "log.DPMFoam")
    frac = None
    try:
        from dpmval.foam.readers import read_case_cloud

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


def bed_sweeps(out: Path, only: set[str] | None = None) -> list[dict[str, Any]]:
    rows = []
    for name, sw in BED_SWEEPS.items():
        if only and name not in only:
            continue
        xn, xs = sw["x"]
        for x in xs:
            row = bed_point({**sw["fixed"], xn: x}, out / "cases" / name)
            row["sweep"] = name
            rows.append(row)
            log.info("%s %s=%g: %s (predicted %s) %s", name, xn, x, row["status"],
                     row["predicted"], row.get("reasons", ""))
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
        with open(path, newline="") as fh:
            old = [dict(r) for r in csv.DictReader(fh) if r["sweep"] not in sweeps]
        for r in old:
            for k in ("youngs_modulus", "dt", "collision_resolution_steps", "speed",
                      "inlet_velocity", "initial_overlap"):
                if r.get(k) not in (None, ""):
                    r[k] = float(r[k])
        rows = old + rows
    from dpmval.bench import write_rows

    write_rows(path, rows, FIELDS)
    with open(out / "boundary.csv", "w", newline="") as fh:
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
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    xn, yn = _sweep_axes(sweep)
    fig, ax = plt.subplots(figsize=(6.4, 4.2 if yn else 2.6))
    for r in rows:
        y = float(r[yn]) if yn else 0.0
        ax.scatter(float(r[xn]), y, s=180, color=COLORS.get(r["status"], "k"),
                   edgecolors=COLORS.get(r.get("predicted"), "k"), linewidths=2.5)
    for status, c in COLORS.items():
        ax.scatter([], [], color=c, label=status, s=60)
    ax.set_xscale("log" if xn in ("dt", "youngs_modulus", "speed") else "linear")
    if yn:
        ax.set_yscale("log")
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
