"""Neighbour search (linked cells + Verlet list) and the collide() pass.

Cells are cubes of side ``max(d) + skin`` over the particles' bounding box, filled by a
counting sort (O(N)); every pair closer than ``(dA+dB)/2 + skin`` is found in the cell
itself or one of 13 "forward" neighbour cells and stored in a CSR Verlet list. The list
is rebuilt only when some particle has moved more than ``skin/2`` since the last build,
so no touching pair can be missing; per sub-cycle the cost is O(list length) = O(N).

Contact history follows OpenFOAM's collision records: one tangential-overlap vector per
touching pair (kept with the list entry of A < B; OpenFOAM keeps ``xi_AB`` and
``xi_BA = -xi_AB``, which is equivalent) and one per particle and wall plane. A record
not touched in a collide() is dropped (``collisionRecords().update()``), so a pair that
separates for a single sub-cycle starts again from zero. Only the order in which forces
are summed differs from OpenFOAM (round-off).
"""

from __future__ import annotations

import numpy as np

from dpmval.physics import VSMALL
from dpmval.refdem.contact import (
    ALPHA,
    CED,
    ESTAR,
    GSTAR,
    KEEP,
    MU,
    B,
    pair_force,
    wall_force,
)
from dpmval.refdem.jit import njit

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
def build_list(x, d, skin: float, old_start, old_j, old_h, old_act):
    """New Verlet list (start, j, h, act), carrying over the history of touching pairs."""
    n = x.shape[0]
    h = d.max() + skin
    order, start, dims = build_cells(x, h, max(8 * n, 1000))
    nx_, ny_, nz_ = dims[0], dims[1], dims[2]
    counts = np.zeros(n + 1, dtype=np.int64)
    for sweep in range(2):
        if sweep == 1:
            for i in range(n):
                counts[i + 1] += counts[i]
            nb_j = np.empty(counts[n], dtype=np.int64)
            fill = counts[:n].copy()
        for cz in range(nz_):
            for cy in range(ny_):
                for cx in range(nx_):
                    c = (cz * ny_ + cy) * nx_ + cx
                    s0 = start[c]
                    s1 = start[c + 1]
                    for ii in range(s0, s1):
                        i = order[ii]
                        for o in range(-1, _FORWARD.shape[0]):
                            if o < 0:
                                j0 = ii + 1
                                j1 = s1
                            else:
                                ex = cx + _FORWARD[o, 0]
                                ey = cy + _FORWARD[o, 1]
                                ez = cz + _FORWARD[o, 2]
                                if ex < 0 or ey < 0 or ez < 0 or ex >= nx_ or ey >= ny_ \
                                        or ez >= nz_:
                                    continue
                                c2 = (ez * ny_ + ey) * nx_ + ex
                                j0 = start[c2]
                                j1 = start[c2 + 1]
                            for jj in range(j0, j1):
                                j = order[jj]
                                rx = x[i, 0] - x[j, 0]
                                ry = x[i, 1] - x[j, 1]
                                rz = x[i, 2] - x[j, 2]
                                cut = 0.5 * (d[i] + d[j]) + skin
                                if rx * rx + ry * ry + rz * rz < cut * cut:
                                    a = min(i, j)
                                    if sweep == 0:
                                        counts[a + 1] += 1
                                    else:
                                        nb_j[fill[a]] = max(i, j)
                                        fill[a] += 1
    m = counts[n]
    nb_h = np.zeros((m, 3))
    nb_act = np.zeros(m, dtype=np.bool_)
    if old_start.shape[0] == n + 1:
        for i in range(n):
            for e in range(old_start[i], old_start[i + 1]):
                if not old_act[e]:
                    continue
                j = old_j[e]
                for k in range(counts[i], counts[i + 1]):
                    if nb_j[k] == j:
                        nb_h[k, 0] = old_h[e, 0]
                        nb_h[k, 1] = old_h[e, 1]
                        nb_h[k, 2] = old_h[e, 2]
                        nb_act[k] = True
                        break
    return counts, nb_j, nb_h, nb_act


