"""The Ergun sweep (paper Sect. 4.2.5, Fig. 12): steady pressure drop of a bed against the
superficial gas velocity, from a packed bed to a fluidized one.

Profiles: ``quick`` (``make validate``) is the paper's own bed below Umf: 24 750 particles,
2 x 30 x 90 cells, ``cellPoint``, a random pour settled by refdem between the six walls
to the paper's solid fraction (0.60 over 150 mm), fixed-bed points 0.1-0.8 Umf and a
mesh study; its fluidized half comes from the bed runs (:mod:`.ergun_fluidized`).
``test``/``smoke`` is a narrow proxy bed that runs every mode in ~3 minutes (the test
suite's). ``paper`` is the paper's whole sweep on its bed (a cluster). docs/ergun.md has
the measured numbers.

The bed: a refdem packing (:func:`packing_for`), then (profiles whose points move the
bed) brought to rest by DPMFoam itself with the gas off (:func:`dpm_settled_packing`,
cached by content hash); every point, fixed or full, starts from those positions, and the
voidages are measured on them. Each point is one DPMFoam run of the bed scene
(``case_templates/bed``) in one of two modes:

- ``fixed``: particles held in place (``fixed_bed=true``: no collisions, no gravity force
  on the particles, rho0 = 1e12 kg/m^3). Only the gas solve and the drag run. This is
  exact for a packed bed because, in OpenFOAM v1912, ``ErgunWenYuDragForce::calcCoupled``
  returns Sp = (mass/rho) * f(alpha, Re) = V_p f(alpha, Re): the particle volume, not its
  mass; and ``KinematicParcel::calcVelocity`` sets the gas source dUTrans = -m dU_cp with
  dU_cp = (Sp (Uc - U)/m) dt / (1 + Sp dt/m), i.e. -Sp (Uc - U) dt / (1 + dt/tau_p): mass
  only enters through dt/tau_p (3e-5 for glass here, 3e-14 at 1e12 kg/m^3).
- ``full``: the complete model (gravity, pair and wall collisions, drag).

``auto`` runs the cheap fixed bed first and keeps it when its Δp is below ``fixed_below``
(0.9) of the bed weight (drag < weight: the full bed stays packed), else runs ``full``.

Findings on the narrow proxy bed (the ``test`` profile; measured, numbers in its
ergun.json):

- frontAndBack are ``symmetry`` patches (as in the OpenFOAM Goldschmidt tutorial), which
  DPMFoam's wall model does not see: particles rest with centres anywhere up to those
  planes, half outside the domain, while their whole volume counts in alpha. A packing
  settled between walls one radius in therefore slumps in DPMFoam (geometric voidage over
  W x D 0.394 -> 0.257 for 600 particles); refdem now settles in a box one radius deeper
  on each side, and DPMFoam holds that bed still (v_rms ~6 mm/s of contact vibration).
  The voidage over W x D is then 0.28-0.33 (the same inputs gave 0.284 and 0.328 from two
  versions of refdem's settle_packing an hour apart; each is deterministic), denser than
  a real packing of the same spheres (~0.38 over the (D + d) deep slab the centres
  occupy), so Eq. 41's Umf falls below the paper's 1.25 m/s.
- Below Umf the fixed bed's Δp is 12-15 % below DPMFoam's own drag law summed layer by
  layer, 22-24 % below Eq. 41 at the mean cell alpha and 31-33 % below Eq. 41 at the
  geometric voidage, on the paper-like mesh (cells 2-3 d, ~15 particles per cell). Two
  causes: the gas channels through the looser wall columns (alpha 0.35-0.40 vs
  0.27-0.30 inside; superficial 0.28-0.37 vs 0.15-0.19 m/s at 0.25 m/s), and the
  cell-centred gas velocity the drag uses is not the face flux's: layer means of
  alpha U_z are 0.21 (bottom and surface layers) instead of 0.25 m/s, with an odd-even
  oscillation above the surface. Coarser meshes make it worse (1 x 2 x 12: -50 %;
  1 x 1 x 6, cells 8 d: -93 %, bed-cell superficial 0.04 instead of 0.25 m/s), so the
  mesh-voidage effect cannot be removed by coarsening (``mesh_sensitivity``).
- ``interpolation=cellPoint`` (the tutorial's) takes the noSlip walls' zero point values
  into the gas velocity seen by the wall-column particles; in a 6-cell-wide bed that cut
  the fixed-bed Δp by a further ~15 % against ``cell``. The narrow profiles use ``cell``;
  the paper profile keeps ``cellPoint``.
- Above Umf the narrow (8 d) bed slugs: from rest the whole bed lifts as one plug for
  ~0.2 s (Δp << weight while it flies, then rains onto the floor), and after that the
  window mean is ~8-12 % below the weight and the inertia-corrected mean (particles'
  momentum change over the window removed, from the solver log) 12-17 % below: the floor
  and the walls carry that share of the weight in a slugging Geldart-D bed. E = 1e7
  (10 collision steps) halves the cost per step against 1e8 here and leaves the
  sub-Umf proof within 0.2 %.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from dpmval.errors import ParameterError
from dpmval.metrics import ergun as em
from dpmval.scenes.base import Scene
from dpmval.scenes.bed import UMF_PAPER, BedScene, initial_positions

log = logging.getLogger(__name__)


class ErgunPointScene(BedScene):
    """One point of the sweep: the bed scene, plain DPMFoam run, pressure trace collected."""

    name = "ergun"
    result_version = "4"  # + the end time's gas fraction and velocity per cell
    profiles = {p: {} for p in ("smoke", "quick", "paper")}

    def check(self, params: dict[str, Any]) -> None:
        """The bed scene's checks, except that a positions file may hold centres up to the
        frontAndBack planes: those are ``symmetry`` patches, which DPMFoam's wall model
        does not see, so a settled DPMFoam bed has centres on them (the rebound of
        ``localInteraction`` only acts when a centre reaches the face)."""
        if params["packing"] != "file":
            return super().check(params)
        if not params["positions_file"] or not Path(params["positions_file"]).is_file():
            raise ParameterError("positions_file", params["positions_file"],
                                 "an existing file when packing=file")
        # a fixed bed has no collisions: an overlap only counts a lens of both spheres
        # twice in alpha (0.5 % of a sphere at 6 % d), so the refdem pour's unrelaxed
        # bottom contacts (up to 6 % d at E = 1e8, docs/ergun.md) are admissible there
        check_dpm_packing(initial_positions(params), params,
                          FIXED_OVERLAP_TOLERANCE if params["fixed_bed"] else 0.02)
        super().check(dict(params, packing="lattice", n_particles=1))

    def run_case(self, case_dir: Path, params: dict[str, Any], *, np: int = 1,
                 timeout: float | None = None, progress: bool = True,
                 backend: str = "openfoam", **_: Any) -> None:
        Scene.run_case(self, case_dir, params, np=np, timeout=timeout, progress=progress,
                       backend=backend)

    def collect(self, case_dir: Path, params: dict[str, Any], *,
                backend: str = "openfoam") -> tuple[dict[str, Any], dict[str, Any]]:
        """Δp(t) [Pa] = ρ_f (p_bottom - p_top) - ρ_f g H (gas head removed), end positions."""
        t, dp = pressure_trace(case_dir, params)
        arrays: dict[str, Any] = {"t": t, "dp": dp}
        result: dict[str, Any] = {"simulated_s": float(t[-1]) if len(t) else 0.0}
        try:
            from dpmval.foam.readers import read_case_cloud

            xyz = read_case_cloud(case_dir, fields=())["xyz"]
            arrays["xyz_end"] = xyz
            result["n_particles_end"] = int(len(xyz))
        except Exception as exc:  # noqa: BLE001 - the trace is what matters
            log.warning("ergun: no end cloud in %s (%s)", case_dir, exc)
        try:  # the solved flux through the columns (wall columns against the core)
            arrays.update(end_fields(case_dir, params))
        except Exception as exc:  # noqa: BLE001
            log.warning("ergun: no end gas fields in %s (%s)", case_dir, exc)
        try:  # the particles' vertical momentum per step: the inertia term of the balance
            from dpmval.foam.logs import read_solver_log

            lg = read_solver_log(case_dir / "log.DPMFoam")
            if "momentum_z" in lg:
                arrays["t_log"] = lg["time"].to_numpy(float)
                arrays["pz"] = lg["momentum_z"].to_numpy(float)
            if "execution_s" in lg and len(lg):
                # solver CPU seconds and steps: a cost measure the machine's load spares
                result["solver_cpu_s"] = float(lg["execution_s"].dropna().iloc[-1])
                result["steps"] = int(len(lg))
        except Exception as exc:  # noqa: BLE001
            log.warning("ergun: no momentum in the log of %s (%s)", case_dir, exc)
        return result, arrays


class ErgunSettleScene(ErgunPointScene):
    """The pre-settle: the full model with the gas off (``coupled=false``, no inlet flow;
    the resting gas still damps through the drag) from the refdem packing, until the
    particles are at rest in DPMFoam's own contact model and geometry."""

    name = "ergun-settle"
    result_version = "1"

    def collect(self, case_dir: Path, params: dict[str, Any], *,
                backend: str = "openfoam") -> tuple[dict[str, Any], dict[str, Any]]:
        from dpmval.foam.logs import read_solver_log
        from dpmval.foam.readers import read_case_cloud

        cloud = read_case_cloud(case_dir, fields=("U",))
        logf = read_solver_log(case_dir / "log.DPMFoam")
        t = logf["time"].to_numpy(float)
        ke = logf["ke_linear"].to_numpy(float)
        mass = params["n_particles"] * em.sphere_volume(params["particle_diameter"]) \
            * params["particle_density"]
        v = np.asarray(cloud["U"], float)
        result = {"simulated_s": float(t[-1]), "ke_max_J": float(ke.max()),
                  "ke_end_J": float(ke[-1]), "ke_end_over_max": float(ke[-1] / ke.max()),
                  "v_rms_end_m_s": float(math.sqrt(2 * ke[-1] / mass)),
                  "v_max_end_m_s": float(np.linalg.norm(v, axis=1).max()),
                  "n_particles_end": int(len(v))}
        return result, {"xyz_end": np.asarray(cloud["xyz"], float), "t": t, "ke": ke}


