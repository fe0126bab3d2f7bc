"""One point of the Ergun sweep (paper Sect. 4.2.5, Fig. 12) and the packing it starts from.

A point is one DPMFoam run of the bed scene (``case_templates/bed``) in one of two modes:

- ``fixed``: particles held in place (``fixed_bed=true``: no collisions, no gravity force
  on the particles, rho0 = 1e12 kg/m^3). Only the gas solve and the drag run. This is
  exact for a packed bed because, in OpenFOAM v1912, ``ErgunWenYuDragForce::calcCoupled``
  returns Sp = (mass/rho) * f(alpha, Re) = V_p f(alpha, Re): the particle volume, not its
  mass; and ``KinematicParcel::calcVelocity`` sets the gas source dUTrans = -m dU_cp with
  dU_cp = (Sp (Uc - U)/m) dt / (1 + Sp dt/m), i.e. -Sp (Uc - U) dt / (1 + dt/tau_p): mass
  only enters through dt/tau_p (3e-5 for glass here, 3e-14 at 1e12 kg/m^3).
- ``full``: the complete model (gravity, pair and wall collisions, drag).

:class:`ErgunPointScene` collects the point's Δp trace (and the end positions, gas
fields and the particles' momentum per step); :class:`ErgunSettleScene` is the
pre-settle, the full model with the gas off. :func:`packing_for` is the refdem packing
(cached by content hash) both start from. The sweep over velocities - profiles, the
DPMFoam pre-settle, auto mode, the checks and what they found - is
:mod:`dpmval.suites.ergun`.
"""

from __future__ import annotations

import logging
import math
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from scipy.spatial import cKDTree

from dpmval.cache import default_cache_dir
from dpmval.errors import ParameterError
from dpmval.foam.logs import read_solver_log
from dpmval.foam.readers import read_case_cloud, read_postprocessing, read_vol_field
from dpmval.metrics import ergun as em
from dpmval.refdem.packing_store import cached_settle_packing, packing_key
from dpmval.scenes.base import Scene
from dpmval.scenes.bed.scene import BedScene, initial_positions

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
    def table(name: str):
        files = sorted((case_dir / "postProcessing" / name).glob("*/surfaceFieldValue.dat"),
                       key=lambda p: float(p.parent.name))
        frames = [read_postprocessing(f) for f in files]
        frame = pd.concat(frames).drop_duplicates(subset=frames[0].columns[0], keep="last")
        return frame.iloc[:, 0].to_numpy(float), frame.iloc[:, 1].to_numpy(float)

    tb, pb = table("pressureDrop")
    tt, pt = table("pressureTop")
    n = min(len(tb), len(tt))
    rho = params["gas_density"]
    dp = rho * (pb[:n] - pt[:n]) - em.gas_head(rho, params["height"], params["gravity"])
    return tb[:n], dp


PACKING_BOXES = ("symmetry", "walls")


def settle_call(bed: dict[str, Any], settle: dict[str, Any] | None = None,
                box: str = "symmetry") -> dict[str, Any]:
    """The keyword arguments of the refdem settle for the bed (its packing's key is
    theirs): the bed's particles, materials and box (see :func:`packing_for` for
    ``box``), with ``settle``'s options over them."""
    if box not in PACKING_BOXES:
        raise ParameterError("packing_box", box, " or ".join(PACKING_BOXES))
    p = BedScene().spec.resolve(bed)
    grow = p["particle_diameter"] / 2 if box == "symmetry" else 0.0
    lo = (-p["depth"] / 2 - grow, -p["width"] / 2, 0.0)
    hi = (p["depth"] / 2 + grow, p["width"] / 2, p["height"])
    return {**dict(n=p["n_particles"], d=p["particle_diameter"], rho=p["particle_density"],
                   box_min=lo, box_max=hi, E=p["youngs_modulus"], nu=p["poisson_ratio"],
                   mu=p["friction"], wall_E=p["wall_youngs_modulus"],
                   wall_mu=p["wall_friction"], g=p["gravity"]), **(settle or {})}


def packing_for(bed: dict[str, Any], settle: dict[str, Any] | None = None,
                cache_root: Path | None = None, box: str = "symmetry"
                ) -> tuple[Path, dict[str, Any]]:
    """A refdem packing (``dpmval.refdem.packing.settle_packing``) for the bed, cached by
    its inputs; returns a positions text file and the settle record (``phi``, ``cpu_s``,
    ``wall_s``, ``key``, ``cached``; :func:`dpmval.refdem.packing_store.cached_settle_packing`).
    ``settle`` overrides settle_packing's options (``start``, ``mu``, ...).

    ``box``: ``walls`` settles between the bed's own six walls (front and back as the
    experiment's glass plates): the packing for a fixed bed, where DPMFoam moves nothing.
    ``symmetry`` matches DPMFoam's geometry for a bed that will move: the frontAndBack
    patches are ``symmetry``, on which DPMFoam has no wall contact, so its particles rest
    with centres anywhere up to those planes. refdem then settles them in a box one
    radius deeper on each side, and the centres are clipped onto the planes (by at most
    the wall overlap, ~1e-6 m); :func:`dpmval.suites.ergun.dpm_settled_packing` lets DPMFoam
    itself bring that to rest."""
    p = BedScene().spec.resolve(bed)
    r = p["particle_diameter"] / 2
    settle_inputs = settle_call(bed, settle, box)
    # the packing key covers the inputs and the reference DEM's source; "clip" the step below
    digest = packing_key({**settle_inputs, "clip": "symmetry-planes-v1"})[:20]
    root = (cache_root or default_cache_dir()) / "packings"
    path = root / f"ergun-{digest}.txt"
    x, rec = cached_settle_packing(cache_dir=cache_root, **settle_inputs)
    log.info("ergun: packing of %d particles %s", p["n_particles"],
             f"from the {rec.get('source', 'local')} cache" if rec.get("cached")
             else f"settled by refdem in {rec.get('wall_s', math.nan):.0f} s (cached now)")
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