@njit(cache=True)
def collide(x, v, L, d, m, inertia, f, tq, dts, pp, wp, planes,
            nb_start, nb_j, nb_h, nb_act, hw) -> int:
    """preInteraction, pair and wall interactions, record update; returns pair contacts.

    ``planes[p] = (nx, ny, nz, c)``: unit normal pointing into the domain and offset, so
    the signed distance of a centre is ``n.x - c``.
    """
    n = x.shape[0]
    f[:, :] = 0.0
    tq[:, :] = 0.0
    w = np.empty((n, 3))
    for i in range(n):
        for k in range(3):
            w[i, k] = L[i, k] / inertia[i]
    estar = pp[ESTAR]
    gstar = pp[GSTAR]
    alpha = pp[ALPHA]
    b = pp[B]
    mu = pp[MU]
    ced = pp[CED]
    keep = pp[KEEP] > 0.5
    wkeep = wp[KEEP] > 0.5
    ncontact = 0
    for a in range(n):
        xa0 = x[a, 0]
        xa1 = x[a, 1]
        xa2 = x[a, 2]
        for e in range(nb_start[a], nb_start[a + 1]):
            bb = nb_j[e]
            rx = xa0 - x[bb, 0]
            ry = xa1 - x[bb, 1]
            rz = xa2 - x[bb, 2]
            rmag = np.sqrt(rx * rx + ry * ry + rz * rz)
            if 0.5 * (d[a] + d[bb]) - rmag <= 0.0:
                nb_act[e] = False
                continue
            if nb_act[e]:
                hx = nb_h[e, 0]
                hy = nb_h[e, 1]
                hz = nb_h[e, 2]
            else:
                hx = 0.0
                hy = 0.0
                hz = 0.0
            res = pair_force(rx, ry, rz, rmag,
                             v[a, 0] - v[bb, 0], v[a, 1] - v[bb, 1], v[a, 2] - v[bb, 2],
                             w[a, 0], w[a, 1], w[a, 2], w[bb, 0], w[bb, 1], w[bb, 2],
                             d[a], d[bb], m[a], m[bb], hx, hy, hz, dts,
                             estar, gstar, alpha, b, mu, ced, keep)
            f[a, 0] += res[0]
            f[a, 1] += res[1]
            f[a, 2] += res[2]
            f[bb, 0] -= res[0]
            f[bb, 1] -= res[1]
            f[bb, 2] -= res[2]
            tq[a, 0] += res[3]
            tq[a, 1] += res[4]
            tq[a, 2] += res[5]
            tq[bb, 0] += res[6]
            tq[bb, 1] += res[7]
            tq[bb, 2] += res[8]
            nb_h[e, 0] = res[9]
            nb_h[e, 1] = res[10]
            nb_h[e, 2] = res[11]
            nb_act[e] = True
            ncontact += 1
    cohesion = abs(wp[CED]) > VSMALL
    for i in range(n):
        r = d[i] / 2
        for p in range(planes.shape[0]):
            pnx = planes[p, 0]
            pny = planes[p, 1]
            pnz = planes[p, 2]
            dist = pnx * x[i, 0] + pny * x[i, 1] + pnz * x[i, 2] - planes[p, 3]
            if abs(dist) < r:
                res = wall_force(dist * pnx, dist * pny, dist * pnz, abs(dist),
                                 v[i, 0], v[i, 1], v[i, 2], w[i, 0], w[i, 1], w[i, 2],
                                 r, m[i], hw[i, p, 0], hw[i, p, 1], hw[i, p, 2], dts,
                                 cohesion, wp[ESTAR], wp[GSTAR], wp[ALPHA], wp[B],
                                 wp[MU], wp[CED], wkeep)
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