FIXED_OVERLAP_TOLERANCE = 0.1  # of d, for a fixed bed (no contact forces)


def check_dpm_packing(positions: np.ndarray, params: dict[str, Any],
                      overlap_tolerance: float = 0.02) -> None:
    """Centres inside the box (a radius off the walls, floor and top, less the overlap
    tolerance; anywhere up to the frontAndBack symmetry planes) and no two particles
    overlapping by more than ``overlap_tolerance`` d (2 %: a bed settled in DPMFoam at
    E = 1e7 keeps contact overlaps up to ~1 % d)."""
    from scipy.spatial import cKDTree

    d = params["particle_diameter"]
    r = d / 2 - overlap_tolerance * d
    lo = np.array([-params["depth"] / 2, -params["width"] / 2 + r, r])
    hi = np.array([params["depth"] / 2, params["width"] / 2 - r, params["height"] - r])
    outside = np.flatnonzero(np.any((positions < lo) | (positions > hi), axis=1))
    if outside.size:
        i = int(outside[0])
        raise ParameterError("positions_file", params["positions_file"],
                             f"centres within {lo} .. {hi} m; {outside.size} are not, e.g. "
                             f"particle {i} at {positions[i].tolist()}")
    pairs = cKDTree(positions).query_pairs(d * (1 - overlap_tolerance), output_type="ndarray")
    if len(pairs):
        raise ParameterError("positions_file", params["positions_file"],
                             f"non-overlapping particles (centre distance >= "
                             f"{1 - overlap_tolerance:g} d); {len(pairs)} pairs overlap")


