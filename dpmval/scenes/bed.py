"""The Goldschmidt pseudo-2D fluidized bed (paper Sect. 4.2, Table 3) as a generic bed scene.

Coordinates as in OpenFOAM's tutorial: x is the depth (thin direction), y the width,
z the height with gravity along -z; the box spans x in [-D/2, D/2], y in [-W/2, W/2],
z in [0, H]. The paper's values are the defaults; any other box, particle or velocity
renders without code changes.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from dpmval.errors import ParameterError
from dpmval.params import Param, ParamSpec
from dpmval.scenes.base import Scene
from dpmval.scenes.collision_params import alpha_from_restitution

UMF_PAPER = 1.25  # m/s, Goldschmidt's minimum fluidization velocity


def _p(name: str, default: Any, unit: str = "", doc: str = "", **kw: Any) -> Param:
    return Param(name=name, default=default, unit=unit, doc=doc, **kw)


BED_SPEC = ParamSpec((
    _p("width", 0.150, "m", "bed width W (y)", low=0, low_open=True),
    _p("depth", 0.015, "m", "bed depth D (x)", low=0, low_open=True),
    _p("height", 0.450, "m", "column height H (z)", low=0, low_open=True),
    _p("cells_depth", 2, "", "cells across the depth", kind=int, low=1, high=1000),
    _p("cells_width", 30, "", "cells across the width", kind=int, low=1, high=10000),
    _p("cells_height", 90, "", "cells along the height", kind=int, low=1, high=10000),
    _p("n_particles", 24750, "", "number of particles", kind=int, low=1, high=10_000_000),
    _p("particle_diameter", 0.0025, "m", "particle diameter", low=0, low_open=True),
    _p("particle_density", 2526.0, "kg/m^3", "particle density", low=0, low_open=True),
    _p("youngs_modulus", 1e8, "Pa", "particle Young's modulus", low=0, low_open=True),
    _p("poisson_ratio", 0.35, "", "particle Poisson ratio", low=-1, high=0.5,
       low_open=True, high_open=True),
    _p("restitution", 0.97, "", "particle-particle restitution (paper: 0.97)", low=0,
       high=1, low_open=True, optional=True),
    _p("alpha", None, "", "pair dashpot alpha; overrides restitution when set "
       "(tutorial: 0.02)", low=0, high=math.sqrt(5), high_open=True, optional=True),
    _p("friction", 0.10, "", "particle-particle friction", low=0),
    _p("wall_youngs_modulus", 1e8, "Pa", "wall Young's modulus", low=0, low_open=True),
    _p("wall_poisson_ratio", 0.23, "", "wall Poisson ratio", low=-1, high=0.5,
       low_open=True, high_open=True),
    _p("wall_restitution", 0.97, "", "particle-wall restitution", low=0, high=1,
       low_open=True),
    _p("wall_alpha", None, "", "wall dashpot alpha; overrides wall_restitution when set "
       "(tutorial: 0.01)", low=0, high=math.sqrt(5), high_open=True, optional=True),
    _p("wall_friction", 0.09, "", "particle-wall friction", low=0),
    _p("collision_resolution_steps", 12, "", "collisionResolutionSteps (pair and wall)",
       kind=int, low=1, high=100000),
    _p("inlet_velocity", None, "m/s", "superficial inlet gas velocity (default: "
       "u_over_umf * umf)", low=0, optional=True),
    _p("u_over_umf", 1.5, "", "inlet velocity as a multiple of umf", low=0),
    _p("umf", UMF_PAPER, "m/s", "minimum fluidization velocity used for u_over_umf",
       low=0, low_open=True),
    _p("gas_density", 1.2, "kg/m^3", "gas density", low=0, low_open=True),
    _p("gas_viscosity", 1.2e-5, "Pa s", "gas dynamic viscosity", low=0, low_open=True),
    _p("gravity", 9.81, "m/s^2", "gravitational acceleration (along -z)", low=0),
    _p("drag", True, "", "ErgunWenYuDrag on the particles", kind=bool),
    _p("coupled", True, "", "two-way coupling (particle forces act on the gas)", kind=bool),
    _p("collisions", True, "", "pair and wall collisions", kind=bool),
    _p("interpolation", "cellPoint", "", "gas velocity interpolation to particles",
       kind=str, choices=("cellPoint", "cell")),
    _p("dt", 2e-5, "s", "time step", low=0, low_open=True, high=1.0),
    _p("end_time", 0.01, "s", "simulated time", low=0, low_open=True),
    _p("write_interval", 0.01, "s", "interval between written snapshots", low=0,
       low_open=True),
    _p("purge_write", 0, "", "keep only the last N written times (0 keeps all)", kind=int,
       low=0),
    _p("average_start", 0.0, "s", "start of the fieldAverage window", low=0),
    _p("field_average", False, "", "time-average gas fraction and velocity in the solver",
       kind=bool),
    _p("pressure_probes", True, "", "inlet/outlet pressure every step (function objects)",
       kind=bool),
    _p("packing", "lattice", "", "initial particles: a lattice that falls and settles, "
       "or a positions file", kind=str, choices=("lattice", "file")),
    _p("positions_file", "", "", "positions file (x y z per line, or an OpenFOAM "
       "vectorField) when packing=file", kind=str),
    _p("lattice_spacing", 1.2, "d", "lattice spacing in particle diameters", low=1.0),
    _p("np", 1, "", "MPI ranks", kind=int, low=1, high=4096),
))


class BedScene(Scene):
    """A (pseudo-2D or 3D box) fluidized bed driven by DPMFoam."""

    name = "bed"
    spec = BED_SPEC
    profiles = {
        # the paper's bed, a few hundredths of a second: the pipeline end to end
        "smoke": {"end_time": 0.02, "write_interval": 0.01, "np": 2},
        "quick": {"end_time": 0.2, "write_interval": 0.01, "np": 2},
        # the paper's exact set-up: 20 s, statistics over the last 5 s
        "paper": {"end_time": 20.0, "write_interval": 0.01, "average_start": 15.0,
                  "field_average": True},
    }

    def check(self, params: dict[str, Any]) -> None:
        d = params["particle_diameter"]
        for name in ("width", "depth"):
            if params[name] < d:
                raise ParameterError(name, params[name],
                                     f">= the particle diameter ({d:g} m)")
        if params["packing"] == "file":
            path = Path(params["positions_file"])
            if not params["positions_file"] or not path.is_file():
                raise ParameterError("positions_file", params["positions_file"],
                                     "an existing file when packing=file")
            check_packing(initial_positions(params), params)
        else:
            capacity = len(lattice_points(params, limit=None))
            if capacity < params["n_particles"]:
                raise ParameterError(
                    "n_particles", params["n_particles"],
                    f"at most {capacity} particles fit the lattice of spacing "
                    f"{params['lattice_spacing']:g} d in this box")
        if params["write_interval"] < params["dt"]:
            raise ParameterError("write_interval", params["write_interval"],
                                 f">= dt ({params['dt']:g} s)")
        if params["end_time"] < params["dt"]:
            raise ParameterError("end_time", params["end_time"], f">= dt ({params['dt']:g} s)")
        decomposition(params)  # raises if np cannot split the width

    def context(self, params: dict[str, Any]) -> dict[str, Any]:
        ctx = dict(params)
        ctx.update(
            x_min=-params["depth"] / 2, x_max=params["depth"] / 2,
            y_min=-params["width"] / 2, y_max=params["width"] / 2,
            inlet_velocity=inlet_velocity(params),
            gas_kinematic_viscosity=params["gas_viscosity"] / params["gas_density"],
            pair_alpha=(params["alpha"] if params["alpha"] is not None
                        else alpha_from_restitution(params["restitution"])),
            wall_alpha=(params["wall_alpha"] if params["wall_alpha"] is not None
                        else alpha_from_restitution(params["wall_restitution"])),
            decomposition=decomposition(params),
            write_control="runTime",
        )
        return ctx

    def write_extra(self, params: dict[str, Any], case_dir: Path) -> None:
        positions = initial_positions(params)
        write_positions_file(case_dir / "constant" / "kinematicCloudPositions", positions)

    def collect(self, case_dir: Path, params: dict[str, Any], *,
                backend: str = "openfoam") -> tuple[dict[str, Any], dict[str, Any]]:
        """Mean particle height per written time and the particle count at the end."""
        from dpmval.foam.readers import cloud_times, read_case_cloud

        times = cloud_times(case_dir)
        heights = []
        last = None
        for t in times:
            last = read_case_cloud(case_dir, t, fields=())
            heights.append(float(last["xyz"][:, 2].mean()))
        n_end = int(len(last["xyz"])) if last is not None else 0
        result = {"n_particles_end": n_end, "particles_lost": params["n_particles"] - n_end,
                  "simulated_s": times[-1] if times else 0.0}
        arrays = {"times": np.array(times), "mean_height": np.array(heights)}
        return result, arrays


def check_packing(positions: np.ndarray, params: dict[str, Any],
                  overlap_tolerance: float = 0.01) -> None:
    """Every particle inside the box and no two overlapping by more than 1% of d."""
    from scipy.spatial import cKDTree

    r = params["particle_diameter"] / 2
    lo = np.array([-params["depth"] / 2, -params["width"] / 2, 0.0]) + r
    hi = np.array([params["depth"] / 2, params["width"] / 2, params["height"]]) - r
    outside = np.flatnonzero(np.any((positions < lo) | (positions > hi), axis=1))
    if outside.size:
        i = int(outside[0])
        raise ParameterError(
            "positions_file", params["positions_file"],
            f"particles whose sphere lies inside the box {lo - r} .. {hi + r} m; "
            f"{outside.size} do not, e.g. particle {i} at {positions[i].tolist()}")
    d = params["particle_diameter"]
    pairs = cKDTree(positions).query_pairs(d * (1 - overlap_tolerance), output_type="ndarray")
    if len(pairs):
        i, j = (int(k) for k in pairs[0])
        gap = float(np.linalg.norm(positions[i] - positions[j]))
        raise ParameterError(
            "positions_file", params["positions_file"],
            f"non-overlapping particles (centre distance >= {1 - overlap_tolerance:g} d); "
            f"{len(pairs)} pairs overlap, e.g. particles {i} and {j} at {gap:.3g} m")


def inlet_velocity(params: dict[str, Any]) -> float:
    if params["inlet_velocity"] is not None:
        return float(params["inlet_velocity"])
    return params["u_over_umf"] * params["umf"]


def decomposition(params: dict[str, Any]) -> tuple[int, int, int]:
    """Split across the width only: the bed is dense at the bottom, so height cuts unbalance."""
    n = params["np"]
    if n > params["cells_width"]:
        raise ParameterError("np", n, f"<= cells_width ({params['cells_width']}): the bed is "
                             "decomposed across its width")
    return (1, n, 1)


def lattice_points(params: dict[str, Any], limit: int | None) -> np.ndarray:
    """A simple cubic lattice filling the box from the bottom, layer by layer (as the tutorial)."""
    d = params["particle_diameter"]
    s = params["lattice_spacing"] * d
    nx = max(int((params["depth"] - d) // s) + 1, 1)
    ny = max(int((params["width"] - d) // s) + 1, 1)
    nz = max(int((params["height"] - d) // s) + 1, 1)
    # centre the lattice in x and y; first layer one radius plus a margin above the floor
    xs = (np.arange(nx) - (nx - 1) / 2) * s
    ys = (np.arange(ny) - (ny - 1) / 2) * s
    per_layer = nx * ny
    layers = nz if limit is None else min(nz, -(-limit // per_layer))
    zs = d / 2 + (s - d) / 2 + np.arange(layers) * s
    z, y, x = np.meshgrid(zs, ys, xs, indexing="ij")
    pts = np.column_stack([x.ravel(), y.ravel(), z.ravel()])
    return pts if limit is None else pts[:limit]


def initial_positions(params: dict[str, Any]) -> np.ndarray:
    if params["packing"] == "file":
        pts = read_positions_text(Path(params["positions_file"]))
        if len(pts) != params["n_particles"]:
            raise ParameterError("positions_file", params["positions_file"],
                                 f"a file with n_particles = {params['n_particles']} "
                                 f"positions (it has {len(pts)})")
        return pts
    return lattice_points(params, limit=params["n_particles"])


def read_positions_text(path: Path) -> np.ndarray:
    """Positions from ``x y z`` lines or an OpenFOAM vectorField ``((x y z) ...)``."""
    text = path.read_text()
    if "FoamFile" in text:
        text = text[text.index("}", text.index("FoamFile")) + 1:]
        text = text[text.index("(") + 1:text.rindex(")")]
    nums = np.array(text.replace("(", " ").replace(")", " ").split(), dtype=float)
    return nums.reshape(-1, 3)


def write_positions_file(path: Path, positions: np.ndarray) -> None:
    """Write ``kinematicCloudPositions`` for manualInjection (an ascii vectorField)."""
    lines = [
        "FoamFile",
        "{",
        "    version     2.0;",
        "    format      ascii;",
        "    class       vectorField;",
        "    object      kinematicCloudPositions;",
        "}",
        "",
        f"{len(positions)}",
        "(",
    ]
    lines += [f"({x:.9g} {y:.9g} {z:.9g})" for x, y, z in positions]
    lines += [")", ""]
    path.write_text("\n".join(lines))
