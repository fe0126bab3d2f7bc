"""The cloud's sub-cycles (:func:`.cloud.move_collide`) on numba's threads, to the bit.

Why threads: the cloud is ~2/3 of refdem's step on the paper bed and DPMFoam runs on two
ranks; the comparison of docs/refdem-cfd.md ("Speed") is on the same cores.

Why the care: a sum into shared memory (a cell's UTrans and UCoeff, a particle's force
from its pairs) depends on the order of its additions, and refdem's agreement with
DPMFoam (the collision traces at 1e-9, the bed's first steps) and its restarts are
stated for the serial loops. So each kernel does its independent work in parallel (a
particle's track, a pair's contact law, a particle's wall contacts) and keeps each
contribution; the contributions are then added in the serial loop's order: the cells'
sums serially (they are few per particle), each particle's pair forces on its own
thread in the order the serial ``collide`` adds them (the pairs where it is the second
particle, in list order, then its own). The results are those of :mod:`.cloud` on any
number of threads (tests/test_refdem_cfd.py checks serial, one and two threads).

The thread count is the cores this process may run on (``os.sched_getaffinity``), or
``NUMBA_NUM_THREADS`` when that is set; :func:`set_threads` changes it. numba's threading
layer is OpenMP (GNU libgomp, which the solver's Debian packages bring) with
``OMP_WAIT_POLICY=PASSIVE``, falling back to ``workqueue`` where libgomp is missing, unless
``NUMBA_THREADING_LAYER`` says otherwise. Measured on the bubbling bed (docs/refdem-cfd.md):
workqueue's two threads ran a track in 1.46-1.55x less wall than one where two processes
of one thread each lose nothing, and the whole step was 1.19-1.32x slower than under
OpenMP; OpenMP's default policy spins between regions (+35 % CPU, which on cores shared
with the solver runs is taken from them, as OpenBLAS's spinning was) for no wall gained
over PASSIVE. workqueue must not be entered from two threads at once (numba aborts the
process), and the local runner runs cases on threads (:mod:`dpmval.execution.local`):
callers hold :data:`LOCK` around the kernels, whichever layer runs them.
"""

from __future__ import annotations

import os
import threading

import numba
import numpy as np
from numba import prange

from dpmval.refdem.cells import build_list
from dpmval.refdem.cfd.cloud import track_one, wall_one
from dpmval.refdem.cfd.jit import njit
from dpmval.refdem.contact import ALPHA, CED, ESTAR, GSTAR, KEEP, MU, B, pair_force
from dpmval.refdem.integrate import n_sub_cycles

#: contributions (pieces with drag) a track keeps per particle and sub-cycle before it
#: is run again serially (a piece per maxCo fraction and per cell face crossed: ~4-5)
TRACK_SLOTS = 12

#: held while a kernel below runs: two beds stepping on two threads take turns (each
#: uses every core meanwhile)
LOCK = threading.Lock()

if "NUMBA_THREADING_LAYER" not in os.environ:
    # libgomp reads its policy when it is loaded, at numba's first parallel launch
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    numba.config.THREADING_LAYER = "default"  # type: ignore[attr-defined]
    numba.config.THREADING_LAYER_PRIORITY = ["omp", "workqueue", "tbb"]  # type: ignore[attr-defined]


def default_threads() -> int:
    """``NUMBA_NUM_THREADS`` if set, else the cores of this process's affinity mask
    (numba's own default counts every core of the machine)."""
    env = os.environ.get("NUMBA_NUM_THREADS")
    n = int(env) if env else len(os.sched_getaffinity(0))
    return max(1, min(n, numba.config.NUMBA_NUM_THREADS))  # type: ignore[attr-defined]


def set_threads(n: int | None = None) -> int:
    """numba's threads for the kernels below (``None``: :func:`default_threads`)."""
    top = numba.config.NUMBA_NUM_THREADS  # type: ignore[attr-defined]
    n = default_threads() if n is None else max(1, min(int(n), top))
    numba.set_num_threads(n)
    return n


@njit(cache=True, parallel=True)
def half_kick(v, L, f, tq, m, dts):
    """refdem's half kick (:func:`dpmval.refdem.integrate._half_kick`), per particle."""
    for i in prange(v.shape[0]):
        for k in range(3):
            v[i, k] += 0.5 * dts * f[i, k] / m[i]
            L[i, k] += 0.5 * dts * tq[i, k]