def end_fields(case_dir: Path, params: dict[str, Any]) -> dict[str, np.ndarray]:
    """The last written time's ``alpha.air`` and vertical ``U.air`` per cell, indexed
    [iz, iy, ix] (blockMesh's order for the one hex block: depth fastest, then width,
    then height), float32. Serial cases only: a decomposed case's cells would need its
    cellProcAddressing, and the fixed bed runs on one rank."""
    from dpmval.foam.readers import read_vol_field

    if any(case_dir.glob("processor[0-9]*")):
        raise ValueError("a decomposed case")
    times = sorted((float(p.name), p) for p in case_dir.iterdir()
                   if p.is_dir() and _is_time(p.name) and float(p.name) > 0)
    if not times:
        raise FileNotFoundError(f"{case_dir}: no written time")
    folder = times[-1][1]
    shape = (params["cells_height"], params["cells_width"], params["cells_depth"])
    u = np.asarray(read_vol_field(folder / "U.air").internal, float).reshape(*shape, 3)
    out = {"uz_cells": u[..., 2].astype(np.float32)}
    if (folder / "alpha.air").is_file():
        a = np.asarray(read_vol_field(folder / "alpha.air").internal, float)
        out["alpha_cells"] = a.reshape(shape).astype(np.float32)
    return out


def _is_time(name: str) -> bool:
    try:
        float(name)
        return True
    except ValueError:
        return False


