"""The Ergun sweep (paper Sect. 4.2.5, Fig. 12): steady pressure drop of a bed against the
superficial gas velocity, from a packed bed to a fluidized one.

:func:`run_ergun` writes ``DIR/ergun.csv`` (one row per velocity; Eq. 41 at the geometric
voidage and at DPMFoam's cell alpha, the bed weight, deviations), ``DIR/ergun.png``
(Fig. 12 analogue), ``DIR/fixed_vs_full.csv`` (the fixed-bed proof, wall and solver-CPU
costs), ``DIR/mesh_sensitivity.csv`` (the fixed bed on other meshes, same packing, with
the superficial velocity of the wall columns against the core), ``DIR/fluidized.csv`` (Δp
against the bed weight over a window of each ``fluidized`` bed run, with its SEM and the
momentum-change correction) and ``DIR/ergun.json`` (the packing, the pre-settle if any,
both voidages, Umf, checks). ``dpmval ergun`` exits 1 (check failed) when a check misses
its tolerance; the files are written anyway.

Profiles: ``quick`` (``make validate``) is the paper's own bed below Umf: 24 750 particles,
2 x 30 x 90 cells, ``cellPoint``, a random pour settled by refdem between the six walls
to the paper's solid fraction (0.60 over 150 mm), fixed-bed points 0.1-0.8 Umf and a
mesh study; its fluidized half comes from the bed runs
(:mod:`dpmval.scenes.ergun_fluidized`). ``test``/``smoke`` is a narrow proxy bed that
runs every mode in ~3 minutes (the test suite's). ``paper`` is the paper's whole sweep on
its bed (a cluster). docs/ergun.md has the measured numbers.

The bed: a refdem packing (:func:`dpmval.scenes.ergun.packing_for`), then (profiles whose
points move the bed) brought to rest by DPMFoam itself with the gas off
(:func:`dpm_settled_packing`, cached by content hash); every point, fixed or full
(:mod:`dpmval.scenes.ergun` has the two modes), starts from those positions, and the
voidages are measured on them.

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

import csv
import json
import logging
import math
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from dpmval import paper
from dpmval.cache import default_cache_dir
from dpmval.errors import ParameterError
from dpmval.executors import run_case
from dpmval.metrics import ergun as em
from dpmval.plotting import pyplot
from dpmval.scenes.bed import UMF_PAPER, BedScene
from dpmval.scenes.ergun import ErgunPointScene, ErgunSettleScene, packing_for
from dpmval.scenes.ergun_fluidized import windows as fluidized_windows

log = logging.getLogger(__name__)

CSV_COLUMNS = ("u_m_s", "u_over_umf", "dp_Pa", "dp_std_Pa", "dp_ergun_Pa",
               "dp_bed_weight_Pa", "voidage", "regime", "wall_s",
               # extra columns after the documented ones
               "mode", "dp_sem_Pa", "window_start_s", "window_end_s", "window_n",
               "simulated_s", "bed_height_m", "cached",
               # Eq. 41 with DPMFoam's own cell alpha (mean of the bulk layers; layer sum)
               "alpha_mean", "dp_ergun_alpha_mean_Pa", "dp_ergun_alpha_layers_Pa",
               "dev_ergun", "dev_ergun_alpha_mean", "dev_ergun_alpha_layers", "dev_weight",
               # window mean less the particles' momentum change over the window
               "dp_inertia_corrected_Pa", "dev_weight_inertia_corrected",
               # solver CPU seconds of the run: the cost on an idle core
               "solver_cpu_s",
               # the solved superficial velocity alpha U_z: wall columns against the core
               "u_s_wall", "u_s_core", "u_s_wall_over_core", "u_s_layer_mean",
               "alpha_wall", "alpha_core")
# the checks' bounds and ranges (in multiples of the nominal umf): dpmval/paper/tolerances.csv
TOL_ERGUN = paper.tolerance("ergun_pct") / 100
TOL_WEIGHT = paper.tolerance("bed_weight_pct") / 100
ERGUN_BELOW = paper.tolerance("ergun_below_umf")
WEIGHT_ABOVE = paper.tolerance("bed_weight_above_umf")
TOL_PROOF = 0.02  # the fixed-bed mode against the full model


# ---------------------------------------------------------------- profiles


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
PROFILES["smoke"] = PROFILES["test"]


# ---------------------------------------------------------------- the DPMFoam pre-settle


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
        return asdict(self)


def dpm_settled_packing(bed: dict[str, Any], refdem_file: Path, settle_time: float,
                        runs: Path, *, v_rms_tol: float = 0.01, force: bool = False,
                        timeout: float | None = None, cache_root: Path | None = None,
                        executor: Any = None) -> SettleInfo:
    """Bring the refdem packing to rest in DPMFoam itself (gas off), so that every point,
    fixed and full, starts from a bed that the full model holds still. Cached in the result
    cache by the case's content hash (run by ``executor``, by default in this thread);
    the end positions go to ``packings/ergun-dpm-<key>.txt``."""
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


# ---------------------------------------------------------------- one point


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


def isfinite(x: float) -> bool:
    return x is not None and math.isfinite(x)



# ---------------------------------------------------------------- the sweep and its outputs


def run_ergun(profile: str, *, velocities=None, mode: str | None = None, out: Path,
              runs: Path | None = None, force: bool = False, timeout: float | None = None,
              proof: bool = True, jobs: int | None = None, executor=None,
              fluidized: list[Path] | None = None, window=None,
              positions: Path | None = None) -> dict:
    """The refdem packing, its DPMFoam pre-settle, then every velocity (and the proof)
    from the settled bed, ``jobs`` points at a time (default 2; all at once on a cluster)
    through ``executor`` (default: in this process); writes the files, returns the
    summary."""
    t0 = time.monotonic()
    prof = PROFILES[profile]
    mode = mode or prof.mode
    proof = proof and prof.proof
    # the fluidized runs are read before anything runs: a wrong path fails at once
    fl_windows = fluidized_windows(fluidized or [], *(window or (None, None)))
    out.mkdir(parents=True, exist_ok=True)
    runs = runs or out / "runs"
    setup = setup_sweep(prof, runs, force=force, timeout=timeout, executor=executor,
                        positions=positions)
    log.info("ergun: bed: voidage %.4f (geometric), %.4f (mean cell alpha); packing %s",
             setup.packed.voidage, setup.cells.alpha_mean, setup.packing)
    us = list(velocities) if velocities else [round(f * prof.umf, 6) for f in prof.u_over_umf]
    remote = executor is not None and executor.name != "local"
    # a cluster queues what it cannot run yet: every point (and the proof's two) at once
    jobs = jobs or (len(us) + 2 if remote else 2)
    kw = dict(force=force, timeout=timeout, executor=executor)
    u_proof = round(prof.proof_u_over_umf * prof.umf, 6)

    def point(u: float):
        log.info("ergun: u = %.4f m/s (%.2f umf), %s", u, u / prof.umf, mode)
        return run_auto(setup, u, runs, mode, **kw)

    def proof_full():
        return run_point(setup, u_proof, "full", runs, end_time=prof.proof_end_time,
                         min_start=prof.proof_min_start, **kw)

    # longest first, so two workers finish together: full-model points, then the rest
    with ThreadPoolExecutor(max_workers=max(1, jobs)) as pool:
        order = sorted(range(len(us)), key=lambda k: -us[k])
        futs = {k: pool.submit(point, us[k]) for k in order}
        proof_fut = pool.submit(proof_full) if proof else None
        proof_fixed = (pool.submit(run_point, setup, u_proof, "fixed", runs, **kw)
                       if proof else None)
        points = [futs[k].result() for k in range(len(us))]
        proof_row = None
        if proof:
            fixed, full = proof_fixed.result(), proof_fut.result()
            proof_row = {"u_m_s": u_proof, "u_over_umf": u_proof / prof.umf,
                         "dp_fixed_Pa": fixed.dp, "dp_fixed_std_Pa": fixed.dp_std,
                         "dp_full_Pa": full.dp, "dp_full_std_Pa": full.dp_std,
                         "dp_full_sem_Pa": full.dp_sem,
                         "rel_diff": fixed.dp / full.dp - 1,
                         "full_window_s": f"{full.window.start:g}-{full.window.end:g}",
                         "wall_fixed_s": fixed.wall_s, "wall_full_s": full.wall_s,
                         "simulated_fixed_s": fixed.simulated_s,
                         "simulated_full_s": full.simulated_s,
                         "wall_per_sim_s_fixed": fixed.wall_s / fixed.simulated_s,
                         "wall_per_sim_s_full": full.wall_s / full.simulated_s,
                         "cost_ratio_full_over_fixed":
                             (full.wall_s / full.simulated_s)
                             / (fixed.wall_s / fixed.simulated_s),
                         "cpu_per_step_fixed_s": fixed.cpu_per_step_s,
                         "cpu_per_step_full_s": full.cpu_per_step_s,
                         "cpu_ratio_full_over_fixed":
                             full.cpu_per_step_s / fixed.cpu_per_step_s,
                         "cached": fixed.cached or full.cached}
    u_sens = ([round(f * prof.umf, 6) for f in prof.mesh_u_over_umf]
              if prof.mesh_u_over_umf is not None else
              [p.u for p in points if p.mode == "fixed" and p.u < ERGUN_BELOW * prof.umf])
    n_mesh = len(u_sens) * (1 + len(prof.mesh_sensitivity))
    mesh_rows = (mesh_sensitivity(setup, u_sens, runs, jobs=n_mesh if remote else jobs,
                                  **kw)
                 if prof.mesh_sensitivity and u_sens else [])
    if mesh_rows:
        write_csv(out / "mesh_sensitivity.csv", mesh_rows, tuple(mesh_rows[0]))
    umf = estimate_umf(setup, points)
    rows = [_row(setup, p) for p in points]
    write_csv(out / "ergun.csv", rows, CSV_COLUMNS)
    fl_rows = [w.row() for w in fl_windows]
    if fl_rows:
        write_csv(out / "fluidized.csv", fl_rows, tuple(fl_rows[0]))
    if proof_row:
        write_csv(out / "fixed_vs_full.csv", [proof_row], tuple(proof_row))
    checks = make_checks(setup, rows, proof_row, fl_rows)
    figure(out / "ergun.png", setup, rows, umf, fl_rows)
    summary = {
        "profile": profile, "note": prof.note, "umf_nominal": prof.umf,
        "packing": setup.packed.as_dict(), "cell_voidage": setup.cells.as_dict(),
        "settle": setup.settle.as_dict() if setup.settle else None,
        "packing_record": setup.packing, "fluidized": fl_rows,
        "voidage_definition": {
            "check": "geometric: gas fraction of the settled bed's bulk slab (exact sphere "
                     "caps over the W x D cross-section), Eq. 41's epsilon; Eq. 40 uses "
                     "1 - epsilon with h = N Vp / (A (1 - eps))",
            "alpha_mean": "DPMFoam's alpha.air (each particle's volume in its centre's "
                          "cell) averaged over the cell layers inside the same slab; "
                          "height N Vp / (A (1 - alpha))",
            "alpha_layers": "DPMFoam's drag law (Ergun below alpha 0.8) summed over the "
                            "cell layers at each layer's mean alpha, the same superficial "
                            "velocity through every layer (no channelling)"},
        "dp_bed_weight_Pa": setup.dp_weight, "dp_bed_weight_buoyant_Pa":
            setup.dp_weight_buoyant, "gas_head_removed_Pa":
            setup.bed["gas_density"] * setup.bed["gravity"] * setup.bed["height"],
        "umf": umf, "proof": proof_row, "checks": checks, "mesh_sensitivity": mesh_rows,
        "window_method": points[0].window.method if points else "",
        "bed": {k: v for k, v in setup.bed.items() if k != "positions_file"},
        "positions_file": setup.bed["positions_file"],
        "sweep_wall_s": time.monotonic() - t0, "jobs": jobs,
        "solver_cpu_s": {"points": float(np.nansum([p.cpu_s for p in points])),
                         "longest_point": float(np.nanmax([p.cpu_s for p in points]))
                         if points else float("nan"),
                         "note": "solver CPU seconds from the logs (cached points keep "
                                 "theirs): the wall time on idle cores, less start-up"},
    }
    (out / "ergun.json").write_text(json.dumps(summary, indent=2, default=str) + "\n")
    return summary


def _row(setup, p) -> dict:
    erg, erg_a, erg_l = (float(setup.ergun(p.u)), float(setup.ergun_alpha_mean(p.u)),
                         float(setup.ergun_alpha_layers(p.u)))
    return {"u_m_s": p.u, "u_over_umf": p.u_over_umf, "dp_Pa": p.dp, "dp_std_Pa": p.dp_std,
            "dp_ergun_Pa": erg, "dp_bed_weight_Pa": setup.dp_weight,
            "voidage": setup.packed.voidage, "regime": regime(setup, p), "wall_s": p.wall_s,
            "mode": p.mode, "dp_sem_Pa": p.dp_sem, "window_start_s": p.window.start,
            "window_end_s": p.window.end, "window_n": p.window.n,
            "simulated_s": p.simulated_s, "bed_height_m": setup.packed.height,
            "cached": p.cached, "alpha_mean": setup.cells.alpha_mean,
            "dp_ergun_alpha_mean_Pa": erg_a, "dp_ergun_alpha_layers_Pa": erg_l,
            "dev_ergun": p.dp / erg - 1, "dev_ergun_alpha_mean": p.dp / erg_a - 1,
            "dev_ergun_alpha_layers": p.dp / erg_l - 1,
            "dev_weight": p.dp / setup.dp_weight - 1,
            "dp_inertia_corrected_Pa": p.dp_corrected,
            "dev_weight_inertia_corrected": p.dp_corrected / setup.dp_weight - 1,
            "solver_cpu_s": p.cpu_s, **flow_columns(p.flow)}


def write_csv(path: Path, rows: list[dict], columns: tuple[str, ...]) -> None:
    """``rows`` in ``columns`` order (other keys dropped), floats to 6 significant figures."""
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(columns))
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()
                        if k in columns})


def make_checks(setup, rows: list[dict], proof_row: dict | None,
                fluidized: list[dict] | None = None) -> list[dict]:
    """Issue 6: Δp within 5 % of Eq. 41 (geometric voidage of the settled bed) below
    0.6 Umf, within 3 % of the bed weight above 1.2 Umf (the sweep's points and the bed
    runs' fluidized windows; a start-up window is reported, not checked), fixed bed
    within 2 % of the full model; and the pre-settled bed at rest. Umf is the nominal
    (paper) one."""
    umf = setup.profile.umf
    st = setup.settle
    checks = [] if st is None else [
        {"name": "pre-settled bed at rest", "value": st.v_rms_end_m_s,
         "tolerance": st.v_rms_tol_m_s, "ok": st.at_rest,
         "detail": f"rms particle speed {st.v_rms_end_m_s:.3g} m/s after "
                   f"{st.simulated_s:g} s of DPMFoam with the gas off (peak kinetic "
                   f"energy {st.ke_max_J:.3g} J, end {st.ke_end_J:.3g} J; tol "
                   f"{st.v_rms_tol_m_s:g} m/s)"}]
    for r in rows:
        if r["u_m_s"] < ERGUN_BELOW * umf:
            e = r["dev_ergun"]
            checks.append({"name": f"Ergun at u = {r['u_m_s']:.4g} m/s", "value": e,
                           "tolerance": TOL_ERGUN, "ok": abs(e) <= TOL_ERGUN,
                           "detail": f"dp {r['dp_Pa']:.2f} Pa vs Ergun "
                                     f"{r['dp_ergun_Pa']:.2f} Pa at the geometric voidage "
                                     f"{r['voidage']:.4f} ({e:+.1%}, tol {TOL_ERGUN:.0%}); "
                                     f"at the mean cell alpha {r['alpha_mean']:.4f}: "
                                     f"{r['dp_ergun_alpha_mean_Pa']:.2f} Pa "
                                     f"({r['dev_ergun_alpha_mean']:+.1%}); layer by layer: "
                                     f"{r['dp_ergun_alpha_layers_Pa']:.2f} Pa "
                                     f"({r['dev_ergun_alpha_layers']:+.1%})"})
        elif r["u_m_s"] > WEIGHT_ABOVE * umf:
            e = r["dev_weight"]
            checks.append({"name": f"bed weight at u = {r['u_m_s']:.4g} m/s", "value": e,
                           "tolerance": TOL_WEIGHT, "ok": abs(e) <= TOL_WEIGHT,
                           "detail": f"dp {r['dp_Pa']:.1f} +- {r['dp_sem_Pa']:.1f} (sem) Pa "
                                     f"over {r['window_start_s']:.3g}-{r['window_end_s']:.3g}"
                                     f" s vs weight {r['dp_bed_weight_Pa']:.1f} Pa ({e:+.1%}"
                                     f", tol {TOL_WEIGHT:.0%}); less the particles' momentum "
                                     f"change: {r['dp_inertia_corrected_Pa']:.1f} Pa "
                                     f"({r['dev_weight_inertia_corrected']:+.1%})"})
    for w in fluidized or []:
        if w["startup"] or w["u_over_umf"] <= WEIGHT_ABOVE:
            continue
        e = w["dp_over_weight"] - 1
        checks.append({"name": f"bed weight, bed run {w['case']}", "value": e,
                       "tolerance": TOL_WEIGHT, "ok": abs(e) <= TOL_WEIGHT,
                       "detail": f"dp {w['dp_mean']:.1f} +- {w['dp_sem']:.1f} (sem) Pa over "
                                 f"{w['start']:.3g}-{w['end']:.3g} s vs weight "
                                 f"{w['weight']:.1f} Pa ({e:+.1%}, tol {TOL_WEIGHT:.0%}); "
                                 f"less the particles' momentum change: "
                                 f"{w['dp_corrected']:.1f} Pa"})
    if proof_row:
        e = proof_row["rel_diff"]
        checks.append({"name": f"fixed vs full at u = {proof_row['u_m_s']:.4g} m/s",
                       "value": e, "tolerance": TOL_PROOF, "ok": abs(e) <= TOL_PROOF,
                       "detail": f"fixed {proof_row['dp_fixed_Pa']:.2f} Pa "
                                 f"({proof_row['wall_per_sim_s_fixed']:.0f} s wall per "
                                 f"simulated s) vs full {proof_row['dp_full_Pa']:.2f} +- "
                                 f"{proof_row['dp_full_sem_Pa']:.2f} Pa "
                                 f"({proof_row['wall_per_sim_s_full']:.0f} s wall per "
                                 f"simulated s; solver CPU per step "
                                 f"{proof_row['cpu_ratio_full_over_fixed']:.2g} x the fixed"
                                 f" bed's), {e:+.2%}"})
    return checks


def figure(path: Path, setup, rows: list[dict], umf: dict,
           fluidized: list[dict] | None = None) -> None:
    """The Fig. 12 analogue: Δp against U, Eq. 41 three ways, the bed weight, Umf."""
    plt = pyplot()

    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    u_max = max([r["u_m_s"] for r in rows] + [2.0 * setup.profile.umf])
    u = np.linspace(0, u_max * 1.05, 200)
    ax.plot(u, setup.ergun(u), "k-", lw=1.2,
            label=f"Ergun Eq. 41 (ε = {setup.packed.voidage:.3f} geometric)")
    ax.plot(u, setup.ergun_alpha_mean(u), "k--", lw=0.9,
            label=f"Ergun Eq. 41 (mean cell α = {setup.cells.alpha_mean:.3f})")
    ax.plot(u, [setup.ergun_alpha_layers(v) for v in u], "k:", lw=0.9,
            label="DPMFoam drag law, cell layer by layer")
    ax.axhline(setup.dp_weight, color="tab:red", ls="--", lw=1.2, label="bed weight Eq. 40")
    for mode, mk, col in (("fixed", "o", "tab:blue"), ("full", "s", "tab:orange")):
        sel = [r for r in rows if r["mode"] == mode]
        if sel:
            # error bar: the standard error of the window mean (batch means); the
            # samples' std (a slugging bed: ~80 % of the weight) is in the CSV
            ax.errorbar([r["u_m_s"] for r in sel], [r["dp_Pa"] for r in sel],
                        yerr=[r["dp_sem_Pa"] for r in sel], fmt=mk, color=col, capsize=3,
                        label=f"DPMFoam, {mode} {'bed' if mode == 'fixed' else 'model'} "
                              "(± SEM)")
    for startup, mk in ((False, "D"), (True, "d")):
        sel = [r for r in fluidized or [] if bool(r["startup"]) == startup]
        if sel:  # the bed runs' windows, against the bed weight of their own inventory
            ax.errorbar([r["u_m_s"] for r in sel], [r["dp_mean"] for r in sel],
                        yerr=[r["dp_sem"] for r in sel], fmt=mk, color="tab:green",
                        mfc="none" if startup else "tab:green", capsize=3,
                        label="bed run window (± SEM)" + (", start-up" if startup else ""))
    for key, ls, lab in (("umf_simulated", ":", "Umf simulated"),
                         ("umf_ergun", "-.", "Umf Ergun = weight"),
                         ("umf_paper", "--", "Umf paper (1.25 m/s)")):
        v = umf.get(key)
        if v is not None and math.isfinite(v):
            ax.axvline(v, color="gray", ls=ls, lw=1, label=f"{lab}: {v:.3g} m/s")
    ax.set_xlabel("superficial gas velocity U [m/s]")
    ax.set_ylabel("pressure drop Δp [Pa]")
    ax.set_ylim(0, max([1.5 * setup.dp_weight]
                       + [1.15 * (r["dp_mean"] + r["dp_sem"]) for r in fluidized or []]))
    ax.set_xlim(0, u_max * 1.05)
    ax.set_title("Pressure drop through the bed (cf. paper Fig. 12)")
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