@njit(cache=True, parallel=True)
def moved_too_far(x, x_ref, skin):
    """:func:`dpmval.refdem.integrate._moved_too_far` as a count (no early exit)."""
    lim = (0.5 * skin) ** 2
    count = 0
    for i in prange(x.shape[0]):
        dx = x[i, 0] - x_ref[i, 0]
        dy = x[i, 1] - x_ref[i, 1]
        dz = x[i, 2] - x_ref[i, 2]
        if dx * dx + dy * dy + dz * dz > lim:
            count += 1
    return count > 0


@njit(cache=True, parallel=True)
def track(x, v, cell, m, d, rho, dts, max_co, lscale, lo, h, dims, uc, up, alpha, rhoc,
          muc, g, drag, gravity, coupled, patch_e, patch_mu, utrans, ucoeff, cellpoint,
          bufc, bufv, nbuf):
    """:func:`.cloud.track`: the tracks in parallel, their UTrans and UCoeff added after
    in particle order; a particle whose contributions outgrow its slots is tracked
    again, serially and in its turn, from where it started."""
    for i in prange(x.shape[0]):
        x0, x1, x2 = x[i, 0], x[i, 1], x[i, 2]
        v0, v1, v2 = v[i, 0], v[i, 1], v[i, 2]
        c0 = cell[i]
        nbuf[i] = track_one(i, x, v, cell, m, d, rho, dts, max_co, lscale, lo, h, dims, uc,
                            up, alpha, rhoc, muc, g, drag, gravity, coupled, patch_e,
                            patch_mu, utrans, ucoeff, cellpoint, False, bufc, bufv)
        if nbuf[i] < 0:
            x[i, 0], x[i, 1], x[i, 2] = x0, x1, x2
            v[i, 0], v[i, 1], v[i, 2] = v0, v1, v2
            cell[i] = c0
    for i in range(x.shape[0]):
        if nbuf[i] < 0:
            track_one(i, x, v, cell, m, d, rho, dts, max_co, lscale, lo, h, dims, uc, up,
                      alpha, rhoc, muc, g, drag, gravity, coupled, patch_e, patch_mu,
                      utrans, ucoeff, cellpoint, True, bufc, bufv)
            continue
        for s in range(nbuf[i]):
            c = bufc[i, s]
            utrans[c, 0] += bufv[i, s, 0]
            utrans[c, 1] += bufv[i, s, 1]
            utrans[c, 2] += bufv[i, s, 2]
            ucoeff[c] += bufv[i, s, 3]


@njit(cache=True)
def second_of(nb_start, nb_j):
    """The Verlet list by its second particle: for particle b, ``rev[rev_start[b]:
    rev_start[b + 1]]`` are the entries (a, b) with a < b, in list order."""
    n = nb_start.shape[0] - 1
    rev_start = np.zeros(n + 1, dtype=np.int64)
    for e in range(nb_j.shape[0]):
        rev_start[nb_j[e] + 1] += 1
    for b in range(n):
        rev_start[b + 1] += rev_start[b]
    fill = rev_start[:n].copy()
    rev = np.empty(nb_j.shape[0], dtype=np.int64)
    for e in range(nb_j.shape[0]):
        b = nb_j[e]
        rev[fill[b]] = e
        fill[b] += 1
    return rev_start, rev