def pressure_trace(case_dir: Path, params: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    from dpmval.foam.readers import read_postprocessing

    def table(name: str):
        files = sorted((case_dir / "postProcessing" / name).glob("*/surfaceFieldValue.dat"),
                       key=lambda p: float(p.parent.name))
        frames = [read_postprocessing(f) for f in files]
        import pandas as pd

        frame = pd.concat(frames).drop_duplicates(subset=frames[0].columns[0], keep="last")
        return frame.iloc[:, 0].to_numpy(float), frame.iloc[:, 1].to_numpy(float)

    tb, pb = table("pressureDrop")
    tt, pt = table("pressureTop")
    n = min(len(tb), len(tt))
    rho = params["gas_density"]
    dp = rho * (pb[:n] - pt[:n]) - em.gas_head(rho, params["height"], params["gravity"])
    return tb[:n], dp


# --------------------------------------------------------------------------- profiles


@dataclass(frozen=True)
class ErgunProfile:
    bed: dict[str, Any]                 # bed-scene overrides shared by every point
    u_over_umf: tuple[float, ...]       # the sweep, in multiples of umf
    fixed_end_time: float               # simulated time of a fixed-bed point [s]
    fixed_min_start: float              # start-up (gas filling the bed) dropped [s]
    full_end_time: float                # ... of a full-model point [s]
    full_min_start: float               # start-up dropped before the window (full) [s]
    proof_u_over_umf: float             # the fixed-vs-full comparison point
    proof_end_time: float
    proof_min_start: float
    settle_time: float = 0.05           # DPMFoam pre-settle, gas off [s]
    settle_v_rms: float = 0.01          # the pre-settled bed must end below this [m/s]
    umf: float = UMF_PAPER
    fixed_below: float = 0.9            # auto: keep the fixed bed if its Δp < this x weight
    settle: dict[str, Any] = field(default_factory=dict)   # refdem settle_packing options
    # fixed-bed re-runs of the sub-0.6 Umf points from the same settled bed on coarser
    # meshes (cells_depth, cells_width, cells_height): the mesh-voidage effect alone
    mesh_sensitivity: tuple[tuple[int, int, int], ...] = ()
    # full-model sweep points: MSER after full_min_start, or (False) the whole rest; a
    # slugging bed's Δp is cyclic and MSER then picks a phase of the cycle
    full_mser: bool = False
    np: int = 1
    note: str = ""
    packing_box: str = "symmetry"       # packing_for's box: symmetry planes or six walls
    dpm_settle: bool = True             # DPMFoam pre-settle (needed only if the bed moves)
    mode: str = "auto"                  # default mode of every point (run_auto)
    proof: bool = True                  # run the fixed-vs-full comparison
    # the velocities (x umf) of the mesh study; None: every fixed point below 0.6 umf
    mesh_u_over_umf: tuple[float, ...] | None = None


_NARROW = dict(width=0.02, depth=0.015, height=0.12, cells_width=4, cells_depth=2,
               cells_height=24, n_particles=600, interpolation="cell",
               youngs_modulus=1e7, wall_youngs_modulus=1e7, collision_resolution_steps=10,
               write_interval=1.0, pressure_probes=True, field_average=False)

# the paper's bed (BedScene's defaults: 24750 particles, 2 x 30 x 90 cells, cellPoint)
_PAPER_BED = dict(write_interval=1.0, pressure_probes=True, field_average=False)
# a random pour: a loose random start (solid fraction 0.25, ~360 mm tall) falls under a
# drag with a 0.1 s time constant (terminal speed 1 m/s: on the floor within ~0.5 s);
# with the paper's mu = 0.1 between walls 6 d apart it settles to a solid fraction of
# 0.600 over the bed (150.8 mm for 24750 particles; docs/ergun.md), where the stock
# jittered-lattice start gives 0.64
_RANDOM_POUR = dict(start="random", start_fraction=0.25, compaction_drag_tau=0.1,
                    compaction_time=0.7)

PROFILES: dict[str, ErgunProfile] = {
    # what the test suite runs (<~3 min idle): 2 fixed points, the proof, 1 fluidized point
    "test": ErgunProfile(
        bed=_NARROW, u_over_umf=(0.2, 0.5, 1.5), fixed_end_time=0.01, fixed_min_start=0.002,
        full_end_time=0.5, full_min_start=0.15, proof_u_over_umf=0.4,
        proof_end_time=0.04, proof_min_start=0.01, settle_time=0.04, settle_v_rms=0.02,
        mesh_sensitivity=((1, 2, 12), (1, 1, 6)),
        note="narrow shallow bed (W = 20 mm = 8 d, 4 x 2 x 24 cells as the paper's 2-3 d "
             "mesh, 600 particles), E = 1e7, interpolation=cell"),
    # make validate: the paper's own bed below Umf, fixed (nothing moves: no DPMFoam
    # pre-settle, no full-model point; above Umf comes from the long paper-bed runs)
    "quick": ErgunProfile(
        # the paper's gas step 2e-5 s: the fixed bed's steady Δp depends on it (measured
        # at 0.5 Umf: 580.8 Pa at 1e-4 s, 588.5 at 5e-5 s, 597.2 at 2e-5; docs/ergun.md);
        # 200 steps: the gas fills the bed with a ~0.5 ms time constant, Δp moves < 0.05 %
        # after 3 ms
        bed=_PAPER_BED, u_over_umf=(0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.8),
        fixed_end_time=0.004, fixed_min_start=0.002, full_end_time=0.5, full_min_start=0.15,
        proof_u_over_umf=0.4, proof_end_time=0.04, proof_min_start=0.01,
        settle=_RANDOM_POUR, packing_box="walls", dpm_settle=False, mode="fixed",
        proof=False, mesh_sensitivity=((1, 15, 45), (2, 45, 135)),
        mesh_u_over_umf=(0.2, 0.5),
        note="the paper's bed (24750 particles, 150 x 15 x 450 mm, 2 x 30 x 90 cells, "
             "cellPoint), a random pour (refdem, mu = 0.1) between the six walls, "
             "fixed bed"),
    # the paper's bed and sweep (0.125 .. 2.5 m/s); hours: meant for a cluster
    "paper": ErgunProfile(
        bed=dict(write_interval=1.0, pressure_probes=True, field_average=False),
        u_over_umf=tuple(round(0.1 * k, 2) for k in range(1, 21)),
        fixed_end_time=0.05, fixed_min_start=0.01, full_end_time=5.0, full_min_start=1.0,
        proof_u_over_umf=0.4, proof_end_time=0.5, proof_min_start=0.1, settle_time=0.3,
        settle_v_rms=0.01, np=2, settle=_RANDOM_POUR, packing_box="walls",
        mesh_sensitivity=((1, 15, 45), (2, 45, 135), (3, 50, 150)),
        note="the paper's bed: 24750 particles, 150 mm x 15 mm x 450 mm, E = 1e8, "
             "cellPoint, the quick profile's random pour, pre-settled in DPMFoam"),
}


# --------------------------------------------------------------------------- packing


PACKING_BOXES = ("symmetry", "walls")


def packing_for(bed: dict[str, Any], settle: dict[str, Any] | None = None,
                cache_root: Path | None = None, box: str = "symmetry"
                ) -> tuple[Path, dict[str, Any]]:
    """A refdem packing (``dpmval.refdem.packing.settle_packing``) for the bed, cached by
    its inputs; returns a positions text file and the settle record (``phi``, ``cpu_s``,
    ``wall_s``, ``key``, ``cached``; :func:`dpmval.refdem.packing.cached_settle_packing`).
    ``settle`` overrides settle_packing's options (``start``, ``mu``, ...).

    ``box``: ``walls`` settles between the bed's own six walls (front and back as the
    experiment's glass plates): the packing for a fixed bed, where DPMFoam moves nothing.
    ``symmetry`` matches DPMFoam's geometry for a bed that will move: the frontAndBack
    patches are ``symmetry``, on which DPMFoam has no wall contact, so its particles rest
    with centres anywhere up to those planes. refdem then settles them in a box one
    radius deeper on each side, and the centres are clipped onto the planes (by at most
    the wall overlap, ~1e-6 m); :func:`dpm_settled_packing` lets DPMFoam itself bring
    that to rest."""
    from dpmval.cache import default_cache_dir
    from dpmval.refdem.packing import cached_settle_packing, packing_key

    if box not in PACKING_BOXES:
        raise ParameterError("packing_box", box, " or ".join(PACKING_BOXES))
    p = BedScene().spec.resolve(bed)
    d = p["particle_diameter"]
    r = d / 2
    grow = r if box == "symmetry" else 0.0
    lo = (-p["depth"] / 2 - grow, -p["width"] / 2, 0.0)
    hi = (p["depth"] / 2 + grow, p["width"] / 2, p["height"])
    settle_inputs = {**dict(n=p["n_particles"], d=d, rho=p["particle_density"], box_min=lo,
                            box_max=hi, E=p["youngs_modulus"], nu=p["poisson_ratio"],
                            mu=p["friction"], wall_E=p["wall_youngs_modulus"],
                            wall_mu=p["wall_friction"], g=p["gravity"]), **(settle or {})}
    # the packing key covers the inputs and the reference DEM's source; "clip" the step below
    digest = packing_key({**settle_inputs, "clip": "symmetry-planes-v1"})[:20]
    root = (cache_root or default_cache_dir()) / "packings"
    path = root / f"ergun-{digest}.txt"
    if not path.is_file():
        log.info("ergun: settling %d particles with refdem (cached afterwards)",
                 p["n_particles"])
    x, rec = cached_settle_packing(cache_dir=cache_root, **settle_inputs)
    if not path.is_file():
        eps = 1e-9  # inward, so the text round trip stays inside
        x = np.clip(x, np.array([-p["depth"] / 2, -p["width"] / 2 + r, r]) + eps,
                    np.array([p["depth"] / 2, p["width"] / 2 - r, p["height"] - r]) - eps)
        root.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".tmp")
        np.savetxt(tmp, x, fmt="%.9e")
        tmp.replace(path)
    info = {k: rec.get(k) for k in ("key", "cached", "cpu_s", "wall_s", "phi", "height_m")}
    return path, {**info, "box": box, "settle": {k: v for k, v in (settle or {}).items()}}


