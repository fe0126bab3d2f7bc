"""DPMFoam v1912's coupled cloud step for the bed (kinematicCloud.evolve()), in numba.

Per gas step (KinematicCloud::evolveCloud, CollidingCloud::motion / moveCollide):
UTrans and UCoeff are reset; on the first step manualInjection adds every parcel and moves
it once over the whole step (InjectionModel::inject, line 533, with the tracking part's
default: the linear track); then ``n = nSubCycles`` move-collide sub-cycles of
``dts = dt / n``: half kick with the stored contact force, the linear track, collide, half
kick (refdem's scheme, :mod:`dpmval.refdem.integrate`).

The linear track is KinematicParcel::move (KinematicParcel.C 281-370): pieces of at most
``maxCo`` (0.3) of the step and of ``maxCo cbrt(V)`` in length, each cut at the first
cell face it reaches; after each piece, at the new position and still in the old cell:
the gas velocity by cellPoint (:mod:`.interp`), rho and mu by cell; calc (147-155) and
calcVelocity (160-231): ErgunWenYuDrag's implicit coefficient
``Sp = V_p (150 (1-a)/a + 1.75 Re) mu/(a d^2)`` (a < 0.8; else Wen-Yu
``V_p 0.75 CdRe(a Re) mu a^-2.65/(a d^2)``) with the cell's alpha, gravity
``m g (1 - rho_c/rho_p)`` as the non-coupled force, the Euler scheme
``dU = (acp + ancp - bcp U) dt/(1 + bcp dt)``, ``UTrans -= m (dU - ancp dt)``,
``UCoeff += dt Sp``. A piece that ends on a boundary face meets the patch: the
localInteraction rebound ``U -= (1 + e) Un n`` (if Un > 0) and ``U -= mu Ut``.

Contacts: refdem's pair model (:func:`dpmval.refdem.cells.collide`) and
wallSpringSliderDashpot on the wall patches (walls, bottom, top; not the symmetry planes)
with the relative velocity ``U_p - U_wall``, ``U_wall`` being the gas velocity on the wall
face (PairCollision.C's WallSiteData: ``U.boundaryField()[patch][face]``): on the bottom
patch the interstitial inlet velocity. Particle volume fraction: each particle's whole
volume in the cell holding its centre (KinematicCloud::theta).
"""

from __future__ import annotations

import math

import numpy as np

from dpmval.refdem.cells import build_list, collide
from dpmval.refdem.cfd.interp import cell_point
from dpmval.refdem.cfd.jit import njit
from dpmval.refdem.contact import ALPHA, CED, ESTAR, GSTAR, KEEP, MU, B, wall_force
from dpmval.refdem.integrate import _half_kick, _moved_too_far, n_sub_cycles

ROOTVSMALL = 1e-150
SMALL = 1e-15
MAX_PIECES = 100000  # a guard: a track is never cut this often


@njit(cache=True, inline="always")
def ergun_wen_yu_sp(alpha: float, re: float, mass: float, rho_p: float, mu: float,
                    d: float) -> float:
    """ErgunWenYuDragForce::calcCoupled's Sp (ErgunWenYuDragForce.C)."""
    if alpha < 0.8:
        return (mass / rho_p) * (150.0 * (1.0 - alpha) / alpha + 1.75 * re) * mu \
            / (alpha * (d * d))
    are = alpha * re
    cdre = 0.44 * are if are > 1000.0 else 24.0 * (1.0 + 0.15 * are ** 0.687)
    return (mass / rho_p) * 0.75 * cdre * mu * alpha ** -2.65 / (alpha * (d * d))


