"""Contact laws of OpenFOAM v1912's pairSpringSliderDashpot and wallSpringSliderDashpot.

Each function is a line-by-line transcription of ``evaluatePair`` / ``evaluateWall``
(src/lagrangian/intermediate/submodels/Kinematic/CollisionModel/PairCollision/...), with
the same order of floating-point operations where it is cheap to keep, so that the
reference DEM reproduces DPMFoam to round-off rather than to "the same physics":

* normal: ``fN = rHat*(kN*delta^b - etaN*(U.rHat))``, ``kN = 4/3 sqrt(R) E*``,
  ``etaN = alpha sqrt(M kN) delta^(1/4)``; cohesion ``-ced*area*rHat`` added afterwards;
* tangential: overlap history ``xi += USlip*dt`` (dt = the *sub-cycle* step), then
  ``kT = 8 sqrt(R delta) G*``; if ``kT|xi| > mu|fN|`` the force is Coulomb
  ``-mu|fN| USlip/|USlip|`` and ``xi`` is reset to **zero** (not to the Coulomb limit),
  otherwise ``-kT xi - etaN USlip``; the tangential force is only evaluated when
  ``|xi| > VSMALL``. Source (v1912, Debian's 1912.200626 orig tarball):
  PairSpringSliderDashpot.C lines 265-274 (``tangentialOverlap_AB = Zero;
  tangentialOverlap_BA = Zero;`` at 272-273), WallSpringSliderDashpot.C lines 135-143
  (``tangentialOverlap_PW = Zero;`` at 142). The test compares the *spring* part only
  (lines 265 / 135), so the dashpot ``-etaN USlip`` of the other branch (277 / 146) is
  never capped: after a reset it can exceed mu|fN| (grazing incidence). Measured
  effects of both in docs/oblique.md;
* the A/B switch (material entry ``KEEP``, :func:`pair_material` /
  :func:`wall_material` ``keep_history=True``, the ``refdem-kept`` backend) changes only
  that reset: the history is scaled back to the Coulomb limit, ``xi *= mu|fN|/(kT|xi|)``,
  as Cundall & Strack's slider and most DEM codes do, so the next sub-step starts at
  mu|fN| rather than at zero. Everything else (the Coulomb force itself, the test,
  the dashpot) is OpenFOAM's. It is not an OpenFOAM option: it shows what the reset
  costs (docs/oblique.md);
* torque ``(r * -rHat) ^ fT`` on both bodies.

The functions work on scalars and return tuples so numba keeps everything in registers.
"""

from __future__ import annotations

import math

from dpmval.physics import VSMALL, pair_e_star, pair_g_star, wall_e_star, wall_g_star
from dpmval.refdem.jit import njit

# indices into the material vectors (pair and wall); KEEP is the A/B switch (0: reset
# the tangential history to zero when sliding, as OpenFOAM; 1: keep it at the limit)
ESTAR, GSTAR, ALPHA, B, MU, CED, CRS, KEEP = range(8)


def pair_material(E: float, nu: float, alpha: float, b: float, mu: float, ced: float,
                  crs: float, keep_history: bool = False) -> tuple[float, ...]:
    """The pair model's coefficient vector: E* and G* as PairSpringSliderDashpot's
    constructor defines them (:func:`dpmval.physics.pair_e_star`, ``pair_g_star``)."""
    return (pair_e_star(E, nu), pair_g_star(E, nu), alpha, b, mu, ced, crs,
            float(keep_history))


def wall_material(pE: float, pnu: float, E: float, nu: float, alpha: float, b: float,
                  mu: float, ced: float, crs: float, keep_history: bool = False
                  ) -> tuple[float, ...]:
    """The wall model's coefficient vector: E* and G* as WallSpringSliderDashpot's
    constructor combines particle and wall (:func:`dpmval.physics.wall_e_star`, ...)."""
    return (wall_e_star(pE, pnu, E, nu), wall_g_star(pE, pnu, E, nu), alpha, b, mu, ced, crs,
            float(keep_history))


@njit(cache=True, inline="always")
def overlap_area(ra: float, rb: float, rab: float) -> float:
    """PairSpringSliderDashpot::overlapArea (sphere-sphere intersection disc)."""
    return (math.pi / 4.0 / (rab * rab)
            * ((-rab + ra - rb) * (-rab - ra + rb) * (-rab + ra + rb) * (rab + ra + rb)))


@njit(cache=True, inline="always")
def _tangential(hx: float, hy: float, hz: float, usx: float, usy: float, usz: float,
                dt: float, R: float, delta: float, gstar: float, mu: float,
                fnx: float, fny: float, fnz: float, etan: float, keep: bool):
    """Tangential overlap history and force, shared by the pair and wall models exactly
    as OpenFOAM writes it in both: the history grows with the slip; when the spring part
    exceeds the Coulomb limit the force is -mu |fN| slip/|slip| and the history resets to
    zero (``keep``: is scaled to the Coulomb limit instead), otherwise spring plus
    dashpot. Returns (fT, history, whether there is a tangential contact at all)."""
    hx += usx * dt
    hy += usy * dt
    hz += usz * dt
    hmag = math.sqrt(hx * hx + hy * hy + hz * hz)
    ftx = fty = ftz = 0.0
    if hmag <= VSMALL:
        return ftx, fty, ftz, hx, hy, hz, False
    kt = 8.0 * math.sqrt(R * delta) * gstar
    fnmag = math.sqrt(fnx * fnx + fny * fny + fnz * fnz)
    if kt * hmag > mu * fnmag:
        usmag = math.sqrt(usx * usx + usy * usy + usz * usz)
        if usmag > 0.0:  # OpenFOAM would divide by zero here (NaN); we give 0
            c = -mu * fnmag / usmag
            ftx = c * usx
            fty = c * usy
            ftz = c * usz
        if keep:
            s = mu * fnmag / (kt * hmag)
            hx *= s
            hy *= s
            hz *= s
        else:
            hx = hy = hz = 0.0
    else:
        ftx = -kt * hx - etan * usx
        fty = -kt * hy - etan * usy
        ftz = -kt * hz - etan * usz
    return ftx, fty, ftz, hx, hy, hz, True


