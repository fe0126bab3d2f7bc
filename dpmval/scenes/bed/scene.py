"""The Goldschmidt pseudo-2D fluidized bed (paper Sect. 4.2, Table 3) as a generic bed scene.

Coordinates as in OpenFOAM's tutorial: x is the depth (thin direction), y the width,
z the height with gravity along -z; the box spans x in [-D/2, D/2], y in [-W/2, W/2],
z in [0, H]. The paper's values are the defaults; any other box, particle or velocity
renders without code changes.
"""

from __future__ import annotations

import gzip
import math
import re
import shutil
from pathlib import Path
from typing import Any

import numpy as np

from dpmval.errors import ParameterError
from dpmval.foam.runner import run_app, run_solver
from dpmval.params import Param, ParamSpec
from dpmval.physics import alpha_from_restitution
from dpmval.scenes.base import TEMPLATE_ROOT, Scene, foam_value
from dpmval.scenes.bed import backends as bed_backends
from dpmval.scenes.bed.collect import collect_bed, expected_end, stop_reason
from dpmval.scenes.bed.reduce import BedReducer, PollHook, ReducerThread

UMF_PAPER = 1.25  # m/s, Goldschmidt's minimum fluidization velocity
# the paper's velocities (U/Umf) and its Fig. 7 bubble-eruption snapshot time at each
FIG7_TIMES = {1.25: 2.76, 1.5: 4.61, 2.0: 0.59}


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
    # not a contact: DPMFoam has no wall model on symmetry patches, so a centre reaches the
    # plane and LocalInteraction's rebound takes U -= mu*Ut at each hit, whatever the normal
    # velocity (docs/bed.md, the momentum balance). None keeps every state and case saved
    # before this parameter existed matching (they rendered wall_friction there).
    _p("front_back_friction", None, "", "rebound friction mu on the frontAndBack symmetry "
       "planes (default: wall_friction, as the tutorial and the paper)", low=0,
       optional=True),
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
    # fixed-bed mode (added for dpmval ergun): particles held in place, only gas + drag run
    _p("fixed_bed", False, "", "hold the particles in place: no collisions, no gravity "
       "force on them, rho0 = fixed_bed_density (ErgunWenYuDrag and the gas momentum "
       "source do not depend on the particle mass; the gas keeps g)", kind=bool),
    _p("fixed_bed_density", 1e12, "kg/m^3", "rho0 used when fixed_bed (a sub-Umf drag then moves a "
       "particle by ~1e-8 m per simulated second)", low=0, low_open=True),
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
    _p("packing", "dense", "", "initial particles: 'dense' (a touching body-centred "
       "lattice filling bed_height, already settled), 'lattice' (the tutorial's loose "
       "lattice that falls and settles in DPMFoam), 'file' (positions_file) or 'settled' "
       "(dpmval.refdem.packing.settle_packing, cached)", kind=str,
       choices=("dense", "lattice", "file", "settled")),
    _p("bed_height", 0.150, "m", "initial bed height for packing=dense/settled (paper: "
       "150 mm, solid fraction N*Vp/(W*D*Hb) = 0.6)", low=0, low_open=True),
    _p("positions_file", "", "", "positions file (x y z per line, or an OpenFOAM "
       "vectorField) when packing=file", kind=str),
    _p("lattice_spacing", 1.2, "d", "lattice spacing in particle diameters", low=1.0),
    _p("particle_store_interval", 0.05, "s", "interval at which float32 particle "
       "positions/velocities/spins are kept in the reduced store (0: never); 20 s at "
       "0.05 s is ~360 MB for the paper bed", low=0),
    _p("segment_time", 0.5, "s", "run the solver in segments of this length (rounded "
       "to write times); each segment's log is gzipped when it ends", low=0, low_open=True),
    _p("stop_window_s", 0.0, "s", "stop the run once its stationary window (the one rule: "
       "after its last switch, from MSER-5's cut on <h_p>, no trend) holds this long, "
       "checked at each segment's end (0: run to end_time; the paper's statistics are "
       "decided at 3 s)", low=0),
    _p("keep_raw", False, "", "keep every raw time folder (default: reduce each snapshot "
       "and delete it, keeping only the newest for restarts)", kind=bool),
    _p("np", 1, "", "MPI ranks", kind=int, low=1, high=4096),
    _p("decompose", "", "", "ranks per axis 'nx ny nz' (product = np); empty: split the "
       "width only (balanced for a bed dense at the bottom)", kind=str),
))


