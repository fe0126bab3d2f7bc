"""The Ergun sweep's pieces: its profiles, the bed every point starts from, one point.

:data:`PROFILES` (``test``/``smoke``, ``quick``, ``paper``: :mod:`dpmval.suites.ergun`
says what each is for); :func:`setup_sweep` the bed (the refdem packing, pre-settled in
DPMFoam with the gas off by :func:`dpm_settled_packing` where the profile moves the bed,
its voidages, weight and Umf); :func:`run_point` / :func:`run_auto` one velocity in one
mode through an executor; :func:`mesh_sensitivity` the fixed bed on other meshes.
:mod:`dpmval.suites.ergun` runs the sweep from these and writes its outputs.
"""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from dpmval import ast_guard
from dpmval.cache import default_cache_dir
from dpmval.errors import ParameterError
from dpmval.execution import run_case
from dpmval.metrics import ergun as em
from dpmval.scenes.bed.scene import UMF_PAPER, BedScene
from dpmval.scenes.ergun.scene import ErgunPointScene, ErgunSettleScene, packing_for

ast_guard.install()  # this module runs cases in threads, and they parse (see ast_guard)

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
    rec: dict[str, Any]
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
