"""Settled packings for the bed scenes: pour a loose lattice into a box and let it settle.

DPMFoam needs hours to settle the Goldschmidt tutorial's lattice; refdem does it in
minutes of CPU in stages, because only the final positions matter:

1. *compaction*: a body-centred lattice (pitch 1.1 d, jittered by 0.04 d) falls under
   gravity with softer particles (``E/soft_factor``, longer sub-steps), strong normal
   damping and a linear "gas" drag towards zero velocity that removes kinetic energy;
2. *relaxation*: E raised tenfold per stage up to the real E (one jump would release the
   soft overlaps' energy at once), real nu and mu, finer sub-cycles
   (``relax_resolution_steps``: the impact-speed rule is too coarse for a loaded static
   bed, which then gains energy), light drag.

The box is a set of six walls (wallSpringSliderDashpot with the wall material).
:mod:`dpmval.refdem.packing_store` keeps each result under a content hash of its inputs
and of this module's source with everything it imports, so a packing is settled once and
reused instantly until that code changes (and not when only the storing changes).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from dpmval.errors import ParameterError
from dpmval.physics import alpha_from_restitution
from dpmval.refdem.contact import pair_material, wall_material
from dpmval.refdem.integrate import DemSystem, Material


def box_planes(box_min: Sequence[float], box_max: Sequence[float]) -> np.ndarray:
    """Six inward-facing planes (nx, ny, nz, c) of an axis-aligned box."""
    rows = []
    for k in range(3):
        n = [0.0, 0.0, 0.0]
        n[k] = 1.0
        rows.append(n + [float(box_min[k])])
        n = [0.0, 0.0, 0.0]
        n[k] = -1.0
        rows.append(n + [-float(box_max[k])])
    return np.array(rows)


def random_loose(n: int, d: float, box_min: Sequence[float], box_max: Sequence[float],
                 solid_fraction: float = 0.25,
                 rng: np.random.Generator | None = None) -> np.ndarray:
    """n non-overlapping centres placed uniformly at random (random sequential addition,
    linked cells of size d) in the box's x-y section, up to the height that holds them at
    ``solid_fraction`` (it may extend above box_max[2]). A pour from this start has no
    memory of a lattice: Ergun's constants are for random packings, and a compacted
    jittered lattice keeps its layers (the floor-up order of :func:`lattice`).
    ``solid_fraction`` must stay well below RSA's jamming limit (~0.38)."""
    if not 0 < solid_fraction <= 0.3:
        raise ParameterError("start_fraction", solid_fraction,
                             "a loose start, 0 < solid fraction <= 0.3")
    rng = rng or np.random.default_rng(0)
    r = 0.5 * d
    lo = np.asarray(box_min, float) + r * 1.001
    hi = np.asarray(box_max, float) - r * 1.001
    area = (box_max[0] - box_min[0]) * (box_max[1] - box_min[1])
    if np.any(hi[:2] <= lo[:2]):
        raise ParameterError("box_min", tuple(box_min), "a box wider than a diameter")
    height = n * math.pi * d**3 / 6 / (area * solid_fraction)
    top = lo[2] + height
    grid: dict[tuple[int, int, int], list[int]] = {}
    out = np.empty((n, 3))
    offsets = [(i, j, m) for i in (-1, 0, 1) for j in (-1, 0, 1) for m in (-1, 0, 1)]

    def free(c: np.ndarray, key: tuple[int, int, int]) -> bool:
        for o in offsets:
            near = grid.get((key[0] + o[0], key[1] + o[1], key[2] + o[2]))
            if near and np.any(((out[near] - c) ** 2).sum(axis=1) < d * d):
                return False
        return True

    k = tries = 0
    while k < n:
        if tries > 200 * n:
            raise ParameterError("start_fraction", solid_fraction,
                                 f"a fraction random addition reaches ({k} of {n} placed)")
        for c in rng.uniform((lo[0], lo[1], lo[2]), (hi[0], hi[1], top), (4096, 3)):
            tries += 1
            key = (int(c[0] // d), int(c[1] // d), int(c[2] // d))
            if free(c, key):
                out[k] = c
                grid.setdefault(key, []).append(k)
                k += 1
                if k == n:
                    break
    return out


def lattice(n: int, d: float, box_min: Sequence[float], box_max: Sequence[float],
            spacing: float = 1.01, jitter: float = 0.005,
            rng: np.random.Generator | None = None) -> np.ndarray:
    """n centres on a body-centred lattice (square layers of pitch ``spacing*d``, every
    other layer shifted by half a pitch, layers ``pitch/sqrt 2`` apart, solid fraction
    ~0.7/spacing^3) filling the box's x-y section from the floor up (z is up); it may
    extend above box_max[2]."""
    rng = rng or np.random.default_rng(0)
    s = spacing * d
    lo = np.asarray(box_min, float) + 0.5 * d * 1.001
    hi = np.asarray(box_max, float) - 0.5 * d * 1.001
    nx = int(math.floor((hi[0] - lo[0] - 0.5 * s) / s)) + 1
    ny = int(math.floor((hi[1] - lo[1] - 0.5 * s) / s)) + 1
    if nx < 1 or ny < 1 or hi[0] - lo[0] < 0.5 * s or hi[1] - lo[1] < 0.5 * s:
        raise ParameterError("box_min", tuple(box_min), "a box at least 1.5 diameters wide")
    ox = lo[0] + 0.5 * ((hi[0] - lo[0]) - (nx - 0.5) * s)
    oy = lo[1] + 0.5 * ((hi[1] - lo[1]) - (ny - 0.5) * s)
    k = np.arange(n)
    ix = k % nx
    iy = (k // nx) % ny
    iz = k // (nx * ny)
    shift = 0.5 * s * (iz % 2)
    x = np.stack([ox + ix * s + shift, oy + iy * s + shift, lo[2] + iz * s / math.sqrt(2)],
                 axis=1)
    x[:, :2] += rng.uniform(-jitter, jitter, (n, 2)) * d
    return x


@dataclass
class SettleLog:
    """Per-stage history: time, translational and rotational KE, sub-cycles per step."""

    t: np.ndarray
    ke: np.ndarray
    nsub: np.ndarray
    substeps: int
    seconds: float


def settle_packing(n: int, d: float, rho: float, box_min: Sequence[float],
                   box_max: Sequence[float], E: float = 1e8, nu: float = 0.35,
                   alpha: float = 0.02, mu: float = 0.1, *, wall_E: float = 1e8,
                   wall_nu: float = 0.23, wall_alpha: float = 0.01, wall_mu: float = 0.09,
                   g: float = 9.81, seed: int = 0, soft_factor: float = 100.0,
                   compaction_time: float = 0.25, relax_time: float = 0.03,
                   dt: float = 1e-4, collision_resolution_steps: int = 10,
                   relax_resolution_steps: int = 40,
                   spacing: float = 1.1, jitter: float = 0.04,
                   start: str = "lattice", start_fraction: float = 0.25,
                   compaction_drag_tau: float = 0.03,
                   ke_tol: float = 1e-9, log: Callable[[str], None] | None = None,
                   return_log: bool = False):
    """Positions (n, 3) of n spheres settled under gravity (-z) in the box.

    ``start``: ``lattice`` (the jittered body-centred lattice of :func:`lattice`) or
    ``random`` (:func:`random_loose` at ``start_fraction``: a random pour; its final solid
    fraction is set by the friction ``mu`` during the compaction).
    ``compaction_drag_tau`` (s): the linear drag of the compaction stage (terminal speed
    g tau; a taller random start needs a longer ``compaction_time`` or a larger tau).
    ``ke_tol`` (J per particle) ends the compaction early once the bed is quiet.
    With ``return_log`` also returns ``(system, [SettleLog, SettleLog])``.
    """
    rng = np.random.default_rng(seed)
    if start == "lattice":
        x0 = lattice(n, d, box_min, box_max, spacing=spacing, jitter=jitter, rng=rng)
    elif start == "random":
        x0 = random_loose(n, d, box_min, box_max, start_fraction, rng=rng)
    else:
        raise ParameterError("start", start, "lattice or random")
    planes = box_planes(box_min, box_max)[:5]  # open top: the lattice may stick out
    crs = float(collision_resolution_steps)
    relax_steps = float(relax_resolution_steps)

    def material(e_mod: float, a: float, wa: float, steps: float = crs) -> Material:
        return Material(np.array(pair_material(e_mod, nu, a, 1.5, mu, 0.0, steps)),
                        np.array(wall_material(e_mod, nu, wall_E * e_mod / E, wall_nu, wa,
                                               1.5, wall_mu, 0.0, steps)))

    damp = alpha_from_restitution(0.3)
    sysm = DemSystem(x=x0, v=np.zeros((n, 3)), omega=np.zeros((n, 3)), d=np.full(n, d),
                     rho=np.full(n, rho), material=material(E / soft_factor, damp, damp),
                     planes=planes, gravity=(0.0, 0.0, -g), drag_tau=compaction_drag_tau)
    logs = []
    t0 = time.perf_counter()
    chunk = 50
    ts, kes, nsubs = [], [], []
    while sysm.t < compaction_time:
        ke, ns = sysm.step(dt, chunk)
        ts.append(sysm.t)
        kes.append(ke[-1])
        nsubs.append(int(ns.max()))
        if log:
            log(f"compaction t={sysm.t:.3f}s KE/particle={ke[-1].sum() / n:.3e} J "
                f"subcycles={ns.max()}")
        if sysm.t > 0.05 and ke[-1].sum() / n < ke_tol:
            break
    sub1 = sysm.substeps
    logs.append(SettleLog(np.array(ts), np.array(kes), np.array(nsubs), sub1,
                          time.perf_counter() - t0))
    # relaxation: stiffen in steps of ~10x (a single jump releases the soft overlaps'
    # elastic energy at once and re-fluidises the bed), the last stage is the real E
    stages = []
    f = soft_factor / 10.0
    while f > 1.0:
        stages.append(f)
        f /= 10.0
    stages.append(1.0)
    x, v, om = sysm.x, sysm.v, sysm.omega_now
    t_now = sysm.t
    relaxed = sysm
    for factor in stages:
        t1 = time.perf_counter()
        relaxed = DemSystem(x=x, v=v, omega=om, d=sysm.d, rho=sysm.rho,
                            material=material(E / factor, max(alpha, damp),
                                              max(wall_alpha, damp), relax_steps),
                            planes=planes, gravity=(0.0, 0.0, -g), drag_tau=0.01)
        ts, kes, nsubs = [], [], []
        tr = 0.0
        while tr < relax_time / len(stages):
            ke, ns = relaxed.step(dt, chunk // 5)
            tr += chunk // 5 * dt
            ts.append(t_now + tr)
            kes.append(ke[-1])
            nsubs.append(int(ns.max()))
            if log:
                log(f"relaxation E/{factor:g} t={tr:.4f}s "
                    f"KE/particle={ke[-1].sum() / n:.3e} J subcycles={ns.max()}")
        t_now += tr
        logs.append(SettleLog(np.array(ts), np.array(kes), np.array(nsubs),
                              relaxed.substeps, time.perf_counter() - t1))
        x, v, om = relaxed.x, relaxed.v, relaxed.omega_now
    if return_log:
        return relaxed.x.copy(), (relaxed, logs)
    return relaxed.x.copy()


def bed_height(x: np.ndarray, d: float, top_fraction: float = 0.01) -> float:
    """Height of the bed surface: mean top of the highest ``top_fraction`` of particles."""
    z = np.sort(x[:, 2])[::-1]
    k = max(1, int(len(z) * top_fraction))
    return float(np.mean(z[:k]) + d / 2)


def packing_fraction(x: np.ndarray, d: float, box_min: Sequence[float],
                     box_max: Sequence[float], z_lo: float | None = None,
                     z_hi: float | None = None) -> float:
    """Solid fraction in a horizontal slab (default: 20%..80% of the bed height), counting
    each sphere's exact volume inside the slab (spherical caps)."""
    h = bed_height(x, d)
    z0 = box_min[2]
    z_lo = z0 + 0.2 * (h - z0) if z_lo is None else z_lo
    z_hi = z0 + 0.8 * (h - z0) if z_hi is None else z_hi
    r = d / 2

    def below(zc: np.ndarray, plane: float) -> np.ndarray:
        # volume of each sphere below the plane z = plane
        hgt = np.clip(plane - (zc - r), 0.0, 2 * r)
        return math.pi * hgt**2 * (3 * r - hgt) / 3

    vol = float(np.sum(below(x[:, 2], z_hi) - below(x[:, 2], z_lo)))
    area = (box_max[0] - box_min[0]) * (box_max[1] - box_min[1])
    return vol / (area * (z_hi - z_lo))