class BedScene(Scene):
    """A (pseudo-2D or 3D box) fluidized bed driven by DPMFoam."""

    name = "bed"
    spec = BED_SPEC
    # 4: the window by the one rule (metrics.stationarity), Tables 4-5 SEs in the result
    result_version = "4"
    profiles = {
        # the paper's bed and material, 0.01 s (500 steps): the pipeline end to end,
        # ~2 min on 2 free cores (~0.17 s/step at E = 1e8: 3 collision sub-cycles) where
        # the profiles were set, 3.9-6.8 min on a 2.45 GHz AMD EPYC (0.46-0.75 s/step; docs/bed.md)
        "smoke": {"end_time": 0.01, "write_interval": 0.002,
                  "particle_store_interval": 0.004, "np": 2},
        # the paper's bed with E = 1e7 and 6 collision steps: one collision sub-cycle
        # per 2e-5 s step up to 3.6 m/s particle speed (see docs/bed.md); the first
        # 0.04 s of the long run (2000 steps): where round-off has just parted runs of
        # the same set-up, so the regression's bound is at its tightest, and the plug's
        # lift has begun, so the momentum balance still shows its front/back-plane
        # friction (+21 % of W at 0.04 s). Until issue 27 it ran 0.1 s (5000 steps,
        # 0.092 s each on 2 free cores of the machine the profile was set on, 0.188 s on
        # a 2.45 GHz AMD EPYC): 80 % of `make validate`
        "quick": {"youngs_modulus": 1e7, "wall_youngs_modulus": 1e7,
                  "collision_resolution_steps": 6, "end_time": 0.04,
                  "write_interval": 0.005, "particle_store_interval": 0.01, "np": 2},
        # the paper's exact set-up: 20 s, statistics over the last 5 s
        "paper": {"end_time": 20.0, "write_interval": 0.01, "average_start": 15.0,
                  "field_average": True},
    }

    @property
    def template_dir(self) -> Path:
        """``case_templates/bed``, for the variants (ergun, bed-overlap) too."""
        return TEMPLATE_ROOT / "bed"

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
        elif params["packing"] == "dense":
            try:
                dense_packing(params)  # raises if the bed height cannot hold them
            except ParameterError:
                try:
                    dense_packing({**params, "bed_height": params["height"]})
                except ParameterError:
                    raise ParameterError(
                        "n_particles", params["n_particles"],
                        "fewer particles: they do not fit the box even packed to its "
                        "full height") from None
                raise
        elif params["packing"] == "lattice":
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
            patch_friction={patch: params["wall_friction"]
                            for patch in ("top", "bottom", "walls")}
            | {"frontAndBack": (params["front_back_friction"]
                                if params["front_back_friction"] is not None
                                else params["wall_friction"])},
            decomposition=decomposition(params),
            write_control="runTime",
        )
        return ctx

    def write_extra(self, params: dict[str, Any], case_dir: Path) -> None:
        positions = initial_positions(params)
        write_positions_file(case_dir / "constant" / "kinematicCloudPositions", positions)

    def run_case(self, case_dir: Path, params: dict[str, Any], *, np: int = 1,
                 timeout: float | None = None, progress: bool = True,
                 backend: str = "openfoam", resume: bool = False,
                 on_poll: PollHook | None = None) -> None:
        """blockMesh and DPMFoam, reducing each completed snapshot as the solver runs.

        With ``resume`` an interrupted case restarts from its newest reduced snapshot
        (raw folders after it may be half written and are dropped first). ``on_poll`` is
        called after each poll of the reducer (the caller's live page, say). With
        ``stop_window_s`` the run ends at the first segment's end at which its stationary
        window holds that long (:func:`~dpmval.scenes.bed.collect.stop_reason`).
        """
        if backend != "openfoam":  # the reference CFD-DEM: a registered runner, same store
            bed_backends.run(backend, case_dir, params, resume=resume, on_poll=on_poll,
                             timeout=timeout, progress=progress)
            return
        reducer = BedReducer(case_dir, params, delete_raw=not params["keep_raw"],
                             on_poll=on_poll)
        started = resume and (case_dir / "constant" / "polyMesh" / "faces").is_file()
        if started:
            reducer.prepare_resume()
        else:
            run_app(case_dir, "blockMesh", progress=False, timeout=timeout)
        end = params["end_time"]
        restart = latest_reduced_time(reducer) if started else 0.0
        try:
            while not stop_reason(case_dir, params, restart):
                stash_logs(case_dir)
                seg_end = segment_end(params, restart)
                set_end_time(case_dir, seg_end)
                with ReducerThread(reducer) as watcher:
                    try:
                        run_solver(case_dir, "DPMFoam", np=np, timeout=timeout,
                                   progress=progress, resume=started,
                                   on_time=reducer.on_time,
                                   run_end=expected_end(case_dir, params))
                    except KeyboardInterrupt:  # SIGINT/SIGTERM: keep what is complete
                        reducer.poll()
                        raise
                reducer.poll(final=True)
                if watcher.error is not None:
                    raise watcher.error
                started = True
                restart = seg_end
                if seg_end >= end - 0.5 * params["dt"]:
                    break
        finally:
            set_end_time(case_dir, end)  # the rendered controlDict again (the cache key)
        stash_logs(case_dir, keep_last=True)

    def key_suffix(self, backend: str) -> str:
        """The cache key's part for a non-DPMFoam backend (:mod:`.backends`)."""
        return bed_backends.key_suffix(backend)

    def collect(self, case_dir: Path, params: dict[str, Any], *,
                backend: str = "openfoam") -> tuple[dict[str, Any], dict[str, Any]]:
        """Metrics and arrays from the reduced store (see :mod:`dpmval.scenes.bed.reduce`)."""
        return collect_bed(case_dir, params)