@dataclass
class SettleInfo:
    positions_file: str
    refdem_file: str
    simulated_s: float
    ke_max_J: float
    ke_end_J: float
    v_rms_end_m_s: float
    v_max_end_m_s: float
    at_rest: bool
    v_rms_tol_m_s: float
    wall_s: float
    cached: bool
    key: str

    def as_dict(self) -> dict:
        from dataclasses import asdict

        return asdict(self)


def dpm_settled_packing(bed: dict[str, Any], refdem_file: Path, settle_time: float,
                        runs: Path, *, v_rms_tol: float = 0.01, force: bool = False,
                        timeout: float | None = None, cache_root: Path | None = None,
                        executor: Any = None) -> SettleInfo:
    """Bring the refdem packing to rest in DPMFoam itself (gas off), so that every point,
    fixed and full, starts from a bed that the full model holds still. Cached through
    :func:`dpmval.execution.execute` by the case's content hash (run by ``executor``, by
    default in this thread); the end positions go to ``packings/ergun-dpm-<key>.txt``."""
    from dpmval.cache import default_cache_dir
    from dpmval.execution import run_case

    scene = ErgunSettleScene()
    params = scene.resolve(dict(bed, packing="file", positions_file=str(refdem_file),
                                inlet_velocity=0.0, coupled=False, fixed_bed=False,
                                end_time=settle_time, write_interval=settle_time))
    res = run_case(executor, scene, params, runs / f"settle-t{settle_time:g}",
                   np=params["np"], force=force, timeout=timeout)
    x = np.asarray(res["arrays"]["xyz_end"], float)
    root = (cache_root or default_cache_dir()) / "packings"
    path = root / f"ergun-dpm-{res['key'][:20]}.txt"
    if not path.is_file():
        root.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".tmp")
        np.savetxt(tmp, x, fmt="%.12e")
        tmp.replace(path)
    v = float(res["v_rms_end_m_s"])
    return SettleInfo(positions_file=str(path), refdem_file=str(refdem_file),
                      simulated_s=float(res["simulated_s"]), ke_max_J=float(res["ke_max_J"]),
                      ke_end_J=float(res["ke_end_J"]), v_rms_end_m_s=v,
                      v_max_end_m_s=float(res["v_max_end_m_s"]), at_rest=v < v_rms_tol,
                      v_rms_tol_m_s=v_rms_tol, wall_s=float(res["wall_s"]),
                      cached=bool(res.get("cached")), key=str(res["key"]))


