"""One DPMFoam v1912 time step of the bed: the cloud (:mod:`.cloud`), then the gas (:mod:`.gas`).

DPMFoam.C 80-140: ``kinematicCloud.evolve()`` with the gas of the previous step (its cell
and boundary velocities, its alpha), then alpha from the particles and the PIMPLE step
with the cloud's UTrans and UCoeff.
"""

from __future__ import annotations

import contextlib
import math
import time
from dataclasses import dataclass, field

import numba
import numpy as np

from dpmval.refdem.cfd import cloud, parcloud
from dpmval.refdem.cfd.cloud import theta_cells
from dpmval.refdem.cfd.gas import GasSolver, GasState
from dpmval.refdem.cfd.interp import PointInterpolation
from dpmval.refdem.cfd.mesh import BoxMesh
from dpmval.refdem.integrate import MAX_CO, SKIN_FRACTION

#: the wall patches' planes (normal into the box, offset) by (direction, side); the
#: frontAndBack symmetry planes have no wall model (PairCollision only sees wall patches)
WALL_SIDES = ((1, 0), (1, 1), (2, 0), (2, 1))


@dataclass
class CloudOptions:
    """The cloud's models as the case's kinematicCloudProperties selects them."""

    drag: bool = True            # ErgunWenYuDrag
    gravity: bool = True         # the gravity force (with buoyancy)
    collisions: bool = True      # pairCollision (else none: one sub-cycle, no contact)
    coupled: bool = True         # two-way coupling (UTrans, UCoeff)
    inject: bool = True          # the first step injects (manualInjection at t = 0)
    cellpoint: bool = True       # U.air interpolation: cellPoint (else cell)
    patch_e: tuple[float, ...] = (0.97,) * 6     # rebound e per (d, side), 2 d + side
    patch_mu: tuple[float, ...] = (0.09,) * 6    # rebound mu per (d, side)


@dataclass
class Particles:
    """The DEM state (refdem's arrays) plus each particle's cell."""

    x: np.ndarray
    v: np.ndarray
    L: np.ndarray
    d: np.ndarray
    rho: np.ndarray
    f: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    tq: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))

    def __post_init__(self) -> None:
        n = len(self.d)
        self.m = self.rho * (math.pi / 6.0 * (self.d * self.d * self.d))
        self.inertia = 0.1 * self.m * self.d * self.d
        if self.f.shape != (n, 3):
            self.f = np.zeros((n, 3))
        if self.tq.shape != (n, 3):
            self.tq = np.zeros((n, 3))

    @property
    def omega(self) -> np.ndarray:
        return self.L / self.inertia[:, None]