class OverlapBedScene(BedScene):
    """The bed without its start-overlap refusal: the stress runs start from overlapping
    packings on purpose. A registered scene of its own, so a SLURM node can build it."""

    name = "bed-overlap"

    def check(self, params: dict[str, Any]) -> None:
        decomposition(params)


def segment_end(params: dict[str, Any], restart: float) -> float:
    """End of the next solver segment: ``segment_time`` on, on a write time, <= end_time.

    Long runs go in segments so each solver log (~2 kB per step, 2 GB for the paper's
    10^6 steps) is compressed when its segment ends instead of filling the disk.
    """
    wi = params["write_interval"]
    n = max(1, round(params["segment_time"] / wi))
    k = math.floor(restart / wi + 0.5) + n
    return min(k * wi, params["end_time"])


def set_end_time(case_dir: Path, end: float) -> None:
    path = case_dir / "system" / "controlDict"
    text = path.read_text(encoding="utf-8")
    new = re.sub(r"^(endTime\s+)[^;]+;", lambda m: f"{m.group(1)}{foam_value(end)};", text,
                 count=1, flags=re.MULTILINE)
    if new != text:
        path.write_text(new, encoding="utf-8")


def stash_logs(case_dir: Path, keep_last: bool = False) -> None:
    """gzip the solver log(s) of finished or interrupted segments into reduced/logs/."""
    logs = case_dir / "reduced" / "logs"
    for name in ("log.DPMFoam.running", "log.DPMFoam"):
        src = case_dir / name
        if not src.is_file() or (keep_last and name == "log.DPMFoam"):
            continue
        logs.mkdir(parents=True, exist_ok=True)
        k = len(list(logs.glob("*.gz")))
        with open(src, "rb") as fin, gzip.open(logs / f"{k:04d}-{name}.gz", "wb") as fout:
            shutil.copyfileobj(fin, fout)
        src.unlink()


def latest_reduced_time(reducer: Any) -> float:
    return max((float(n) for n in reducer.done), default=0.0)