# --------------------------------------------------------------------------- the sweep


@dataclass
class PointResult:
    u: float
    u_over_umf: float
    mode: str
    dp: float
    dp_std: float
    dp_sem: float
    window: em.SteadyMean
    wall_s: float
    simulated_s: float
    cached: bool
    case_dir: str
    dp_inertia: float = float("nan")   # ΔP_z / (A T) over the window (full model)
    cpu_per_step_s: float = float("nan")  # solver CPU per time step (from its log)
    cpu_s: float = float("nan")           # solver CPU of the run (from its log)
    flow: em.FlowSplit | None = None      # wall columns against the core (fixed bed)

    @property
    def dp_corrected(self) -> float:
        """Window mean less the particles' momentum change over it: the gas-carried
        weight (drag) the mean would converge to in a longer window."""
        return self.dp - self.dp_inertia if isfinite(self.dp_inertia) else self.dp


@dataclass
class SweepSetup:
    profile: ErgunProfile
    bed: dict[str, Any]            # resolved common bed parameters (packing=file)
    settle: SettleInfo | None      # the DPMFoam pre-settle every point starts from (if any)
    packed: em.PackedBed           # geometric (sphere caps) voidage of the settled bed
    cells: em.CellVoidage          # DPMFoam's own alpha of the settled bed
    area: float
    dp_weight: float               # Eq. 40 for this bed, no buoyancy (DPMFoam)
    dp_weight_buoyant: float       # Eq. 40 with (rho_p - rho_f)
    umf_ergun: float               # Eq. 41 = Eq. 40 at the geometric voidage
    umf_ergun_alpha: float         # ... at the mean cell alpha
    packing: dict[str, Any] = field(default_factory=dict)  # the refdem packing's record

    @property
    def positions_file(self) -> str:
        """The positions every point starts from (pre-settled, or refdem's)."""
        return self.bed["positions_file"]

    def _args(self) -> tuple[float, float, float]:
        b = self.bed
        return b["particle_diameter"], b["gas_viscosity"], b["gas_density"]

    def ergun(self, u: float | np.ndarray) -> float | np.ndarray:
        """Eq. 41 at the bulk geometric voidage of the settled packing."""
        return em.ergun_dp(u, self.packed.voidage, self.packed.height, *self._args())

    def ergun_alpha_mean(self, u: float | np.ndarray) -> float | np.ndarray:
        """Eq. 41 at DPMFoam's mean cell alpha over the bulk layers."""
        return em.ergun_dp(u, self.cells.alpha_mean, self.cells.height_mean, *self._args())

    def ergun_alpha_layers(self, u: float) -> float:
        """DPMFoam's drag law summed layer by layer at each cell layer's mean alpha."""
        return em.ergun_layers_dp(u, self.cells.alpha_layers, self.cells.dz, *self._args())


def bed_box(bed: dict[str, Any]) -> tuple[tuple[float, ...], tuple[float, ...]]:
    return ((-bed["depth"] / 2, -bed["width"] / 2, 0.0),
            (bed["depth"] / 2, bed["width"] / 2, bed["height"]))


def setup_sweep(profile: ErgunProfile, runs: Path, *, force: bool = False,
                timeout: float | None = None, cache_root: Path | None = None,
                executor: Any = None, positions: Path | None = None) -> SweepSetup:
    """refdem packing (here; or ``positions``, a positions text file, instead) ->
    DPMFoam pre-settle (gas off, by ``executor``; profiles that move the bed) ->
    voidages, bed weight, Umf."""
    if positions is not None:
        if not Path(positions).is_file():
            raise ParameterError("positions", str(positions), "an existing positions file")
        refdem, rec = Path(positions), {"source": str(positions)}
    else:
        refdem, rec = packing_for(profile.bed, profile.settle, cache_root,
                                  profile.packing_box)
    bed0 = dict(profile.bed, np=profile.np)
    st = None
    positions = refdem
    if profile.dpm_settle:
        st = dpm_settled_packing(bed0, refdem, profile.settle_time, runs,
                                 v_rms_tol=profile.settle_v_rms, force=force,
                                 timeout=timeout, cache_root=cache_root, executor=executor)
        positions = Path(st.positions_file)
    bed = BedScene().spec.resolve(dict(bed0, packing="file", positions_file=str(positions)))
    x = np.loadtxt(positions)
    area = bed["width"] * bed["depth"]
    d = bed["particle_diameter"]
    packed = em.packed_bed(x, d, area)
    rec = {**rec, **em.packing_summary(x, d, area, bed["bed_height"])}
    cells = (bed["cells_depth"], bed["cells_width"], bed["cells_height"])
    alpha = em.cell_alpha(x, d, *bed_box(bed), cells)
    cv = em.cell_voidage(alpha, bed["height"] / bed["cells_height"], packed.solids_per_area,
                         packed.slab_low, packed.slab_high)
    args = (bed["particle_density"], bed["gas_density"], bed["gravity"])
    w = em.bed_weight_dp(packed.height, packed.voidage, *args, buoyancy=False)
    wb = em.bed_weight_dp(packed.height, packed.voidage, *args, buoyancy=True)
    umf_kw = dict(d=d, mu=bed["gas_viscosity"], rho_f=bed["gas_density"],
                  rho_p=bed["particle_density"], g=bed["gravity"], buoyancy=False)
    return SweepSetup(profile, bed, st, packed, cv, area, w, wb,
                      em.umf_ergun(packed.voidage, **umf_kw),
                      em.umf_ergun(cv.alpha_mean, **umf_kw), rec)


