"""The bed scene run on the reference CFD-DEM: ``dpmval bed --backend refdem``.

The execution layer's adapter between the bed scene's parameters and rendered case
(:mod:`dpmval.scenes.bed`) and the reference CFD-DEM (:mod:`dpmval.refdem.cfd`, which
knows no scene). Importing it registers :func:`run_bed_case` as the bed's ``refdem``
backend (:mod:`dpmval.scenes.bed.backends`).

The system is built from the same inputs DPMFoam reads: the positions of the rendered
``constant/kinematicCloudPositions`` (9 digits), the parameters that render the
dictionaries (floats render exactly, by ``repr``), the models kinematicCloudProperties
selects (fixed bed: no contact and no gravity force, rho0 = fixed_bed_density; cell or
cellPoint interpolation; the rebound patches' e and mu). It leaves the store a DPMFoam
run leaves, so every metric, figure, live page and report section reads it unchanged:
``reduced/series.csv`` and ``reduced/snap/<t>.npz`` at every write time through the bed's
own reducer (:meth:`dpmval.scenes.bed.reduce.BedReducer.store`), ``reduced/coupling.csv``
(the momentum budget from its UTrans, UCoeff, alpha), and the probes
``postProcessing/pressureDrop|pressureTop/<start>/surfaceFieldValue.dat`` every step in
surfaceFieldValue's format. Its restart is ``refdem/state.npz`` (the exact state, written
at every write time): ``--resume`` continues from it, and ``dpmval bed-state save``
commits it (``restart-refdem.tar.xz``) so that a fresh clone's ``--resume`` does too.
"""

from __future__ import annotations

import logging
import math
import time
from pathlib import Path
from typing import Any, cast

import numpy as np

from dpmval.errors import SolverError, SolverTimeout
from dpmval.foam.readers import read_case_cloud
from dpmval.physics import alpha_from_restitution
from dpmval.refdem.cfd.foamio import read_gas
from dpmval.refdem.cfd.gas import GasSolver, GasState
from dpmval.refdem.cfd.mesh import BoxMesh
from dpmval.refdem.cfd.system import CfdDem, CloudOptions, Particles
from dpmval.refdem.contact import pair_material, wall_material
from dpmval.refdem.sources import module_sources, sources_digest
from dpmval.scenes.bed.backends import BedBackend, register
from dpmval.scenes.bed.budget import budget_of
from dpmval.scenes.bed.collect import stop_reason
from dpmval.scenes.bed.reduce import BedReducer, PollHook, time_name
from dpmval.scenes.bed.scene import inlet_velocity, read_positions_text
from dpmval.scenes.bed.state import REFDEM_DIR, REFDEM_FILE

log = logging.getLogger(__name__)

STATE_DIR, STATE_FILE = REFDEM_DIR, REFDEM_FILE  # one name, the bed state's (it saves it)
PROBES = (("pressureDrop", "bottom"), ("pressureTop", "top"))
LOG_EVERY_S = 60.0


def result_digest() -> str:
    """SHA-256 of the code a refdem bed result is computed with: this adapter and,
    through its imports, the CFD-DEM, the contact model, the bed's reducer."""
    return sources_digest(module_sources(__name__))


def mesh_of(params: dict[str, Any]) -> BoxMesh:
    """blockMeshDict.j2's box: x the depth, y the width (both centred), z the height."""
    return BoxMesh((-params["depth"] / 2, -params["width"] / 2, 0.0),
                   (params["depth"] / 2, params["width"] / 2, params["height"]),
                   (params["cells_depth"], params["cells_width"], params["cells_height"]))


def options(params: dict[str, Any]) -> CloudOptions:
    """kinematicCloudProperties.j2's model selection and patch interaction."""
    fixed = params["fixed_bed"]
    fb = params["front_back_friction"]
    fb = params["wall_friction"] if fb is None else fb
    mu = params["wall_friction"]
    return CloudOptions(drag=params["drag"], gravity=params["gravity"] > 0 and not fixed,
                        collisions=params["collisions"] and not fixed,
                        coupled=params["coupled"],
                        cellpoint=params["interpolation"] == "cellPoint",
                        patch_e=(params["wall_restitution"],) * 6,
                        patch_mu=(fb, fb, mu, mu, mu, mu))