def check_packing(positions: np.ndarray, params: dict[str, Any],
                  overlap_tolerance: float = 0.01) -> None:
    """Every particle inside the box and no two overlapping by more than 1% of d."""
    r = params["particle_diameter"] / 2
    tol = 1e-9 * r  # round-off of coordinates written on a grid
    lo = np.array([-params["depth"] / 2, -params["width"] / 2, 0.0]) + r - tol
    hi = np.array([params["depth"] / 2, params["width"] / 2, params["height"]]) - r + tol
    outside = np.flatnonzero(np.any((positions < lo) | (positions > hi), axis=1))
    if outside.size:
        i = int(outside[0])
        raise ParameterError(
            "positions_file", params["positions_file"],
            f"particles whose sphere lies inside the box {lo - r} .. {hi + r} m; "
            f"{outside.size} do not, e.g. particle {i} at {positions[i].tolist()}")
    from scipy.spatial import cKDTree  # heavy (~0.5 s): only a case with particles needs it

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


def run_label(params: dict[str, Any]) -> str:
    """A velocity's folder name: ``U<m/s>`` when set directly, else ``u<x>umf`` (a run's
    cases are ``<out>/<label>/case``, its saved state ``reference_runs/bed-<label>``)."""
    if params["inlet_velocity"] is not None:
        return f"U{inlet_velocity(params):g}"
    return f"u{params['u_over_umf']:g}umf"


def decomposition(params: dict[str, Any]) -> tuple[int, int, int]:
    """Split across the width only: the bed is dense at the bottom, so height cuts unbalance."""
    n = params["np"]
    if params.get("decompose", "").strip():
        try:
            parts = tuple(int(v) for v in params["decompose"].replace(",", " ").split())
        except ValueError:
            parts = ()
        if len(parts) != 3 or min(parts) < 1 or math.prod(parts) != n:
            raise ParameterError("decompose", params["decompose"],
                                 f"three positive integers whose product is np ({n})")
        cells = (params["cells_depth"], params["cells_width"], params["cells_height"])
        if any(k > c for k, c in zip(parts, cells, strict=True)):
            raise ParameterError("decompose", params["decompose"],
                                 f"at most {cells} ranks per axis (the cells)")
        return parts
    if n > params["cells_width"]:
        raise ParameterError("np", n, f"<= cells_width ({params['cells_width']}): the bed is "
                             "decomposed across its width (or set decompose='nx ny nz')")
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
    if params["packing"] == "dense":
        return dense_packing(params)
    if params["packing"] == "settled":
        return settled_packing(params)
    return lattice_points(params, limit=params["n_particles"])


def _quantum(d: float) -> float:
    """Grid the dense packing snaps to: 1 um for mm beads (~4e-4 d).

    Coordinates on a round grid write exactly to the positions file, and particles that
    move by a few nm in the first steps never straddle a rounding boundary of a reader.
    """
    return 10.0 ** math.floor(math.log10(d * 1e-3))


def _bct_shifts(params: dict[str, Any], s: float) -> tuple[float, float]:
    """Odd-layer shift per axis: s/2 where a shifted row still fits, else 0 (thin boxes)."""
    d = params["particle_diameter"]
    return tuple(s / 2 if params[name] - d >= s / 2 - 1e-12 else 0.0  # type: ignore[return-value]
                 for name in ("depth", "width"))


def _axis_points(lo: float, hi: float, s: float, q: float) -> np.ndarray:
    """Points lo' + i s (lo' = lo snapped up to the grid q) that stay <= hi."""
    start = math.ceil(lo / q - 1e-6) * q
    if start > hi + 1e-12:
        return np.zeros(0)
    count = int(math.floor((hi - start) / s + 1e-9)) + 1
    pts = np.round((start + s * np.arange(count)) / q) * q
    return pts[pts <= hi + 1e-12]


def _bct_layer(params: dict[str, Any], s: float, k: int) -> np.ndarray:
    """Layer ``k`` of a body-centred square lattice: odd layers shifted into the hollows."""
    d = params["particle_diameter"]
    r, q = d / 2, _quantum(d)
    ox, oy = _bct_shifts(params, s) if k % 2 else (0.0, 0.0)
    xs = _axis_points(-params["depth"] / 2 + r + ox, params["depth"] / 2 - r, s, q)
    ys = _axis_points(-params["width"] / 2 + r + oy, params["width"] / 2 - r, s, q)
    y, x = np.meshgrid(ys, xs, indexing="ij")
    return np.column_stack([x.ravel(), y.ravel()])