def run_point(setup: SweepSetup, u: float, mode: str, runs: Path, *,
              end_time: float | None = None, min_start: float | None = None,
              force: bool = False, progress: bool = False, timeout: float | None = None,
              bed: dict[str, Any] | None = None, tag: str = "", executor: Any = None
              ) -> PointResult:
    """One velocity in one mode (``fixed`` or ``full``), from the pre-settled bed; run by
    ``executor`` (default: in this thread)."""
    from dpmval.execution import run_case

    prof = setup.profile
    fixed = mode == "fixed"
    end = end_time if end_time is not None else (
        prof.fixed_end_time if fixed else prof.full_end_time)
    start = min_start if min_start is not None else (
        prof.fixed_min_start if fixed else prof.full_min_start)
    scene = ErgunPointScene()
    params = scene.resolve(dict(setup.bed, **(bed or {}), inlet_velocity=u, fixed_bed=fixed,
                                end_time=end, write_interval=end))
    case = runs / f"{mode}{tag}-u{u:.4f}-t{end:g}"
    res = run_case(executor, scene, params, case, np=params["np"], force=force,
                   progress=progress, timeout=timeout)
    arr = res["arrays"]
    # MSER for the fixed bed and the proof's monotone start-up; not for a slugging bed
    sm = em.steady_mean(arr["t"], arr["dp"], min_start=start,
                        mser=fixed or min_start is not None or prof.full_mser)
    flow = None
    if "uz_cells" in arr:
        cells = (params["cells_depth"], params["cells_width"], params["cells_height"])
        cv = setup.cells if cells == (setup.bed["cells_depth"], setup.bed["cells_width"],
                                      setup.bed["cells_height"]) else mesh_voidage(setup,
                                                                                   cells)
        alpha = arr.get("alpha_cells")
        if alpha is None:  # DPMFoam's alpha of particles that do not move: from positions
            alpha = em.cell_alpha(np.loadtxt(setup.positions_file),
                                  params["particle_diameter"], *bed_box(params), cells)
        if cells[1] >= 3:  # a wall column on each side and a core between them
            flow = em.flow_split(alpha, arr["uz_cells"], cv.layers_low, cv.layers_high, u)
    inertia = float("nan")
    if not fixed and "pz" in arr and len(arr["pz"]) > 1:
        pz = np.interp([sm.start, sm.end], arr["t_log"], arr["pz"])
        inertia = float((pz[1] - pz[0]) / (setup.area * (sm.end - sm.start)))
    return PointResult(u=u, u_over_umf=u / prof.umf, mode=mode, dp=sm.mean, dp_std=sm.std,
                       dp_sem=sm.sem, window=sm, wall_s=float(res["wall_s"]),
                       simulated_s=float(res.get("simulated_s", end)),
                       cached=bool(res.get("cached")), case_dir=str(case),
                       dp_inertia=inertia,
                       cpu_per_step_s=float(res["solver_cpu_s"]) / res["steps"]
                       if res.get("steps") else float("nan"),
                       cpu_s=float(res.get("solver_cpu_s", float("nan"))), flow=flow)


def mesh_voidage(setup: SweepSetup, cells: tuple[int, int, int]) -> em.CellVoidage:
    """DPMFoam's cell alpha of the sweep's packing on another (nx, ny, nz) mesh."""
    b = setup.bed
    d = b["particle_diameter"]
    alpha = em.cell_alpha(np.loadtxt(setup.positions_file), d, *bed_box(b), cells)
    return em.cell_voidage(alpha, b["height"] / cells[2], setup.packed.solids_per_area,
                           setup.packed.slab_low, setup.packed.slab_high)


