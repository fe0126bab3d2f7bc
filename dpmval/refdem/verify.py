"""Analytic checks of the reference DEM (in the spirit of MFiX's DEM01-06).

Each check returns :class:`Check` rows - the refdem value and the analytic value side by
side with the tolerance - so a command can print them and a test can assert them:

* free fall onto a wall and the rebound height ``e^2 h0``;
* Hertz elastic impact: maximum overlap, peak force, contact time in closed form;
* restitution against alpha: the Hertz-Tsuji dashpot ``x'' = -x^1.5 - alpha x^0.25 x'``
  integrated accurately (and the project's closed-form alpha(e) for information);
* a sphere launched sliding on a wall: rolling starts at ``2 v0/(7 mu g)`` with ``5/7 v0``;
* terminal velocity under the linear drag: ``ug + g tau``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from dpmval import physics
from dpmval.physics import alpha_from_restitution, restitution_from_alpha
from dpmval.refdem.contact import ESTAR, pair_material, wall_material
from dpmval.refdem.integrate import DemSystem, Material
from dpmval.refdem.jit import njit

D, RHO, E, NU = 0.0025, 2526.0, 1e8, 0.35
MASS = RHO * math.pi / 6.0 * D**3


@dataclass(frozen=True)
class Check:
    check: str
    quantity: str
    refdem: float
    analytic: float
    tol: float  # relative

    @property
    def rel_err(self) -> float:
        return abs(self.refdem - self.analytic) / abs(self.analytic)

    @property
    def ok(self) -> bool:
        return self.rel_err <= self.tol

    def row(self) -> dict:
        return {**asdict(self), "rel_err": self.rel_err, "ok": self.ok}


def _mat(alpha: float = 0.0, mu: float = 0.0, wall_alpha: float = 0.0, wall_mu: float = 0.0,
         crs: float = 50.0) -> Material:
    return Material(np.array(pair_material(E, NU, alpha, 1.5, mu, 0.0, crs)),
                    np.array(wall_material(E, NU, E, NU, wall_alpha, 1.5, wall_mu, 0.0, crs)))


def _one(x, v, omega=(0.0, 0.0, 0.0), **kw) -> DemSystem:
    return DemSystem(x=np.array([x], float), v=np.array([v], float),
                     omega=np.array([omega], float), d=np.array([D]), rho=np.array([RHO]),
                     **kw)


def free_fall_rebound(e: float = 0.9, h0: float = 0.01, dt: float = 2e-5) -> list[Check]:
    """Drop from a gap h0 above the floor; the first apex is e^2 h0 (contact ~1e-4 s, so
    gravity during contact changes this by ~v_c t_c g / v^2 ~ 1e-3)."""
    g = 9.81
    sysm = _one((0.0, 0.0, D / 2 + h0), (0.0, 0.0, 0.0),
                material=_mat(wall_alpha=alpha_from_restitution(e)),
                planes=np.array([[0.0, 0.0, 1.0, 0.0]]), gravity=(0.0, 0.0, -g))
    z_apex = -1.0
    bounced = False
    for _ in range(int(3 * math.sqrt(2 * h0 / g) / dt)):
        sysm.step(dt, 1)
        if sysm.f[0, 2] > 0:
            bounced = True
        if bounced and sysm.v[0, 2] <= 0 and sysm.f[0, 2] == 0:
            z_apex = float(sysm.x[0, 2])
            break
    # the apex lies within one step of the sample where v changes sign: refine
    z_apex += 0.5 * max(sysm.v[0, 2], 0.0) ** 2 / g
    return [Check("free fall", f"rebound height / h0 (e={e})", (z_apex - D / 2) / h0,
                  restitution_from_alpha(alpha_from_restitution(e)) ** 2, 5e-3)]


def hertz_impact(v: float = 1.0, dt: float = 1e-8) -> list[Check]:
    """Two spheres, 1 m/s each, no damping or friction, sampled every 1e-8 s."""
    mat = _mat(crs=200.0)
    r = D / 2
    sysm = DemSystem(x=np.array([[-r - 1e-7, 0, 0], [r + 1e-7, 0, 0]]),
                     v=np.array([[v, 0, 0], [-v, 0, 0]]), omega=np.zeros((2, 3)),
                     d=np.array([D, D]), rho=np.array([RHO, RHO]), material=mat)
    dmax = fmax = 0.0
    steps_in = 0
    started = False
    for _ in range(200000):
        sysm.step(dt, 1)
        ov = D - (sysm.x[1, 0] - sysm.x[0, 0])
        if ov > 0:
            started = True
            steps_in += 1
            dmax = max(dmax, ov)
            fmax = max(fmax, abs(sysm.f[0, 0]))
        elif started:
            break
    h = physics.hertz_impact(mat.pair[ESTAR], r / 2, MASS / 2, 2 * v)
    return [Check("Hertz impact", "max overlap [m]", dmax, h.delta_max_m, 1e-5),
            Check("Hertz impact", "peak force [N]", fmax, h.f_max_N, 1e-5),
            Check("Hertz impact", "contact time [s]", steps_in * dt, h.t_contact_s, 2e-4)]


@njit(cache=True)
def tsuji_restitution(alpha: float, h: float = 2e-5) -> float:
    """e of x'' = -x^1.5 - alpha x^0.25 x', x(0)=0, x'(0)=1 (RK4, stops at x = 0)."""
    x = 0.0
    u = 1.0

    def acc(x: float, u: float) -> float:
        xp = max(x, 0.0)
        return -xp**1.5 - alpha * xp**0.25 * u

    t = 0.0
    while True:
        k1x = u
        k1u = acc(x, u)
        k2x = u + 0.5 * h * k1u
        k2u = acc(x + 0.5 * h * k1x, u + 0.5 * h * k1u)
        k3x = u + 0.5 * h * k2u
        k3u = acc(x + 0.5 * h * k2x, u + 0.5 * h * k2u)
        k4x = u + h * k3u
        k4u = acc(x + h * k3x, u + h * k3u)
        xn = x + h / 6 * (k1x + 2 * k2x + 2 * k3x + k4x)
        un = u + h / 6 * (k1u + 2 * k2u + 2 * k3u + k4u)
        t += h
        if xn <= 0.0 and t > 10 * h:
            # linear interpolation of u to the crossing
            return -(u + (un - u) * x / (x - xn))
        x, u = xn, un


def restitution_vs_alpha(alphas: tuple[float, ...] = (0.02, 0.1, 0.3, 0.6)) -> list[Check]:
    """Head-on pair, 1 m/s each: e = |relative velocity after| / before."""
    out = []
    for a in alphas:
        sysm = DemSystem(x=np.array([[-D / 2 - 1e-6, 0, 0], [D / 2 + 1e-6, 0, 0]]),
                         v=np.array([[1.0, 0, 0], [-1.0, 0, 0]]), omega=np.zeros((2, 3)),
                         d=np.array([D, D]), rho=np.array([RHO, RHO]),
                         material=_mat(alpha=a, crs=500.0))
        sysm.step(1e-5, 30)
        e = float(sysm.v[1, 0] - sysm.v[0, 0]) / 2.0
        out.append(Check("restitution", f"e(alpha={a:g}) vs Tsuji ODE "
                         f"[closed form {restitution_from_alpha(a):.5f}]",
                         e, tsuji_restitution(a), 1e-4 if a < 0.5 else 1e-3))
    return out


def slide_to_roll(v0: float = 0.5, mu: float = 0.3, dt: float = 2e-5,
                  wall_alpha: float = 0.01) -> list[Check]:
    """Sphere resting on the floor at its static overlap, launched with v0, no spin.

    Slip falls linearly, so |slip| < 1% v0 at 0.99 t*. OpenFOAM's stick test compares
    only the *spring* part kT|xi| (xi reset to zero each sliding sub-step) with mu|fN|,
    then applies spring + dashpot: with a strong dashpot (etaT USlip >> mu fN) slip dies
    early (alpha = 0.3 stops it ~7% before t*); the tutorial's wall alpha 0.01 is used.
    """
    g = 9.81
    mat = _mat(wall_alpha=wall_alpha, wall_mu=mu)
    z0 = D / 2 - physics.hertz_overlap(MASS * g, mat.wall[ESTAR], D / 2)
    sysm = _one((0.0, 0.0, z0), (v0, 0.0, 0.0), material=mat,
                planes=np.array([[0.0, 0.0, 1.0, 0.0]]), gravity=(0.0, 0.0, -g))
    t_star = 2 * v0 / (7 * mu * g)
    t_roll = None
    for k in range(int(1.5 * t_star / dt)):
        sysm.step(dt, 1)
        # slip of the contact point at -R z: v_x + (w x -R z)_x = v_x - w_y R
        if t_roll is None and abs(sysm.v[0, 0] - sysm.omega_now[0, 1] * D / 2) < 0.01 * v0:
            t_roll = (k + 1) * dt
    return [Check("slide to roll", "transition time [s] (|slip| < 1% v0)",
                  float(t_roll if t_roll is not None else float("nan")), 0.99 * t_star, 1e-2),
            Check("slide to roll", "rolling velocity / v0", float(sysm.v[0, 0]) / v0, 5.0 / 7.0,
                  2e-3)]


def terminal_velocity(tau: float = 0.05, ug: float = 0.2) -> list[Check]:
    """Linear drag m (ug - U)/tau (Stokes: tau = rho d^2/(18 mu_gas)), gas moving up at
    ug, start at rest: U(t) = (ug - g tau)(1 - exp(-t/tau)). Each track piece is
    implicit Euler (OpenFOAM's Euler integration scheme), first order in the piece."""
    g = 9.81
    vt = ug - g * tau
    out = []
    for n_tau in (1, 10):
        sysm = _one((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), material=_mat(crs=1.0),
                    gravity=(0.0, 0.0, -g), gas_velocity=(0.0, 0.0, ug), drag_tau=tau)
        sysm.step(tau / 20, 20 * n_tau)
        # implicit Euler is first order: ~3e-4 off the exponential after one tau
        out.append(Check("terminal velocity", f"v after {n_tau} tau [m/s]",
                         float(sysm.v[0, 2]), vt * (1 - math.exp(-n_tau)),
                         1e-3 if n_tau == 1 else 1e-5))
    return out


def run_all() -> list[Check]:
    """Every analytic check (a few seconds with a warm JIT cache)."""
    return (free_fall_rebound() + hertz_impact() + restitution_vs_alpha() + slide_to_roll()
            + terminal_velocity())