def dense_packing(params: dict[str, Any]) -> np.ndarray:
    """Touching layers filling ``bed_height``, so the bed starts settled (paper: 0.6).

    Square layers (in-plane spacing s >= d), every other one shifted into the hollows of
    the one below, stacked at the height ``h`` that puts ``n_particles`` between the floor
    and ``bed_height``. Among the spacings s in [d, sqrt(1.5) d] the one whose ``h`` is
    closest above contact, sqrt(d^2 - s^2/2), is taken: the bed then barely moves when
    gravity acts. s (an even number of grid steps) and h are snapped to a 1 um grid
    (:func:`_quantum`), rounding s up and h down: no overlap, and the top lies at most
    one grid step per layer below ``bed_height``. A partly filled top layer is thinned
    evenly.
    """
    d, n, hb = params["particle_diameter"], params["n_particles"], params["bed_height"]
    q = _quantum(d)
    best: tuple[float, float, float, int] | None = None
    for s_raw in np.linspace(d, math.sqrt(1.5) * d, 400):
        s = 2 * q * math.ceil(s_raw / (2 * q) - 1e-9)
        c0, c1 = len(_bct_layer(params, s, 0)), len(_bct_layer(params, s, 1))
        if c0 == 0 or c1 == 0:
            continue
        pairs = n // (c0 + c1)  # even+odd layer pairs, then the remainder
        rest = n - pairs * (c0 + c1)
        layers = 2 * pairs + (0 if rest == 0 else 1 if rest <= c0 else 2)
        h = (hb - d) / (layers - 1) if layers > 1 else d
        h = q * math.floor(h / q + 1e-9)
        sx, sy = _bct_shifts(params, s)
        contact = math.sqrt(max(d * d - sx * sx - sy * sy, 0.0))
        if h < contact or 2 * h < d or (layers > 1 and hb - d / 2 > params["height"]):
            continue
        if best is None or h - contact < best[0]:
            best = (h - contact, float(s), h, layers)
    if best is None:
        raise ParameterError("bed_height", hb, f"a height that holds {n} particles of "
                             f"{d:g} m as a packing of at most 0.74 solids in this box")
    _, s, h, layers = best
    pts = []
    left = n
    for k in range(layers):
        xy = _bct_layer(params, s, k)
        if len(xy) > left:  # partial top layer: spread evenly
            xy = xy[np.round(np.linspace(0, len(xy) - 1, left)).astype(int)]
        z = np.full(len(xy), np.round((d / 2 + k * h) / q) * q)
        pts.append(np.column_stack([xy, z]))
        left -= len(xy)
    return np.vstack(pts)[:n]


def settled_packing(params: dict[str, Any]) -> np.ndarray:
    """Positions from the reference DEM's settling (``packing=settled``), cached by the
    inputs and the reference DEM's source (``refdem.packing_store.cached_settle_packing``)."""
    from dpmval.refdem.packing_store import cached_settle_packing  # numba: only packing=settled

    r = (params["depth"] / 2, params["width"] / 2)
    pts, _ = cached_settle_packing(
        n=params["n_particles"], d=params["particle_diameter"],
        rho=params["particle_density"], box_min=(-r[0], -r[1], 0.0),
        box_max=(r[0], r[1], params["height"]), E=params["youngs_modulus"],
        nu=params["poisson_ratio"],
        alpha=(params["alpha"] if params["alpha"] is not None
               else alpha_from_restitution(params["restitution"])),
        mu=params["friction"], wall_E=params["wall_youngs_modulus"],
        wall_nu=params["wall_poisson_ratio"],
        wall_alpha=(params["wall_alpha"] if params["wall_alpha"] is not None
                    else alpha_from_restitution(params["wall_restitution"])),
        wall_mu=params["wall_friction"], g=params["gravity"])
    return pts


def read_positions_text(path: Path) -> np.ndarray:
    """Positions from ``x y z`` lines or an OpenFOAM vectorField ``((x y z) ...)``."""
    text = path.read_text(encoding="utf-8")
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
    path.write_text("\n".join(lines), encoding="utf-8")