def mesh_sensitivity(setup: SweepSetup, us: list[float], runs: Path, *, jobs: int = 1,
                     **kw: Any) -> list[dict[str, Any]]:
    """The fixed bed at ``us`` on each of the profile's coarser meshes, same packing:
    Δp against Eq. 41 at the geometric voidage (mesh-independent) and at that mesh's own
    cell alpha, with the cell size in diameters and the particles per bulk cell.
    ``jobs`` points run at once (all of them on a cluster)."""
    from concurrent.futures import ThreadPoolExecutor

    b = setup.bed
    d = b["particle_diameter"]
    args = (d, b["gas_viscosity"], b["gas_density"])
    meshes = [(b["cells_depth"], b["cells_width"], b["cells_height"]),
              *setup.profile.mesh_sensitivity]

    def point(cells: tuple[int, int, int], u: float) -> PointResult:
        nx, ny, nz = cells
        return run_point(setup, u, "fixed", runs, tag=f"-mesh{nx}x{ny}x{nz}",
                         bed=dict(cells_depth=nx, cells_width=ny, cells_height=nz), **kw)

    with ThreadPoolExecutor(max_workers=max(1, jobs)) as pool:
        futs = {(cells, u): pool.submit(point, cells, u) for cells in meshes for u in us}
    rows = []
    for cells in meshes:
        nx, ny, nz = cells
        dz = b["height"] / nz
        cv = mesh_voidage(setup, cells)
        vcell = b["depth"] / nx * b["width"] / ny * dz
        for u in us:
            p = futs[(cells, u)].result()
            erg = float(setup.ergun(u))
            erg_a = float(em.ergun_dp(u, cv.alpha_mean, cv.height_mean, *args))
            erg_l = em.ergun_layers_dp(u, cv.alpha_layers, dz, *args)
            rows.append({"cells": f"{nx}x{ny}x{nz}", "dx_over_d": b["depth"] / nx / d,
                         "dy_over_d": b["width"] / ny / d, "dz_over_d": dz / d,
                         "particles_per_bulk_cell": (1 - cv.alpha_mean) * vcell
                         / em.sphere_volume(d),
                         "alpha_mean": cv.alpha_mean, "alpha_cell_std": cv.alpha_cell_std,
                         "u_m_s": u, "dp_Pa": p.dp, "dp_ergun_Pa": erg,
                         "dp_ergun_alpha_mean_Pa": erg_a, "dp_ergun_alpha_layers_Pa": erg_l,
                         "dev_ergun": p.dp / erg - 1, "dev_ergun_alpha_mean": p.dp / erg_a - 1,
                         "dev_ergun_alpha_layers": p.dp / erg_l - 1, "wall_s": p.wall_s,
                         **flow_columns(p.flow)})
    return rows


def flow_columns(flow: em.FlowSplit | None) -> dict[str, float]:
    """The wall-column split as flat table columns (NaN without the end fields)."""
    keys = ("wall", "core", "wall_over_core", "layer_mean", "alpha_wall", "alpha_core")
    if flow is None:
        return {f"u_s_{k}" if not k.startswith("alpha") else k: float("nan") for k in keys}
    return {f"u_s_{k}" if not k.startswith("alpha") else k: getattr(flow, k) for k in keys}


def run_auto(setup: SweepSetup, u: float, runs: Path, mode: str = "auto", **kw: Any
             ) -> PointResult:
    """``fixed``/``full`` as asked; ``auto`` runs the (cheap) fixed bed first and keeps it
    when its drag Δp is below ``fixed_below`` x the bed weight (the full bed would then
    stay packed: drag < weight), else runs the full model."""
    if mode != "auto":
        return run_point(setup, u, mode, runs, **kw)
    fixed = run_point(setup, u, "fixed", runs, **kw)
    if fixed.dp < setup.profile.fixed_below * setup.dp_weight:
        return fixed
    return run_point(setup, u, "full", runs, **kw)


FLUCTUATION_FLUIDIZED = 0.05  # Δp std over the window, in bed weights


def regime(setup: SweepSetup, p: PointResult) -> str:
    """``packed`` (held, or a full-model bed whose Δp stays steady) or ``fluidized``: the
    full model's Δp fluctuates by more than 5 % of the bed weight (std over the window;
    a packed full bed: < 0.01 %, a slugging one: ~75 %)."""
    if p.mode == "fixed" or p.dp_std < FLUCTUATION_FLUIDIZED * setup.dp_weight:
        return "packed"
    return "fluidized"


def estimate_umf(setup: SweepSetup, points: list[PointResult]) -> dict[str, Any]:
    """Umf where the simulated packed curve (fit a U + b U^2) meets the plateau: the mean
    Δp of the fluidized points if any, else the bed weight."""
    fl = [p.dp for p in points if regime(setup, p) == "fluidized"]
    plateau = float(np.mean(fl)) if fl else setup.dp_weight
    packed = [regime(setup, p) == "packed" for p in points]
    umf_sim = em.umf_from_points([p.u for p in points], [p.dp for p in points], packed,
                                 plateau)
    return {"umf_simulated": umf_sim, "plateau_Pa": plateau,
            "plateau_source": "mean of fluidized points" if fl else "bed weight (Eq. 40)",
            "umf_ergun": setup.umf_ergun, "umf_ergun_alpha_mean": setup.umf_ergun_alpha,
            "umf_paper": UMF_PAPER}


def with_overrides(profile: ErgunProfile, **kw: Any) -> ErgunProfile:
    return replace(profile, **{k: v for k, v in kw.items() if v is not None})


def isfinite(x: float) -> bool:
    return x is not None and math.isfinite(x)


PROFILES["smoke"] = PROFILES["test"]
