"""OpenFOAM's move-collide sequence (CollidingCloud::motion / moveCollide) in numba.

Per fluid step ``dt``: ``n = collision().nSubCycles()`` from the state at the start of the
step (max of the pair and wall rules, each ``ceil(dt / (5.429675 R (rho/(E* sqrt U))^0.4
/ collisionResolutionSteps))``); then n times, with ``dts = dt/n`` (subCycleTime sets the
Time's deltaT, which is also the dt the contact models use for the tangential overlap):

1. half kick ``U += dts/2 f/m``, ``angularMomentum += dts/2 torque`` (f from the last
   collide, initially zero);
2. linear track: KinematicParcel::move in pieces of at most ``maxCo`` (0.3) of the step;
   each piece drifts ``x += f dts U`` and then integrates the body forces over its time
   with OpenFOAM's Euler scheme ``dU = (a - b U) dt/(1 + b dt)`` (gravity; linear drag
   towards a uniform gas velocity, ``b = 1/tau``);
3. collide: f = torque = 0, pairs, walls, drop untouched records;
4. half kick with the new f, torque.

``omega = angularMomentum / (0.1 m d^2)`` as in CollidingParcel. Not modelled (and
irrelevant without body forces): the extra splitting of a track at cell faces.
"""

from __future__ import annotations

import math
import types
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from dpmval.physics import contact as physics
from dpmval.refdem.cells import build_list, collide
from dpmval.refdem.contact import CRS, ESTAR
from dpmval.refdem.jit import njit

MAX_CO = 0.3  # cloudSolution's default maxCo
SKIN_FRACTION = 0.1  # Verlet skin as a fraction of the largest diameter


def numba_twins(module: types.ModuleType, *names: str) -> list[Callable[..., Any]]:
    """``njit`` versions of the plain-Python functions ``names`` of ``module``, calling
    each other's compiled versions.

    Numba calls compiled functions only, so a physics function that calls another one
    (``sub_cycle_count`` -> ``pair_sub_cycles`` -> ``sub_cycles``) cannot be compiled as
    it is; its twin is the same code with the module's globals copied and those names
    bound to their twins. One formula, in :mod:`dpmval.physics`, runs in the plain
    Python of the scenes and compiled here.
    """
    ns = dict(vars(module))
    for name in names:
        f = getattr(module, name)
        ns[name] = njit(cache=True)(types.FunctionType(f.__code__, ns, name, f.__defaults__,
                                                       f.__closure__))
    return [ns[name] for name in names]


_sub_cycle_count, *_ = numba_twins(physics, "sub_cycle_count", "pair_sub_cycles",
                                   "wall_sub_cycles", "sub_cycles")


@njit(cache=True)
def n_sub_cycles(v, L, d, rho, inertia, pp, wp, dt: float) -> int:
    """PairSpringSliderDashpot::nSubCycles and WallSpringSliderDashpot's, maximised
    (the rule itself is :func:`dpmval.physics.sub_cycle_count`)."""
    n = v.shape[0]
    if n == 0:
        return 1
    dmin = 1e300
    rhomax = -1e300
    umax = -1e300
    for i in range(n):
        dmin = min(dmin, d[i])
        rhomax = max(rhomax, rho[i])
        um = math.sqrt(v[i, 0] ** 2 + v[i, 1] ** 2 + v[i, 2] ** 2)
        wx = L[i, 0] / inertia[i]
        wy = L[i, 1] / inertia[i]
        wz = L[i, 2] / inertia[i]
        wm = math.sqrt(wx * wx + wy * wy + wz * wz)
        umax = max(umax, um + wm * d[i] / 2)
    return _sub_cycle_count(dmin, rhomax, umax, pp[ESTAR], pp[CRS], wp[ESTAR], wp[CRS], dt)


@njit(cache=True)
def _half_kick(v, L, f, tq, m, dts):
    for i in range(v.shape[0]):
        for k in range(3):
            v[i, k] += 0.5 * dts * f[i, k] / m[i]
            L[i, k] += 0.5 * dts * tq[i, k]


@njit(cache=True)
def _track(x, v, g, ug, inv_tau, dts, max_co, body):
    for i in range(x.shape[0]):
        sf = 0.0
        b = inv_tau[i]
        while sf < 1.0:
            frac = min(1.0 - sf, max_co)
            for k in range(3):
                x[i, k] += frac * (dts * v[i, k])
            sf0 = sf
            sf += frac
            if body:
                dtp = (sf - sf0) * dts
                dte = dtp / (1.0 + b * dtp)
                for k in range(3):
                    v[i, k] += (g[k] + b * ug[k] - b * v[i, k]) * dte


@njit(cache=True)
def _moved_too_far(x, x_ref, skin: float) -> bool:
    lim = (0.5 * skin) ** 2
    for i in range(x.shape[0]):
        dx = x[i, 0] - x_ref[i, 0]
        dy = x[i, 1] - x_ref[i, 1]
        dz = x[i, 2] - x_ref[i, 2]
        if dx * dx + dy * dy + dz * dz > lim:
            return True
    return False