class CfdDem:
    """The bed on refdem: particles, gas, contact materials, one ``step`` at a time."""

    def __init__(self, mesh: BoxMesh, gas: GasSolver, particles: Particles,
                 pair: np.ndarray, wall: np.ndarray, options: CloudOptions,
                 state: GasState | None = None, threads: int | None = None,
                 serial: bool = False):
        """``threads``: numba's threads for the cloud (None: the cores this process may
        use, :func:`.parcloud.default_threads`); ``serial``: the single-threaded kernels
        of :mod:`.cloud` instead (the same results to the bit, :mod:`.parcloud`)."""
        self.mesh = mesh
        self.gas = gas
        self.p = particles
        self.pair = np.ascontiguousarray(pair, float)
        self.wall = np.ascontiguousarray(wall, float)
        self.opt = options
        self.points = PointInterpolation(mesh)
        self.state = state or gas.initial_state()
        n = len(particles.d)
        ijk = mesh.cell_of(particles.x)
        nx, ny, _ = mesh.cells
        self.cell = (ijk[:, 0] + nx * (ijk[:, 1] + ny * ijk[:, 2])).astype(np.int64)
        self.planes = np.array([_plane(mesh, s) for s in WALL_SIDES])
        self.hw = np.zeros((n, len(WALL_SIDES), 3))
        self.skin = SKIN_FRACTION * float(particles.d.max()) if n else 0.0
        self.nb_start = np.zeros(1, dtype=np.int64)
        self.nb_j = np.zeros(0, dtype=np.int64)
        self.nb_h = np.zeros((0, 3))
        self.nb_act = np.zeros(0, dtype=np.bool_)
        self.x_ref = particles.x.copy()
        self.t = 0.0
        self.steps = 0
        self.last_nsub = 0
        self.utrans = np.zeros((mesh.n_cells, 3))
        self.ucoeff = np.zeros(mesh.n_cells)
        self.timing = {"cloud_s": 0.0, "gas_s": 0.0}   # wall seconds spent in each
        self.serial = serial
        self.threads = 1 if serial else parcloud.set_threads(threads)
        self.bufc = np.zeros((n, parcloud.TRACK_SLOTS), dtype=np.int64)
        self.bufv = np.zeros((n, parcloud.TRACK_SLOTS, 4))
        self.nbuf = np.zeros(n, dtype=np.int64)

    def _face_u(self) -> np.ndarray:
        """The gas velocity on each wall plane's faces, (planes, b, a, 3)."""
        m = self.mesh
        nmax = max(m.shape)
        out = np.zeros((len(WALL_SIDES), nmax, nmax, 3))
        for p, s in enumerate(WALL_SIDES):
            layer = np.moveaxis(self.state.Ub[s], 0, -1)
            out[p, :layer.shape[0], :layer.shape[1]] = layer
        return out

    def step(self) -> None:
        """One time step: evolve the cloud, then the gas (DPMFoam.C 94-135)."""
        m, st, p, o = self.mesh, self.state, self.p, self.opt
        dt = self.gas.dt
        t0 = time.perf_counter()
        self.utrans[:] = 0.0
        self.ucoeff[:] = 0.0
        uc = np.ascontiguousarray(st.U.reshape(3, -1).T)
        up = self.points.point_values(st.U, st.Ub)
        alpha = np.ascontiguousarray(st.alpha.ravel())
        lo = np.asarray(m.lo, float)
        h = m.spacing
        dims = np.asarray(m.cells, dtype=np.int64)
        g = self.gas.g
        rhoc = self.gas.rho
        muc = rhoc * self.gas.nu
        pe = np.asarray(o.patch_e, float)
        pm = np.asarray(o.patch_mu, float)
        with contextlib.nullcontext() if self.serial else parcloud.LOCK:
            if not self.serial:
                numba.set_num_threads(self.threads)  # numba's setting is per calling thread
            work = () if self.serial else (self.bufc, self.bufv, self.nbuf)
            if o.inject and self.steps == 0:
                (cloud.track if self.serial else parcloud.track)(
                    p.x, p.v, self.cell, p.m, p.d, p.rho, dt, MAX_CO, m.length_scale, lo, h,
                    dims, uc, up, alpha, rhoc, muc, g, o.drag, o.gravity, o.coupled, pe, pm,
                    self.utrans, self.ucoeff, o.cellpoint, *work)
            (self.nb_start, self.nb_j, self.nb_h, self.nb_act,
             self.last_nsub) = (cloud.move_collide if self.serial else parcloud.move_collide)(
                dt, o.collisions, p.x, p.v, p.L, p.f, p.tq, self.cell, p.d, p.rho, p.m,
                p.inertia, self.pair, self.wall, self.planes, self._face_u(), self.hw,
                self.nb_start, self.nb_j, self.nb_h, self.nb_act, self.x_ref, self.skin,
                MAX_CO, m.length_scale, lo, h, dims, uc, up, alpha, rhoc, muc, g, o.drag,
                o.gravity, o.coupled, pe, pm, self.utrans, self.ucoeff, o.cellpoint, *work)
        theta = theta_cells(self.cell, p.d, m.n_cells).reshape(m.shape) / m.volume
        t1 = time.perf_counter()
        self.gas.advance(st, theta, self.utrans.T.reshape(3, *m.shape),
                         self.ucoeff.reshape(m.shape))
        self.timing["cloud_s"] += t1 - t0
        self.timing["gas_s"] += time.perf_counter() - t1
        self.steps += 1
        self.t += dt  # Time::operator++: value + deltaT


    # ------------------------------------------------------------------ restart
    def arrays(self) -> dict[str, np.ndarray]:
        """Everything the next step depends on, as named arrays (a restart is exact:
        contact histories, the Verlet list, the gas's old-time-free state)."""
        p, st = self.p, self.state
        out = {"x": p.x, "v": p.v, "L": p.L, "f": p.f, "tq": p.tq, "d": p.d, "rho": p.rho,
               "cell": self.cell, "hw": self.hw, "nb_start": self.nb_start,
               "nb_j": self.nb_j, "nb_h": self.nb_h, "nb_act": self.nb_act,
               "x_ref": self.x_ref, "steps": np.array(self.steps), "t": np.array(self.t),
               "gas_steps": np.array(st.steps), "U": st.U, "p": st.p, "alpha": st.alpha}
        for d in range(3):
            out[f"phi{d}"] = st.phi[d]
        for (d, side), v in st.Ub.items():
            out[f"Ub{d}{side}"] = v
        for (d, side), v in st.pgrad.items():
            out[f"pgrad{d}{side}"] = v
        return out

    def restore(self, a: dict[str, np.ndarray]) -> None:
        """The state :meth:`arrays` gave (same mesh and particle count)."""
        p, st = self.p, self.state
        if a["x"].shape != p.x.shape:
            raise ValueError(f"a state of {len(a['x'])} particles for {len(p.x)}")
        for name in ("x", "v", "L", "f", "tq"):
            getattr(p, name)[...] = a[name]
        self.cell = np.asarray(a["cell"], np.int64).copy()
        self.hw = np.asarray(a["hw"], float).copy()
        self.nb_start = np.asarray(a["nb_start"], np.int64).copy()
        self.nb_j = np.asarray(a["nb_j"], np.int64).copy()
        self.nb_h = np.asarray(a["nb_h"], float).copy()
        self.nb_act = np.asarray(a["nb_act"], np.bool_).copy()
        self.x_ref = np.asarray(a["x_ref"], float).copy()
        self.steps = int(a["steps"])
        self.t = float(a["t"])
        st.steps = int(a["gas_steps"])
        st.U = np.asarray(a["U"], float).copy()
        st.p = np.asarray(a["p"], float).copy()
        st.alpha = np.asarray(a["alpha"], float).copy()
        st.phi = [np.asarray(a[f"phi{d}"], float).copy() for d in range(3)]
        for d, side in list(st.Ub):
            st.Ub[(d, side)] = np.asarray(a[f"Ub{d}{side}"], float).copy()
        for d, side in list(st.pgrad):
            st.pgrad[(d, side)] = np.asarray(a[f"pgrad{d}{side}"], float).copy()


def _plane(mesh: BoxMesh, s: tuple[int, int]) -> list[float]:
    d, side = s
    n = [0.0, 0.0, 0.0]
    n[d] = 1.0 if side == 0 else -1.0
    c = mesh.lo[d] if side == 0 else -mesh.hi[d]
    return [*n, c]
