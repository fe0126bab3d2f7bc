"""What one of DPMFoam's collision sub-cycles has to do, counted from the cell occupancy.

DPMFoam v1912's pair search (``PairCollision::realRealInteraction``,
``src/lagrangian/intermediate/submodels/Kinematic/CollisionModel/PairCollision/
PairCollision.C`` 76-121) visits, for every particle A of every cell, every particle of
each cell in that cell's direct interaction list (``dil``), copying that cell's occupancy
list first, then the other particles of A's own cell; each visit is an ``evaluatePair``
(a distance test, the spring-slider-dashpot only on contact). The ``dil`` of a cell holds
every higher-numbered cell whose bounding box meets the cell's own box grown by
``maxInteractionDistance`` (``InteractionLists.C`` 593-625): on a structured mesh whose
cells are larger than that distance, the cells of the 3x3x3 block around it (touching
ones), each unordered pair once. Pairs across a processor boundary are evaluated once on
each side (real against referred particles, ``realReferredInteraction``).

So the sub-cycle's pair work is a function of the per-cell particle counts the bed
reducer already stores at every snapshot (``reduced/snap/<t>.npz``: ``count``), and the
cost model of :mod:`dpmval.bench.bed_cost` fits the solver's own step times against it.
Pure functions of arrays: no I/O.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

# neighbour offsets (dz, dy, dx) of a structured hex mesh, each unordered pair once
_OFFSETS = [o for o in itertools.product((-1, 0, 1), repeat=3) if o > (0, 0, 0)]


@dataclass(frozen=True)
class PairWork:
    """One rank's share of a sub-cycle's pair search."""

    particles: float        # real particles on the rank
    pairs: float            # evaluatePair calls: same-cell + dil pairs (+ referred)
    list_copies: float      # (particle, dil cell) visits: one occupancy-list copy each


def pair_work(counts: np.ndarray, cells: tuple[int, int, int],
              rank_of_y: np.ndarray | None = None) -> list[PairWork]:
    """Per rank, the pair search's work for per-cell ``counts`` on a structured mesh.

    ``cells`` is (nx, ny, nz) in OpenFOAM's blockMesh order (x fastest: the bed's depth,
    width, height); ``rank_of_y`` the rank owning each y column (``simple (1 2 1)``
    splits the width), default one rank. A pair of cells on two ranks counts on both
    (each evaluates its real particles against the other's referred copies)."""
    nx, ny, nz = cells
    n = np.asarray(counts, float).reshape(nz, ny, nx)
    owner = (np.zeros(ny, int) if rank_of_y is None else np.asarray(rank_of_y, int))
    ranks = int(owner.max()) + 1
    own = np.broadcast_to(owner[None, :, None], n.shape)
    pairs = np.zeros(ranks)
    copies = np.zeros(ranks)
    parts = np.array([n[own == r].sum() for r in range(ranks)])
    same = n * (n - 1) / 2
    for r in range(ranks):
        pairs[r] += same[own == r].sum()
    for dz, dy, dx in _OFFSETS:
        a = n[max(0, -dz):nz - max(0, dz), max(0, -dy):ny - max(0, dy),
              max(0, -dx):nx - max(0, dx)]
        b = n[max(0, dz):nz - max(0, -dz) or None, max(0, dy):ny - max(0, -dy) or None,
              max(0, dx):nx - max(0, -dx) or None]
        ra = own[max(0, -dz):nz - max(0, dz), max(0, -dy):ny - max(0, dy),
                 max(0, -dx):nx - max(0, dx)]
        rb = own[max(0, dz):nz - max(0, -dz) or None, max(0, dy):ny - max(0, -dy) or None,
                 max(0, dx):nx - max(0, -dx) or None]
        ab = a * b
        for r in range(ranks):
            same_rank = (ra == r) & (rb == r)
            cross = (ra != rb) & ((ra == r) | (rb == r))
            pairs[r] += ab[same_rank].sum() + ab[cross].sum()
            # the lower-numbered cell of the pair holds the other in its dil
            copies[r] += a[same_rank].sum() + np.where(ra == r, a, b)[cross].sum()
    return [PairWork(float(parts[r]), float(pairs[r]), float(copies[r]))
            for r in range(ranks)]


def contact_time_min(radius_eff: float, density: float, e_star: float, speed_max: float,
                     resolution_steps: int) -> float:
    """DPMFoam's collision step: the Hertz contact time at the fastest particle's speed
    over ``collisionResolutionSteps`` (``PairSpringSliderDashpot::nSubCycles``, 5.429675 =
    pi^(7/5) (5/4)^(2/5))."""
    return (5.429675 * radius_eff * (density / (e_star * np.sqrt(speed_max))) ** 0.4
            / resolution_steps)


def sub_cycles_per_second(dt: float, tau: float) -> float:
    """Collision sub-cycles per simulated second: ceil(dt / tau) per gas step of ``dt``;
    1/tau when dt is a multiple of tau, up to twice that when dt is just over one."""
    return float(np.ceil(dt / tau - 1e-12)) / dt