@njit(cache=True)
def advance(n_steps: int, dt: float, x, v, L, f, tq, d, rho, m, inertia, pp, wp, planes,
            g, ug, inv_tau, max_co: float, body: bool, nb_start, nb_j, nb_h, nb_act,
            x_ref, skin: float, hw, ke_out, nsub_out):
    """Run ``n_steps`` fluid steps; fills per-step KE (trans, rot) and sub-cycle counts.

    Returns the (possibly rebuilt) Verlet list and the number of sub-cycles run.
    """
    total_sub = 0
    for step in range(n_steps):
        nsub = n_sub_cycles(v, L, d, rho, inertia, pp, wp, dt)
        dts = dt / nsub if nsub > 1 else dt
        for _ in range(nsub):
            _half_kick(v, L, f, tq, m, dts)
            _track(x, v, g, ug, inv_tau, dts, max_co, body)
            if nb_start.shape[0] != x.shape[0] + 1 or _moved_too_far(x, x_ref, skin):
                nb_start, nb_j, nb_h, nb_act = build_list(x, d, skin, nb_start, nb_j,
                                                          nb_h, nb_act)
                x_ref[:, :] = x
            collide(x, v, L, d, m, inertia, f, tq, dts, pp, wp, planes,
                    nb_start, nb_j, nb_h, nb_act, hw)
            _half_kick(v, L, f, tq, m, dts)
        total_sub += nsub
        et = 0.0
        er = 0.0
        for i in range(x.shape[0]):
            et += 0.5 * m[i] * (v[i, 0] ** 2 + v[i, 1] ** 2 + v[i, 2] ** 2)
            er += 0.5 * (L[i, 0] ** 2 + L[i, 1] ** 2 + L[i, 2] ** 2) / inertia[i]
        if step < ke_out.shape[0]:
            ke_out[step, 0] = et
            ke_out[step, 1] = er
            nsub_out[step] = nsub
    return nb_start, nb_j, nb_h, nb_act, total_sub


@dataclass
class Material:
    """Pair and wall contact constants (OpenFOAM's model coefficients)."""

    pair: np.ndarray  # (8,) ESTAR, GSTAR, ALPHA, B, MU, CED, CRS, KEEP (contact.py)
    wall: np.ndarray  # (8,)


@dataclass
class DemSystem:
    """Particles, walls and body forces; ``step`` advances with OpenFOAM's scheme.

    ``planes`` rows are ``(nx, ny, nz, c)`` with the normal pointing into the domain.
    ``drag_tau`` (s) enables a linear drag ``m (ug - U)/tau`` (Stokes: rho d^2/(18 mu)).
    """

    x: np.ndarray
    v: np.ndarray
    omega: np.ndarray
    d: np.ndarray
    rho: np.ndarray
    material: Material
    planes: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))
    gravity: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gas_velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)
    drag_tau: np.ndarray | float | None = None
    max_co: float = MAX_CO
    t: float = 0.0

    def __post_init__(self) -> None:
        n = len(self.d)
        self.x = np.ascontiguousarray(self.x, dtype=np.float64).reshape(n, 3).copy()
        self.v = np.ascontiguousarray(self.v, dtype=np.float64).reshape(n, 3).copy()
        self.d = np.ascontiguousarray(self.d, dtype=np.float64).copy()
        self.rho = np.ascontiguousarray(self.rho, dtype=np.float64).copy()
        # KinematicParcel: mass = rho*pi/6 d^3, momentOfInertia = 0.1 m d^2
        self.m = self.rho * (math.pi / 6.0 * self.d * self.d * self.d)
        self.inertia = 0.1 * self.m * self.d * self.d
        omega = np.asarray(self.omega, dtype=np.float64).reshape(n, 3)
        self.L = np.ascontiguousarray(omega * self.inertia[:, None])
        self.f = np.zeros((n, 3))
        self.tq = np.zeros((n, 3))
        self.planes = np.ascontiguousarray(self.planes, dtype=np.float64).reshape(-1, 4)
        # Verlet list (empty: built on the first collide) and its reference positions
        self.skin = SKIN_FRACTION * float(self.d.max()) if n else 0.0
        self.nb_start = np.zeros(1, dtype=np.int64)
        self.nb_j = np.zeros(0, dtype=np.int64)
        self.nb_h = np.zeros((0, 3))
        self.nb_act = np.zeros(0, dtype=np.bool_)
        self.x_ref = self.x.copy()
        self.hw = np.zeros((n, max(1, self.planes.shape[0]), 3))
        self._g = np.asarray(self.gravity, dtype=np.float64)
        self._ug = np.asarray(self.gas_velocity, dtype=np.float64)
        if self.drag_tau is None:
            self._inv_tau = np.zeros(n)
        else:
            self._inv_tau = 1.0 / np.broadcast_to(np.asarray(self.drag_tau, float), (n,)).copy()
        self._body = bool(np.any(self._g != 0.0) or np.any(self._inv_tau != 0.0))
        self.substeps = 0

    @property
    def n(self) -> int:
        return len(self.d)

    @property
    def omega_now(self) -> np.ndarray:
        return self.L / self.inertia[:, None]

    def step(self, dt: float, n_steps: int = 1) -> tuple[np.ndarray, np.ndarray]:
        """Advance ``n_steps`` fluid steps; returns per-step KE (K,2) and sub-cycles (K,)."""
        ke = np.zeros((n_steps, 2))
        nsub = np.zeros(n_steps, dtype=np.int64)
        self.nb_start, self.nb_j, self.nb_h, self.nb_act, total = advance(
            n_steps, dt, self.x, self.v, self.L, self.f, self.tq, self.d, self.rho, self.m,
            self.inertia, self.material.pair, self.material.wall, self.planes, self._g,
            self._ug, self._inv_tau, self.max_co, self._body, self.nb_start, self.nb_j,
            self.nb_h, self.nb_act, self.x_ref, self.skin, self.hw, ke, nsub)
        self.substeps += total
        self.t += n_steps * dt
        return ke, nsub

    def kinetic_energy(self) -> tuple[float, float]:
        et = 0.5 * float(np.sum(self.m * np.sum(self.v**2, axis=1)))
        er = 0.5 * float(np.sum(np.sum(self.L**2, axis=1) / self.inertia))
        return et, er
