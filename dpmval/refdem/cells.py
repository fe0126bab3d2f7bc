"""Linked-cell neighbour search and the collide() pass (OpenFOAM's PairCollision::collide).

Cells are cubes of side ``max(d)`` over the particles' bounding box, rebuilt by a
counting sort every sub-cycle (O(N)), so every touching pair is found in the cell itself
or one of 13 "forward" neighbour cells and the cost per particle is constant.

Contact history follows OpenFOAM's collision records: one tangential-overlap vector per
touching pair (kept by the lower index, ``xi_AB`` with A < B; OpenFOAM keeps ``xi_AB``
and ``xi_BA = -xi_AB``, which is equivalent) and one per particle and wall plane. A
record that is not touched in a collide() is dropped (``collisionRecords().update()``),
so a pair that separates for a single sub-cycle starts again from zero.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from dpmval.refdem.contact import (
    ALPHA,
    CED,
    ESTAR,
    GSTAR,
    MU,
    VSMALL,
    B,
    pair_force,
    wall_force,
)

MAX_CONTACTS = 16  # history slots per particle (records kept by the lower index)

_FORWARD = np.array([(dx, dy, dz) for dz in (-1, 0, 1) for dy in (-1, 0, 1)
                     for dx in (-1, 0, 1)
                     if dz > 0 or (dz == 0 and dy > 0) or (dz == 0 and dy == 0 and dx > 0)],
                    dtype=np.int64)


@njit(cache=True)
def build_cells(x: np.ndarray, h: float, max_cells: int):
    """Counting sort of particles into cubic cells; returns (order, start, dims)."""
    n = x.shape[0]
    lo = np.empty(3)
    hi = np.empty(3)
    for k in range(3):
        lo[k] = x[0, k]
        hi[k] = x[0, k]
    for i in range(1, n):
        for k in range(3):
            v = x[i, k]
            if v < lo[k]:
                lo[k] = v
            if v > hi[k]:
                hi[k] = v
    dims = np.empty(3, dtype=np.int64)
    while True:
        total = 1
        for k in range(3):
            dims[k] = int((hi[k] - lo[k]) / h) + 1
            total *= dims[k]
        if total <= max_cells:
            break
        h *= 1.5  # sparse scene (e.g. two particles far apart): coarser cells suffice
    ncell = dims[0] * dims[1] * dims[2]
    cell_of = np.empty(n, dtype=np.int64)
    count = np.zeros(ncell + 1, dtype=np.int64)
    for i in range(n):
        cx = min(int((x[i, 0] - lo[0]) / h), dims[0] - 1)
        cy = min(int((x[i, 1] - lo[1]) / h), dims[1] - 1)
        cz = min(int((x[i, 2] - lo[2]) / h), dims[2] - 1)
        c = (cz * dims[1] + cy) * dims[0] + cx
        cell_of[i] = c
        count[c + 1] += 1
    for c in range(ncell):
        count[c + 1] += count[c]
    start = count.copy()
    order = np.empty(n, dtype=np.int64)
    fill = count[:ncell].copy()
    for i in range(n):
        c = cell_of[i]
        order[fill[c]] = i
        fill[c] += 1
    return order, start, dims


@njit(cache=True)
def _pair(a: int, b: int, x, v, L, d, m, inertia, f, tq, dts, pp,
          hp_old, hv_old, cnt_old, hp_new, hv_new, cnt_new) -> int:
    """Evaluate one candidate pair (a < b); returns 1 if touching, -1 on slot overflow."""
    rx = x[a, 0] - x[b, 0]
    ry = x[a, 1] - x[b, 1]
    rz = x[a, 2] - x[b, 2]
    rmag = np.sqrt(rx * rx + ry * ry + rz * rz)
    if 0.5 * (d[a] + d[b]) - rmag <= 0.0:
        return 0
    hx = 0.0
    hy = 0.0
    hz = 0.0
    for k in range(cnt_old[a]):
        if hp_old[a, k] == b:
            hx = hv_old[a, k, 0]
            hy = hv_old[a, k, 1]
            hz = hv_old[a, k, 2]
            break
    ia = inertia[a]
    ib = inertia[b]
    res = pair_force(rx, ry, rz, rmag,
                     v[a, 0] - v[b, 0], v[a, 1] - v[b, 1], v[a, 2] - v[b, 2],
                     L[a, 0] / ia, L[a, 1] / ia, L[a, 2] / ia,
                     L[b, 0] / ib, L[b, 1] / ib, L[b, 2] / ib,
                     d[a], d[b], m[a], m[b], hx, hy, hz, dts,
                     pp[ESTAR], pp[GSTAR], pp[ALPHA], pp[B], pp[MU], pp[CED])
    f[a, 0] += res[0]
    f[a, 1] += res[1]
    f[a, 2] += res[2]
    f[b, 0] -= res[0]
    f[b, 1] -= res[1]
    f[b, 2] -= res[2]
    tq[a, 0] += res[3]
    tq[a, 1] += res[4]
    tq[a, 2] += res[5]
    tq[b, 0] += res[6]
    tq[b, 1] += res[7]
    tq[b, 2] += res[8]
    k = cnt_new[a]
    if k >= hp_new.shape[1]:
        return -1
    hp_new[a, k] = b
    hv_new[a, k, 0] = res[9]
    hv_new[a, k, 1] = res[10]
    hv_new[a, k, 2] = res[11]
    cnt_new[a] = k + 1
    return 1


@njit(cache=True)
def collide(x, v, L, d, m, inertia, f, tq, dts, pp, wp, planes,
            hp_old, hv_old, cnt_old, hp_new, hv_new, cnt_new, hw) -> int:
    """preInteraction + pair + wall interactions; returns the number of pair contacts.

    ``planes[p] = (nx, ny, nz, c)``: unit normal pointing into the domain and offset, so
    the signed distance of a centre is ``n.x - c``. Raises on history-slot overflow.
    """
    n = x.shape[0]
    f[:, :] = 0.0
    tq[:, :] = 0.0
    cnt_new[:] = 0
    ncontact = 0
    if n > 1:
        h = d.max() * (1.0 + 1e-12)
        order, start, dims = build_cells(x, h, max(8 * n, 1000))
        nx_, ny_, nz_ = dims[0], dims[1], dims[2]
        for cz in range(nz_):
            for cy in range(ny_):
                for cx in range(nx_):
                    c = (cz * ny_ + cy) * nx_ + cx
                    s0 = start[c]
                    s1 = start[c + 1]
                    if s0 == s1:
                        continue
                    for ii in range(s0, s1):
                        i = order[ii]
                        for jj in range(ii + 1, s1):
                            j = order[jj]
                            a = min(i, j)
                            b = max(i, j)
                            r = _pair(a, b, x, v, L, d, m, inertia, f, tq, dts, pp,
                                      hp_old, hv_old, cnt_old, hp_new, hv_new, cnt_new)
                            if r < 0:
                                raise RuntimeError("refdem: too many contacts per particle")
                            ncontact += r
                        for o in range(_FORWARD.shape[0]):
                            ex = cx + _FORWARD[o, 0]
                            ey = cy + _FORWARD[o, 1]
                            ez = cz + _FORWARD[o, 2]
                            if ex < 0 or ey < 0 or ez < 0 or ex >= nx_ or ey >= ny_ \
                                    or ez >= nz_:
                                continue
                            c2 = (ez * ny_ + ey) * nx_ + ex
                            for jj in range(start[c2], start[c2 + 1]):
                                j = order[jj]
                                a = min(i, j)
                                b = max(i, j)
                                r = _pair(a, b, x, v, L, d, m, inertia, f, tq, dts, pp,
                                          hp_old, hv_old, cnt_old, hp_new, hv_new,
                                          cnt_new)
                                if r < 0:
                                    raise RuntimeError(
                                        "refdem: too many contacts per particle")
                                ncontact += r
    cohesion = abs(wp[CED]) > VSMALL
    for i in range(n):
        r = d[i] / 2
        ii = inertia[i]
        for p in range(planes.shape[0]):
            pnx = planes[p, 0]
            pny = planes[p, 1]
            pnz = planes[p, 2]
            dist = pnx * x[i, 0] + pny * x[i, 1] + pnz * x[i, 2] - planes[p, 3]
            if abs(dist) < r:
                res = wall_force(dist * pnx, dist * pny, dist * pnz, abs(dist),
                                 v[i, 0], v[i, 1], v[i, 2],
                                 L[i, 0] / ii, L[i, 1] / ii, L[i, 2] / ii,
                                 r, m[i], hw[i, p, 0], hw[i, p, 1], hw[i, p, 2], dts,
                                 cohesion, wp[ESTAR], wp[GSTAR], wp[ALPHA], wp[B],
                                 wp[MU], wp[CED])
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
    return ncontact