@njit(cache=True)
def pair_force(rx: float, ry: float, rz: float, rmag: float,
               ux: float, uy: float, uz: float,
               wax: float, way: float, waz: float, wbx: float, wby: float, wbz: float,
               da: float, db: float, ma: float, mb: float,
               hx: float, hy: float, hz: float, dt: float,
               estar: float, gstar: float, alpha: float, b: float, mu: float, ced: float,
               keep: bool = False):
    """Force on A (on B it is the negative), torques on A and B, new tangential overlap.

    ``r = xA - xB`` with ``|r| = rmag`` and ``delta = (dA+dB)/2 - rmag > 0`` (the caller
    tests contact); ``u = UA - UB``; ``w*`` are the angular velocities; ``h`` is the
    stored tangential overlap of A relative to B (zero for a new contact).
    """
    delta = 0.5 * (da + db) - rmag
    inv = rmag + VSMALL
    nx = rx / inv
    ny = ry / inv
    nz = rz / inv
    R = 0.5 * da * db / (da + db)
    M = ma * mb / (ma + mb)
    kn = (4.0 / 3.0) * math.sqrt(R) * estar
    etan = alpha * math.sqrt(M * kn) * math.sqrt(math.sqrt(delta))
    un = ux * nx + uy * ny + uz * nz
    fmag = kn * math.pow(delta, b) - etan * un
    fnx = nx * fmag
    fny = ny * fmag
    fnz = nz * fmag
    if ced > VSMALL:
        c = -ced * overlap_area(da / 2.0, db / 2.0, rmag)
        fnx += c * nx
        fny += c * ny
        fnz += c * nz
    # slip velocity: U_AB - (U_AB.n)n - ((rA wA + rB wB) ^ n)
    ra = da / 2
    rb = db / 2
    sx = ra * wax + rb * wbx
    sy = ra * way + rb * wby
    sz = ra * waz + rb * wbz
    usx = ux - un * nx - (sy * nz - sz * ny)
    usy = uy - un * ny - (sz * nx - sx * nz)
    usz = uz - un * nz - (sx * ny - sy * nx)
    ftx, fty, ftz, hx, hy, hz, sliding_or_stuck = _tangential(
        hx, hy, hz, usx, usy, usz, dt, R, delta, gstar, mu, fnx, fny, fnz, etan, keep)
    tax = tay = taz = tbx = tby = tbz = 0.0
    if sliding_or_stuck:
        # torque on A: (rA * -n) ^ fT ; on B: (rB * n) ^ -fT (the same direction)
        px = -ra * nx
        py = -ra * ny
        pz = -ra * nz
        tax = py * ftz - pz * fty
        tay = pz * ftx - px * ftz
        taz = px * fty - py * ftx
        qx = rb * nx
        qy = rb * ny
        qz = rb * nz
        tbx = qy * (-ftz) - qz * (-fty)
        tby = qz * (-ftx) - qx * (-ftz)
        tbz = qx * (-fty) - qy * (-ftx)
    return (fnx + ftx, fny + fty, fnz + ftz, tax, tay, taz, tbx, tby, tbz, hx, hy, hz)


@njit(cache=True)
def wall_force(rx: float, ry: float, rz: float, rmag: float,
               ux: float, uy: float, uz: float, wx: float, wy: float, wz: float,
               r: float, m: float, hx: float, hy: float, hz: float, dt: float,
               cohesion: bool,
               estar: float, gstar: float, alpha: float, b: float, mu: float, ced: float,
               keep: bool = False):
    """WallSpringSliderDashpot::evaluateWall for one flat site.

    ``r_PW = x - site`` (from the wall to the particle centre), ``u`` is the particle
    velocity minus the wall velocity, ``r`` is pREff (d/2), ``m`` the particle mass.
    Returns force, torque and the new tangential overlap.
    """
    delta = max(r - rmag, 0.0)
    inv = rmag + VSMALL
    nx = rx / inv
    ny = ry / inv
    nz = rz / inv
    kn = (4.0 / 3.0) * math.sqrt(r) * estar
    etan = alpha * math.sqrt(m * kn) * math.sqrt(math.sqrt(delta))
    un = ux * nx + uy * ny + uz * nz
    fmag = kn * math.pow(delta, b) - etan * un
    fnx = nx * fmag
    fny = ny * fmag
    fnz = nz * fmag
    if cohesion:
        c = -ced * math.pi * (r * r - rmag * rmag)
        fnx += c * nx
        fny += c * ny
        fnz += c * nz
    # slip: U - (U.n)n + (w ^ (r * -n))
    px = -r * nx
    py = -r * ny
    pz = -r * nz
    usx = ux - un * nx + (wy * pz - wz * py)
    usy = uy - un * ny + (wz * px - wx * pz)
    usz = uz - un * nz + (wx * py - wy * px)
    ftx, fty, ftz, hx, hy, hz, sliding_or_stuck = _tangential(
        hx, hy, hz, usx, usy, usz, dt, r, delta, gstar, mu, fnx, fny, fnz, etan, keep)
    tx = ty = tz = 0.0
    if sliding_or_stuck:
        tx = py * ftz - pz * fty
        ty = pz * ftx - px * ftz
        tz = px * fty - py * ftx
    return (fnx + ftx, fny + fty, fnz + ftz, tx, ty, tz, hx, hy, hz)