@njit(cache=True, inline="always")
def track_one(i, x, v, cell, m, d, rho, dts, max_co, lscale, lo, h, dims, uc, up, alpha,
              rhoc, muc, g, drag, gravity, coupled, patch_e, patch_mu, utrans, ucoeff,
              cellpoint, direct, bufc, bufv):
    """Particle ``i``'s linear track (:func:`track`). ``direct``: its UTrans and UCoeff
    contributions are added to ``utrans``, ``ucoeff`` as they arise; else they are stored,
    in their order, as ``bufc[i, s]`` (the cell) and ``bufv[i, s]`` (UTrans, UCoeff), for
    the caller to add in the serial order (:mod:`.parcloud`: the tracks run on several
    threads, the sums into a cell stay those of the serial loop). Returns the number
    stored, or -1 when they outgrow ``bufc``'s row (the track is then unfinished)."""
    nx = dims[0]
    ny = dims[1]
    nz = dims[2]
    nstored = 0
    sf = 0.0
    pieces = 0
    while sf < 1.0 and pieces < MAX_PIECES:
        pieces += 1
        s0 = dts * v[i, 0]
        s1 = dts * v[i, 1]
        s2 = dts * v[i, 2]
        smag = math.sqrt(s0 * s0 + s1 * s1 + s2 * s2)
        f = 1.0 - sf
        f = min(f, max_co)
        f = min(f, max_co * lscale / max(SMALL * lscale, smag))
        c = cell[i]
        ix = c % nx
        iy = (c // nx) % ny
        iz = c // (nx * ny)
        idx = (ix, iy, iz)
        disp = (f * s0, f * s1, f * s2)
        lam = 1.0
        hitk = -1
        hitside = 0
        for k in range(3):
            dk = disp[k]
            if dk > 0.0:
                frac = (lo[k] + (idx[k] + 1) * h[k] - x[i, k]) / dk
                side = 1
            elif dk < 0.0:
                frac = (lo[k] + idx[k] * h[k] - x[i, k]) / dk
                side = 0
            else:
                continue
            if frac < lam:
                lam = max(frac, 0.0)
                hitk = k
                hitside = side
        if hitk < 0:
            for k in range(3):
                x[i, k] += disp[k]
            sfn = sf + f
        else:
            for k in range(3):
                x[i, k] += lam * disp[k]
            x[i, hitk] = lo[hitk] + (idx[hitk] + hitside) * h[hitk]
            sfn = sf + f * lam
        dtp = (sfn - sf) * dts
        sf = sfn
        if dtp > ROOTVSMALL:
            if cellpoint:
                ucx, ucy, ucz = cell_point(x[i, 0], x[i, 1], x[i, 2], c, lo[0], lo[1],
                                           lo[2], h[0], h[1], h[2], nx, ny, uc, up)
            else:
                ucx, ucy, ucz = uc[c, 0], uc[c, 1], uc[c, 2]
            rx = v[i, 0] - ucx
            ry = v[i, 1] - ucy
            rz = v[i, 2] - ucz
            re = rhoc * math.sqrt(rx * rx + ry * ry + rz * rz) * d[i] / max(muc,
                                                                            ROOTVSMALL)
            sp = ergun_wen_yu_sp(alpha[c], re, m[i], rho[i], muc, d[i]) if drag else 0.0
            mi = m[i]
            bcp = sp / mi
            dte = dtp / (1.0 + bcp * dtp)
            buoy = 1.0 - rhoc / rho[i]
            ucv = (ucx, ucy, ucz)
            store = coupled and not direct
            if store:
                if nstored >= bufc.shape[1]:
                    return -1
                bufc[i, nstored] = c
            for k in range(3):
                acp = (sp * ucv[k] + 0.0) / mi
                ancp = ((mi * g[k] * buoy) / mi) if gravity else 0.0
                du = (acp + ancp - bcp * v[i, k]) * dte
                v[i, k] += du
                if coupled:
                    if direct:
                        utrans[c, k] += -mi * (du - ancp * dtp)
                    else:
                        bufv[i, nstored, k] = -mi * (du - ancp * dtp)
            if coupled:
                if direct:
                    ucoeff[c] += dtp * sp
                else:
                    bufv[i, nstored, 3] = dtp * sp
                    nstored += 1
        if hitk >= 0:
            nb = idx[hitk] + (1 if hitside == 1 else -1)
            if 0 <= nb < (nx, ny, nz)[hitk]:
                cell[i] = c + (1 if hitside == 1 else -1) * (1, nx, nx * ny)[hitk]
            else:  # a boundary face: LocalInteraction's rebound
                p = 2 * hitk + hitside
                sign = 1.0 if hitside == 1 else -1.0
                un = v[i, hitk] * sign
                e = patch_e[p]
                mu = patch_mu[p]
                ut0 = v[i, 0]
                ut1 = v[i, 1]
                ut2 = v[i, 2]
                if hitk == 0:
                    ut0 = 0.0
                elif hitk == 1:
                    ut1 = 0.0
                else:
                    ut2 = 0.0
                if un > 0.0:
                    v[i, hitk] -= (1.0 + e) * un * sign
                v[i, 0] -= mu * ut0
                v[i, 1] -= mu * ut1
                v[i, 2] -= mu * ut2
    return nstored


@njit(cache=True)
def track(x, v, cell, m, d, rho, dts, max_co, lscale, lo, h, dims, uc, up, alpha,
          rhoc, muc, g, drag, gravity, coupled, patch_e, patch_mu, utrans, ucoeff,
          cellpoint):
    """The linear track of every particle over ``dts`` (KinematicParcel::move); the gas
    velocity by cellPoint, or (``cellpoint`` false) the cell value."""
    nobuf_c = np.zeros((0, 0), dtype=np.int64)
    nobuf_v = np.zeros((0, 0, 4))
    for i in range(x.shape[0]):
        track_one(i, x, v, cell, m, d, rho, dts, max_co, lscale, lo, h, dims, uc, up,
                  alpha, rhoc, muc, g, drag, gravity, coupled, patch_e, patch_mu, utrans,
                  ucoeff, cellpoint, True, nobuf_c, nobuf_v)


@njit(cache=True)
def walls(x, v, L, d, m, inertia, f, tq, dts, wp, planes, face_u, lo, h, dims, hw):
    """wallSpringSliderDashpot on each wall plane ``planes[p] = (nx, ny, nz, c)`` with the
    wall velocity of the face under the particle: ``face_u[p]`` is (a, b, 3) over the
    plane's two tangential directions (low direction first)."""
    for i in range(x.shape[0]):
        wall_one(i, x, v, L, d, m, inertia, f, tq, dts, wp, planes, face_u, lo, h, dims, hw)


@njit(cache=True, inline="always")
def wall_one(i, x, v, L, d, m, inertia, f, tq, dts, wp, planes, face_u, lo, h, dims, hw):
    """Particle ``i``'s wall contacts (:func:`walls`): they touch its own force, torque and
    wall histories only, so particles may run on any thread in any order."""
    cohesion = abs(wp[CED]) > 1e-300
    wkeep = wp[KEEP] > 0.5
    r = d[i] / 2
    wx = L[i, 0] / inertia[i]
    wy = L[i, 1] / inertia[i]
    wz = L[i, 2] / inertia[i]
    for p in range(planes.shape[0]):
        pnx = planes[p, 0]
        pny = planes[p, 1]
        pnz = planes[p, 2]
        dist = pnx * x[i, 0] + pny * x[i, 1] + pnz * x[i, 2] - planes[p, 3]
        if abs(dist) < r:
            # the face: the plane's tangential directions, low first
            k = 0 if pnx != 0.0 else (1 if pny != 0.0 else 2)
            ta = 1 if k == 0 else 0
            tb = 1 if k == 2 else 2
            ia = min(max(int((x[i, ta] - lo[ta]) / h[ta]), 0), dims[ta] - 1)
            ib = min(max(int((x[i, tb] - lo[tb]) / h[tb]), 0), dims[tb] - 1)
            ux = v[i, 0] - face_u[p, ib, ia, 0]
            uy = v[i, 1] - face_u[p, ib, ia, 1]
            uz = v[i, 2] - face_u[p, ib, ia, 2]
            res = wall_force(dist * pnx, dist * pny, dist * pnz, abs(dist), ux, uy, uz,
                             wx, wy, wz, r, m[i], hw[i, p, 0], hw[i, p, 1],
                             hw[i, p, 2], dts, cohesion, wp[ESTAR], wp[GSTAR],
                             wp[ALPHA], wp[B], wp[MU], wp[CED], wkeep)
            f[i, 0] += res[0]
            f[i, 1] += res[1]
            f[i, 2] += res[2]
            tq[i, 0] += res[3]
            tq[i, 1] += res[4]
            tq[i, 2] += res[5]
            hw[i, p, 0] = res[6]
            hw[i, p, 1] = res[7]
            hw[i, p, 2] = res[8]
        else:
            hw[i, p, 0] = 0.0
            hw[i, p, 1] = 0.0
            hw[i, p, 2] = 0.0


@njit(cache=True)
def theta_cells(cell, d, n_cells):
    """KinematicCloud::theta's numerator: the particle volume in each cell."""
    out = np.zeros(n_cells)
    for i in range(cell.shape[0]):
        out[cell[i]] += math.pi / 6.0 * (d[i] * d[i] * d[i])
    return out


@njit(cache=True)
def move_collide(dt, collisions, x, v, L, f, tq, cell, d, rho, m, inertia, pp, wp,
                 planes, face_u, hw, nb_start, nb_j, nb_h, nb_act, x_ref, skin, max_co,
                 lscale, lo, h, dims, uc, up, alpha, rhoc, muc, g, drag, gravity, coupled,
                 patch_e, patch_mu, utrans, ucoeff, cellpoint):
    """CollidingCloud::motion: nSubCycles move-collide sub-cycles; returns the (possibly
    rebuilt) Verlet list and the number of sub-cycles."""
    nsub = n_sub_cycles(v, L, d, rho, inertia, pp, wp, dt) if collisions else 1
    dts = dt / nsub if nsub > 1 else dt
    nowall = np.zeros((0, 4))
    hw_dummy = np.zeros((x.shape[0], 1, 3))
    for _ in range(nsub):
        _half_kick(v, L, f, tq, m, dts)
        track(x, v, cell, m, d, rho, dts, max_co, lscale, lo, h, dims, uc, up, alpha,
              rhoc, muc, g, drag, gravity, coupled, patch_e, patch_mu, utrans, ucoeff,
              cellpoint)
        if collisions:
            if nb_start.shape[0] != x.shape[0] + 1 or _moved_too_far(x, x_ref, skin):
                nb_start, nb_j, nb_h, nb_act = build_list(x, d, skin, nb_start, nb_j,
                                                          nb_h, nb_act)
                x_ref[:, :] = x
            collide(x, v, L, d, m, inertia, f, tq, dts, pp, wp, nowall,
                    nb_start, nb_j, nb_h, nb_act, hw_dummy)
            walls(x, v, L, d, m, inertia, f, tq, dts, wp, planes, face_u, lo, h, dims, hw)
        _half_kick(v, L, f, tq, m, dts)
    return nb_start, nb_j, nb_h, nb_act, nsub