@njit(cache=True, parallel=True)
def collide(x, v, L, d, m, inertia, f, tq, dts, pp, nb_start, nb_j, nb_h, nb_act,
            rev_start, rev, w, res):
    """The pair part of :func:`dpmval.refdem.cells.collide` (no wall planes: the bed's
    walls are :func:`.cloud.walls`): each pair's law in parallel into ``res``, then each
    particle's sums in the serial order. ``w`` and ``res`` are work arrays (n, 3) and
    (list length, 9)."""
    n = x.shape[0]
    estar = pp[ESTAR]
    gstar = pp[GSTAR]
    alpha = pp[ALPHA]
    b = pp[B]
    mu = pp[MU]
    ced = pp[CED]
    keep = pp[KEEP] > 0.5
    for i in prange(n):
        for k in range(3):
            w[i, k] = L[i, k] / inertia[i]
    for a in prange(n):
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
            r = pair_force(rx, ry, rz, rmag,
                           v[a, 0] - v[bb, 0], v[a, 1] - v[bb, 1], v[a, 2] - v[bb, 2],
                           w[a, 0], w[a, 1], w[a, 2], w[bb, 0], w[bb, 1], w[bb, 2],
                           d[a], d[bb], m[a], m[bb], hx, hy, hz, dts,
                           estar, gstar, alpha, b, mu, ced, keep)
            for k in range(9):
                res[e, k] = r[k]
            nb_h[e, 0] = r[9]
            nb_h[e, 1] = r[10]
            nb_h[e, 2] = r[11]
            nb_act[e] = True
    # serial collide: for a, for its entries e = (a, b): f[a] += F, f[b] -= F, tq[a] +=
    # Ta, tq[b] += Tb. Particle i's terms come first as b (a < i, in list order), then as a
    for i in prange(n):
        f0 = f1 = f2 = 0.0
        t0 = t1 = t2 = 0.0
        for q in range(rev_start[i], rev_start[i + 1]):
            e = rev[q]
            if nb_act[e]:
                f0 -= res[e, 0]
                f1 -= res[e, 1]
                f2 -= res[e, 2]
                t0 += res[e, 6]
                t1 += res[e, 7]
                t2 += res[e, 8]
        for e in range(nb_start[i], nb_start[i + 1]):
            if nb_act[e]:
                f0 += res[e, 0]
                f1 += res[e, 1]
                f2 += res[e, 2]
                t0 += res[e, 3]
                t1 += res[e, 4]
                t2 += res[e, 5]
        f[i, 0] = f0
        f[i, 1] = f1
        f[i, 2] = f2
        tq[i, 0] = t0
        tq[i, 1] = t1
        tq[i, 2] = t2


@njit(cache=True, parallel=True)
def walls(x, v, L, d, m, inertia, f, tq, dts, wp, planes, face_u, lo, h, dims, hw):
    """:func:`.cloud.walls`, per particle."""
    for i in prange(x.shape[0]):
        wall_one(i, x, v, L, d, m, inertia, f, tq, dts, wp, planes, face_u, lo, h, dims, hw)


@njit(cache=True)
def move_collide(dt, collisions, x, v, L, f, tq, cell, d, rho, m, inertia, pp, wp,
                 planes, face_u, hw, nb_start, nb_j, nb_h, nb_act, x_ref, skin, max_co,
                 lscale, lo, h, dims, uc, up, alpha, rhoc, muc, g, drag, gravity, coupled,
                 patch_e, patch_mu, utrans, ucoeff, cellpoint, bufc, bufv, nbuf):
    """:func:`.cloud.move_collide` with the kernels above; ``bufc``, ``bufv``, ``nbuf``
    the tracks' work arrays (n, TRACK_SLOTS), (n, TRACK_SLOTS, 4), (n,)."""
    n = x.shape[0]
    nsub = n_sub_cycles(v, L, d, rho, inertia, pp, wp, dt) if collisions else 1
    dts = dt / nsub if nsub > 1 else dt
    w = np.empty((n, 3))
    rev_start, rev = second_of(nb_start, nb_j)
    res = np.empty((nb_j.shape[0], 9))
    for _ in range(nsub):
        half_kick(v, L, f, tq, m, dts)
        track(x, v, cell, m, d, rho, dts, max_co, lscale, lo, h, dims, uc, up, alpha,
              rhoc, muc, g, drag, gravity, coupled, patch_e, patch_mu, utrans, ucoeff,
              cellpoint, bufc, bufv, nbuf)
        if collisions:
            if nb_start.shape[0] != n + 1 or moved_too_far(x, x_ref, skin):
                nb_start, nb_j, nb_h, nb_act = build_list(x, d, skin, nb_start, nb_j,
                                                          nb_h, nb_act)
                x_ref[:, :] = x
                rev_start, rev = second_of(nb_start, nb_j)
                res = np.empty((nb_j.shape[0], 9))
            collide(x, v, L, d, m, inertia, f, tq, dts, pp, nb_start, nb_j, nb_h, nb_act,
                    rev_start, rev, w, res)
            walls(x, v, L, d, m, inertia, f, tq, dts, wp, planes, face_u, lo, h, dims, hw)
        half_kick(v, L, f, tq, m, dts)
    return nb_start, nb_j, nb_h, nb_act, nsub