def materials(params: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """pairSpringSliderDashpot and wallSpringSliderDashpot as the case renders them."""
    pa = params["alpha"] if params["alpha"] is not None else \
        alpha_from_restitution(params["restitution"])
    wa = params["wall_alpha"] if params["wall_alpha"] is not None else \
        alpha_from_restitution(params["wall_restitution"])
    crs = float(params["collision_resolution_steps"])
    pair = pair_material(params["youngs_modulus"], params["poisson_ratio"], pa, 1.5,
                         params["friction"], 0.0, crs)
    wall = wall_material(params["youngs_modulus"], params["poisson_ratio"],
                         params["wall_youngs_modulus"], params["wall_poisson_ratio"], wa, 1.5,
                         params["wall_friction"], 0.0, crs)
    return np.array(pair), np.array(wall)


def build(case_dir: Path | str, params: dict[str, Any]) -> CfdDem:
    """The CFD-DEM of a rendered bed case at t = 0."""
    mesh = mesh_of(params)
    x = read_positions_text(Path(case_dir) / "constant" / "kinematicCloudPositions")
    n = len(x)
    rho_p = params["fixed_bed_density"] if params["fixed_bed"] else params["particle_density"]
    particles = Particles(x=x.copy(), v=np.zeros((n, 3)), L=np.zeros((n, 3)),
                          d=np.full(n, params["particle_diameter"]), rho=np.full(n, rho_p))
    gas = GasSolver(mesh, dt=params["dt"], nu=params["gas_viscosity"] / params["gas_density"],
                    rho=params["gas_density"], g=(0.0, 0.0, -params["gravity"]),
                    inlet_velocity=inlet_velocity(params))
    pair, wall = materials(params)
    return CfdDem(mesh, gas, particles, pair, wall, options(params))


def build_at(case_dir: Path | str, params: dict[str, Any], time_s: float) -> CfdDem:
    """The CFD-DEM of a DPMFoam bed case at one of its written times: a bubbling state of
    DPMFoam's continued on refdem (``bench refdem-bed`` times both codes from it).

    It takes what the case's binary write holds to the bit: every particle's position
    (the cloud's cartesian ``positions``), velocity, angular momentum and diameter (in
    DPMFoam's order, serial or decomposed: :func:`~dpmval.foam.readers.read_case_cloud`),
    and the gas's U, p, phi, alpha with U's boundary values, the fixedFluxPressure
    gradients the next momentum predictor reads, and the old time (the step after a
    restart has one: GeometricField::oldTime reads it as the current). The gas must be
    in a serial time folder (``reconstructPar -time``). What it does not take: DPMFoam's
    contact histories (``collisionRecords*``), so the tangential springs of the contacts
    open at that time restart from zero, and the Verlet list is built afresh (a list is a
    superset of the contacts: it changes no force). With ``collisions`` off the
    continuation is DPMFoam's own restart (tests/test_refdem_cfd.py)."""
    case = Path(case_dir)
    folder = _time_folder(case, time_s)
    mesh = mesh_of(params)
    cloud = read_case_cloud(case, time_s, fields=("U", "d", "angularMomentum"))
    n = len(cloud["d"])
    rho_p = params["fixed_bed_density"] if params["fixed_bed"] else params["particle_density"]
    particles = Particles(x=np.ascontiguousarray(cloud["xyz"], float),
                          v=np.ascontiguousarray(cloud["U"], float),
                          L=np.ascontiguousarray(cloud["angularMomentum"], float),
                          d=np.ascontiguousarray(cloud["d"], float), rho=np.full(n, rho_p))
    gas = GasSolver(mesh, dt=params["dt"], nu=params["gas_viscosity"] / params["gas_density"],
                    rho=params["gas_density"], g=(0.0, 0.0, -params["gravity"]),
                    inlet_velocity=inlet_velocity(params))
    fields = read_gas(case, folder.name, mesh)
    st = gas.initial_state()
    state = GasState(U=fields["U"], Ub=st.Ub, p=fields["p"],
                     pgrad={s: fields["pgrad"].get(s, st.pgrad[s]) for s in st.pgrad},
                     phi=fields["phi"], alpha=fields["alpha"], steps=1)
    gas.update_u_boundaries(state)   # the symmetry planes' values (the file has none)
    state.Ub.update(fields["Ub"])    # and the written ones as written
    pair, wall = materials(params)
    system = CfdDem(mesh, gas, particles, pair, wall, options(params), state=state)
    system.t = float(folder.name)
    system.steps = int(round(system.t / params["dt"]))  # past the injection step
    return system


def _time_folder(case: Path, time_s: float) -> Path:
    """The serial time folder of ``time_s`` holding the gas (a refusal names what is
    missing: a decomposed case's time must be reconstructed first)."""
    for folder in case.iterdir():
        try:
            t = float(folder.name)
        except ValueError:
            continue
        if abs(t - time_s) <= 1e-9 * max(1.0, abs(time_s)) and (folder / "U.air").is_file():
            return folder
    raise FileNotFoundError(f"{case}: no serial time folder {time_s:g} with U.air "
                            "(reconstructPar -time it first)")


def cloud_of(system: CfdDem) -> dict[str, np.ndarray]:
    """The snapshot the reducer takes (what read_case_cloud gives for a DPMFoam time)."""
    p = system.p
    return {"xyz": p.x.copy(), "U": p.v.copy(), "d": p.d.copy(),
            "angularMomentum": p.L.copy(), "f": p.f.copy()}


class Probes:
    """surfaceFieldValue's areaAverage(p) tables of the bottom and top patches, one file
    per start time (as DPMFoam writes them after a restart)."""

    def __init__(self, case: Path, start: float, areas: tuple[float, float]):
        self.files = []
        for (name, patch), area in zip(PROBES, areas, strict=True):
            folder = case / "postProcessing" / name / time_name(start)
            folder.mkdir(parents=True, exist_ok=True)
            path = folder / "surfaceFieldValue.dat"
            with open(path, "w", encoding="utf-8") as fh:
                fh.write(f"# Region type : patch {patch}\n# Faces         : 0\n"
                         f"# Area          : {area:.8e}\n# Scale factor  : 1.00000000e+00\n"
                         "# Time          \tareaAverage(p)\n")
            self.files.append(path)
        self.rows: list[tuple[float, float, float]] = []

    def add(self, t: float, bottom: float, top: float) -> None:
        self.rows.append((t, bottom, top))

    def flush(self) -> None:
        for k, path in enumerate(self.files):
            with open(path, "a", encoding="utf-8") as fh:
                fh.writelines(f"{time_name(r[0]):<16}\t{r[1 + k]:.8e}\n" for r in self.rows)
        self.rows.clear()


def save_state(system: CfdDem, case: Path) -> None:
    folder = case / STATE_DIR
    folder.mkdir(parents=True, exist_ok=True)
    tmp = folder / f".{STATE_FILE}.tmp.npz"
    np.savez(tmp, **cast("dict[str, Any]", system.arrays()))
    tmp.replace(folder / STATE_FILE)


def load_state(system: CfdDem, case: Path) -> bool:
    path = case / STATE_DIR / STATE_FILE
    if not path.is_file():
        return False
    with np.load(path) as z:
        system.restore({k: z[k] for k in z.files})
    return True


def run_bed_case(case_dir: Path | str, params: dict[str, Any], *, resume: bool = False,
                 on_poll: PollHook | None = None, timeout: float | None = None,
                 progress: bool = True) -> None:
    """Run the rendered case to ``end_time`` (from its saved state with ``resume``)."""
    case = Path(case_dir)
    system = build(case, params)
    reducer = BedReducer(case, params, delete_raw=False)
    if resume and load_state(system, case):
        # a kill can cut a reduced CSV's last row: cut it before anything is appended
        reducer.repair()
        log.info("refdem bed: resuming %s at t = %g s", case, system.t)
    a = system.mesh.area
    n_faces = system.mesh.cells[0] * system.mesh.cells[1]
    probes = Probes(case, system.t, (a[2] * n_faces, a[2] * n_faces))
    dt = params["dt"]
    n_end = int(round(params["end_time"] / dt))
    every = max(1, int(round(params["write_interval"] / dt)))
    # the stop rule is checked where DPMFoam's segments end (scene.segment_end)
    check = every * max(1, round(params["segment_time"] / params["write_interval"]))
    start = time.monotonic()
    last_log = start
    rho = params["gas_density"]
    try:
        while system.steps < n_end and not (system.steps % check == 0
                                            and stop_reason(case, params, system.t)):
            system.step()
            st = system.state
            probes.add(system.t, float(system.gas.p_boundary(st, (2, 0)).mean()),
                       float(system.gas.p_boundary(st, (2, 1)).mean()))
            if system.steps % every == 0 or system.steps == n_end:
                probes.flush()
                fz = float(system.p.f[:, 2].sum())
                budget = budget_of(system.t, system.utrans, system.ucoeff, st.alpha.ravel(),
                                   system.mesh.shape, system.mesh.volume, dt, rho, fz) \
                    if params["coupled"] else None
                reducer.store(system.t, cloud_of(system), budget)
                save_state(system, case)
                if on_poll is not None:
                    on_poll(1, system.steps == n_end)
            now = time.monotonic()
            if timeout is not None and now - start > timeout:
                raise SolverTimeout("refdem", case, f"timed out after {timeout:g} s")
            if progress and now - last_log > LOG_EVERY_S:
                last_log = now
                log.info("refdem bed: t = %.6g s of %g (%.3g s wall per step, %d sub-cycles)",
                         system.t, params["end_time"], (now - start) / max(system.steps, 1),
                         system.last_nsub)
            if not math.isfinite(float(st.p.flat[0])):
                raise SolverError("refdem", case, f"non-finite pressure at t = {system.t:g}")
    finally:
        probes.flush()


register("refdem", BedBackend(run=run_bed_case, digest=result_digest))
