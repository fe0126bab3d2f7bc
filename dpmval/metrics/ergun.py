"""Pressure drop through a bed: Ergun's equation (paper Eq. 41), the bed weight (Eq. 40),
the steady mean of a pressure-drop trace, the measured voidage of a packing and the
minimum fluidization velocity where the curves meet. Pure functions, SI units.

Voidage naming. The paper calls ε_i = 0.31331 the "particle volume fraction", yet uses
(1 - ε_i) as the solids fraction in Eq. 40 and ε_i³ as the voidage in Eq. 41. Here
``voidage`` is always the GAS volume fraction ε (DPMFoam's ``alpha.air``), so

- Eq. 40: Δp_max = h (1 - ε) (ρ_p - ρ_f) g      (1 - ε: solids fraction)
- Eq. 41: Δp / h = 150 (1-ε)²/ε³ μU/d² + 1.75 (1-ε)/ε³ ρ_f U²/d   (ε³: voidage cubed)

with U the superficial gas velocity and h the bed height. For a packed bed h(1 - ε) is the
solids volume per bed area, N V_p / A, so Eq. 40 is the buoyant weight of the particles per
area and does not depend on how the voidage and the height are split.

DPMFoam specifics (OpenFOAM v1912 ``DPMFoam``, checked in its source):

- ``p`` is kinematic (p/ρ_f) and includes the gas hydrostatic head: ``phicForces`` carries
  ``rAUcf*(g & Sf)``, so the steady bottom-minus-top Δp is ρ_f g H_column plus the drag.
  :func:`gas_head` is subtracted from the measured Δp (about 1.8 Pa for a 0.15 m column,
  5.3 Pa for the paper's 0.45 m one, against a bed weight of about 2.2 kPa there: ≤ 0.25 %,
  but not zero, so it is removed rather than ignored).
- The particles feel no pressure-gradient (buoyancy) force unless one is configured, so a
  fluidized DPMFoam bed carries N m_p g, not N m_p g (1 - ρ_f/ρ_p); the difference is
  ρ_f/ρ_p = 0.05 % for glass in air. :func:`bed_weight_dp` takes ``buoyancy`` to choose.
- ``ErgunWenYuDrag`` below α = 0.8 is Ergun's correlation per particle (with the
  interstitial slip velocity and the cell's α); summed over a uniform bed it is exactly
  Eq. 41 with ε = α.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np

from dpmval.metrics.bed import BATCH_S, MIN_WINDOW_S

G = 9.81


# --------------------------------------------------------------------------- formulas


def ergun_dp_per_height(u: float | np.ndarray, voidage: float, d: float, mu: float,
                        rho_f: float) -> float | np.ndarray:
    """Eq. 41: Δp/h [Pa/m] at superficial velocity ``u`` through a bed of gas fraction
    ``voidage`` (ε, NOT the solids fraction) of spheres of diameter ``d``."""
    if not 0 < voidage < 1:
        raise ValueError(f"voidage (gas volume fraction) must be in (0, 1), got {voidage}")
    eps = voidage
    u = np.asarray(u, dtype=float)
    out = (150.0 * (1 - eps) ** 2 / eps**3 * mu * u / d**2
           + 1.75 * (1 - eps) / eps**3 * rho_f * u * np.abs(u) / d)
    return float(out) if out.ndim == 0 else out


def ergun_dp(u: float | np.ndarray, voidage: float, height: float, d: float, mu: float,
             rho_f: float) -> float | np.ndarray:
    """Eq. 41 times the bed height: the Ergun pressure drop [Pa]."""
    return ergun_dp_per_height(u, voidage, d, mu, rho_f) * height


def bed_weight_dp(height: float, voidage: float, rho_p: float, rho_f: float,
                  g: float = G, buoyancy: bool = True) -> float:
    """Eq. 40: Δp_max = h (1 - ε)(ρ_p - ρ_f) g, ``voidage`` = ε the gas fraction, so
    (1 - ε) is the solids fraction. ``buoyancy=False`` drops ρ_f (DPMFoam's balance)."""
    if not 0 <= voidage < 1:
        raise ValueError(f"voidage (gas volume fraction) must be in [0, 1), got {voidage}")
    return height * (1 - voidage) * (rho_p - (rho_f if buoyancy else 0.0)) * g


def bed_weight_dp_from_particles(n_particles: int, d: float, area: float, rho_p: float,
                                 rho_f: float, g: float = G, buoyancy: bool = True) -> float:
    """Eq. 40 written with the solids inventory: N (π d³/6) (ρ_p - ρ_f) g / A [Pa]."""
    return bed_weight_dp(n_particles * sphere_volume(d) / area, 0.0, rho_p, rho_f, g,
                         buoyancy)


def gas_head(rho_f: float, column_height: float, g: float = G) -> float:
    """ρ_f g H [Pa]: the gas hydrostatic head included in DPMFoam's p between inlet and top."""
    return rho_f * g * column_height


def umf_ergun(voidage: float, d: float, mu: float, rho_f: float, rho_p: float,
              g: float = G, buoyancy: bool = True) -> float:
    """The superficial velocity where Eq. 41 meets Eq. 40 (both per bed height):
    1.75 (1-ε)/ε³ ρ_f/d U² + 150 (1-ε)²/ε³ μ/d² U = (1-ε)(ρ_p - ρ_f) g."""
    eps = voidage
    a = 1.75 * (1 - eps) / eps**3 * rho_f / d
    b = 150.0 * (1 - eps) ** 2 / eps**3 * mu / d**2
    c = bed_weight_dp(1.0, eps, rho_p, rho_f, g, buoyancy)
    return (-b + math.sqrt(b * b + 4 * a * c)) / (2 * a)


def sphere_volume(d: float) -> float:
    return math.pi * d**3 / 6.0


# --------------------------------------------------------------------------- packing


def _sphere_volume_below(z_centre: np.ndarray, r: float, z: float) -> np.ndarray:
    """Volume of each sphere (centre height z_centre, radius r) below the plane z."""
    h = np.clip(z - (z_centre - r), 0.0, 2 * r)  # height of the cap below the plane
    return math.pi * h * h * (3 * r - h) / 3.0


def solids_profile(z_centres: np.ndarray, d: float, area: float, edges: np.ndarray
                   ) -> np.ndarray:
    """Exact solids volume fraction of horizontal slabs between ``edges`` (sphere caps)."""
    r = d / 2
    below = np.array([_sphere_volume_below(z_centres, r, z).sum() for z in edges])
    return np.diff(below) / (area * np.diff(edges))


@dataclass(frozen=True)
class PackedBed:
    """What Eq. 40/41 need from a packing: voidage, bed height, solids per area."""

    voidage: float          # gas fraction of the bulk slab
    height: float           # equivalent bed height N V_p / (A (1 - voidage)) [m]
    solids_per_area: float  # N V_p / A [m]
    slab_low: float         # the slab the voidage was measured in [m]
    slab_high: float
    top: float              # 99th percentile of the centre heights plus a radius [m]
    n_particles: int

    def as_dict(self) -> dict:
        return asdict(self)


def packed_bed(positions: np.ndarray, d: float, area: float, margin: float = 3.0
               ) -> PackedBed:
    """Measure the voidage of a settled packing: the exact solids fraction (sphere caps) of
    the slab from ``margin`` d above the floor to ``margin`` d below the top surface (the
    99th-percentile centre height plus a radius), away from the floor's ordered layer and
    the loose surface. The bed height is then the one that holds all N particles at that
    voidage, h = N V_p / (A (1 - ε)), so Eq. 40 with (h, ε) is exactly the bed weight."""
    z = np.asarray(positions, dtype=float)[:, 2]
    n = len(z)
    top = float(np.percentile(z, 99)) + d / 2
    low, high = margin * d, top - margin * d
    if high - low < 2 * d:  # a very shallow bed: use the middle half
        low, high = 0.25 * top, 0.75 * top
    solids = float(solids_profile(z, d, area, np.array([low, high]))[0])
    per_area = n * sphere_volume(d) / area
    voidage = 1.0 - solids
    return PackedBed(voidage=voidage, height=per_area / solids, solids_per_area=per_area,
                     slab_low=low, slab_high=high, top=top, n_particles=n)


# --------------------------------------------------------------------------- steady mean


@dataclass(frozen=True)
class SteadyMean:
    mean: float
    std: float        # standard deviation of the samples in the window
    sem: float        # standard error of the mean from batch means (autocorrelation-aware)
    start: float      # window [start, end] in the trace's time
    end: float
    n: int
    method: str

    def as_dict(self) -> dict:
        return asdict(self)


def mser_truncation(x: np.ndarray, batch: int = 5, max_fraction: float = 0.5) -> int:
    """MSER-m (White 1997): the number of leading samples to drop as the initial transient,
    the d (a multiple of ``batch``, at most ``max_fraction`` of the record) that minimises
    the marginal standard error Σ_{i>d} (x_i - mean_d)² / (n - d)² of batch means."""
    x = np.asarray(x, dtype=float)
    nb = len(x) // batch
    if nb < 4:
        return 0
    means = x[len(x) - nb * batch:].reshape(nb, batch).mean(axis=1)
    offset = len(x) - nb * batch
    best, best_k = math.inf, 0
    for k in range(int(nb * max_fraction) + 1):
        tail = means[k:]
        score = float(((tail - tail.mean()) ** 2).sum()) / len(tail) ** 2
        if score < best:
            best, best_k = score, k
    return offset + best_k * batch


def batch_sem(x: np.ndarray, n_batches: int = 10) -> float:
    """Standard error of the mean from ``n_batches`` non-overlapping batch means."""
    x = np.asarray(x, dtype=float)
    m = len(x) // n_batches
    if m < 1 or n_batches < 2:
        return float("nan")
    means = x[len(x) - m * n_batches:].reshape(n_batches, m).mean(axis=1)
    return float(means.std(ddof=1) / math.sqrt(n_batches))


def steady_mean(t: Sequence[float], x: Sequence[float], *, min_start: float = 0.0,
                batch: int = 5, max_fraction: float = 0.5, mser: bool = True) -> SteadyMean:
    """Window mean of a trace after its transient. Samples before ``min_start`` (a known
    start-up, e.g. the bed lifting off) are dropped first; then MSER-``batch`` picks the
    truncation within the first ``max_fraction`` of what remains; the window runs from
    there to the end. Reports mean, std of the samples, batch-means SEM and the window.

    ``mser=False`` keeps everything after ``min_start``: for a cyclic signal (a slugging
    bed) MSER truncates to whichever phase of the cycle has the least spread, which
    biases the mean; there the start-up is the only thing to drop."""
    ta = np.asarray(t, dtype=float)
    xa = np.asarray(x, dtype=float)
    keep = ta >= min_start
    if keep.sum() < 2:
        raise ValueError(f"fewer than 2 samples after min_start = {min_start} s "
                         f"(trace ends at {ta[-1] if len(ta) else 'n/a'} s)")
    ta, xa = ta[keep], xa[keep]
    d = mser_truncation(xa, batch=batch, max_fraction=max_fraction) if mser else 0
    tw, xw = ta[d:], xa[d:]
    method = (f"drop t < {min_start:g} s, then MSER-{batch} truncation "
              f"(<= {max_fraction:.0%} of the rest) -> window to the end" if mser else
              f"drop t < {min_start:g} s (start-up) -> window to the end, no MSER")
    return SteadyMean(mean=float(xw.mean()), std=float(xw.std(ddof=1)) if len(xw) > 1 else 0.0,
                      sem=batch_sem(xw), start=float(tw[0]), end=float(tw[-1]), n=len(xw),
                      method=method)


# --------------------------------------------------------------------------- Umf


def umf_from_points(u: Sequence[float], dp: Sequence[float], packed: Sequence[bool],
                    plateau: float) -> float:
    """Where the simulated packed-bed curve meets the plateau: fit Δp = a U + b U² (through
    the origin, least squares) to the packed points and solve a U + b U² = ``plateau``
    (the mean fluidized Δp, or the bed weight). NaN with fewer than two packed points."""
    ua = np.asarray(u, dtype=float)
    dpa = np.asarray(dp, dtype=float)
    mask = np.asarray(packed, dtype=bool)
    if mask.sum() < 2 or not np.isfinite(plateau):
        return float("nan")
    A = np.column_stack([ua[mask], ua[mask] ** 2])
    (a, b), *_ = np.linalg.lstsq(A, dpa[mask], rcond=None)
    if abs(b) < 1e-12:
        return float(plateau / a)
    disc = a * a + 4 * b * plateau
    if disc < 0:
        return float("nan")
    return float((-a + math.sqrt(disc)) / (2 * b))


def relative_error(value: float, reference: float) -> float:
    return (value - reference) / reference


# --------------------------------------------------------------------------- DPMFoam's alpha


def ergun_wenyu_dp_per_height(u: float, alpha: float | np.ndarray, d: float, mu: float,
                              rho_f: float) -> float | np.ndarray:
    """Δp/h [Pa/m] of DPMFoam's ``ErgunWenYuDrag`` in a uniform bed of gas fraction
    ``alpha`` at superficial velocity ``u`` (particles at rest): Eq. 41 below alpha = 0.8,
    Wen & Yu above (OpenFOAM v1912 ``ErgunWenYuDragForce::calcCoupled``: force per
    particle V_p * coef * u/alpha, summed over (1 - alpha)/V_p particles per volume)."""
    a = np.asarray(alpha, dtype=float)
    a_safe = np.clip(a, 1e-6, 1.0)
    ergun = (150.0 * (1 - a_safe) ** 2 / a_safe**3 * mu * u / d**2
             + 1.75 * (1 - a_safe) / a_safe**3 * rho_f * u * abs(u) / d)
    re_s = rho_f * abs(u) * d / mu               # alpha * Re (superficial)
    cdre = np.where(re_s > 1000.0, 0.44 * re_s, 24.0 * (1 + 0.15 * re_s**0.687))
    wenyu = (1 - a_safe) * 0.75 * cdre * mu * a_safe**-2.65 / (a_safe * d**2) * u / a_safe
    out = np.where(a_safe < 0.8, ergun, wenyu)
    return float(out) if out.ndim == 0 else out


def cell_alpha(positions: np.ndarray, d: float, box_min: Sequence[float],
               box_max: Sequence[float], cells: Sequence[int]) -> np.ndarray:
    """DPMFoam's gas fraction on a uniform (nx, ny, nz) hex mesh: ``alpha.air = 1 - theta``
    with ``KinematicCloud::theta`` putting each particle's whole volume in the cell that
    holds its centre. Returns alpha indexed [iz, iy, ix]."""
    x = np.asarray(positions, dtype=float)
    lo, hi, n = np.asarray(box_min, float), np.asarray(box_max, float), np.asarray(cells)
    idx = np.clip(((x - lo) / (hi - lo) * n).astype(int), 0, n - 1)
    theta = np.zeros((n[2], n[1], n[0]))
    np.add.at(theta, (idx[:, 2], idx[:, 1], idx[:, 0]), sphere_volume(d))
    theta /= float(np.prod((hi - lo) / n))
    return 1.0 - theta


@dataclass(frozen=True)
class CellVoidage:
    """DPMFoam's own voidage of a packing and Eq. 41 evaluated with it."""

    alpha_mean: float       # mean alpha over the bed cells (the bulk layers)
    height_mean: float      # N V_p / (A (1 - alpha_mean))
    layers_low: int         # bulk layers used for the mean [layers_low, layers_high)
    layers_high: int
    alpha_layers: tuple[float, ...]   # layer means, bottom up, up to the bed surface
    alpha_cell_std: float   # cell-to-cell std of alpha in the bulk layers
    dz: float

    def as_dict(self) -> dict:
        return asdict(self)


def cell_voidage(alpha: np.ndarray, dz: float, solids_per_area: float, slab_low: float,
                 slab_high: float, empty: float = 0.999) -> CellVoidage:
    """Mean alpha over the cell layers lying inside the geometric slab [slab_low,
    slab_high] (at least one layer: the one holding the slab's middle), and the layer
    means up to the last layer holding particles."""
    layer = alpha.mean(axis=(1, 2))
    lo = int(math.ceil(slab_low / dz - 1e-9))
    hi = int(math.floor(slab_high / dz + 1e-9))
    if hi <= lo:
        lo = int(0.5 * (slab_low + slab_high) / dz)
        hi = lo + 1
    filled = np.flatnonzero(layer < empty)
    top = int(filled[-1]) + 1 if filled.size else 0
    bulk = alpha[lo:hi]
    am = float(bulk.mean())
    return CellVoidage(alpha_mean=am, height_mean=solids_per_area / (1 - am),
                       layers_low=lo, layers_high=hi,
                       alpha_layers=tuple(float(v) for v in layer[:top]),
                       alpha_cell_std=float(bulk.std()), dz=dz)


def ergun_layers_dp(u: float, alpha_layers: Sequence[float], dz: float, d: float,
                    mu: float, rho_f: float, empty: float = 0.999) -> float:
    """Σ over cell layers of DPMFoam's drag law (Eq. 41 below alpha = 0.8) at each layer's
    mean alpha, times the layer height: the bed's Δp if the gas crossed every layer with
    the same superficial velocity ``u`` (no channelling between the cells of a layer)."""
    a = np.asarray(alpha_layers, dtype=float)
    a = a[a < empty]
    return float(np.sum(ergun_wenyu_dp_per_height(u, a, d, mu, rho_f)) * dz) if a.size else 0.0


# --------------------------------------------------------------------------- packing order


def coordination(positions: np.ndarray, d: float, gap: float = 0.01) -> np.ndarray:
    """Contacts per particle: neighbours closer than (1 + ``gap``) d (a settled packing's
    contacts overlap by ~1e-3 d at E = 1e8; 1 % takes in the near-contacts too)."""
    from scipy.spatial import cKDTree  # heavy (~0.5 s): only the packing metrics need it

    x = np.asarray(positions, dtype=float)
    pairs = cKDTree(x).query_pairs((1 + gap) * d, output_type="ndarray")
    return np.bincount(pairs.ravel(), minlength=len(x))


def bond_order(positions: np.ndarray, d: float, degree: int = 6, cutoff: float = 1.2
               ) -> float:
    """Steinhardt's global bond-orientational order Q_l over every bond (centres closer
    than ``cutoff`` d): Q_l = sqrt(4π/(2l+1) Σ_m |<Y_lm>|²), the harmonics averaged over
    all bonds. Crystals keep it large (Q6: fcc 0.575, bcc 0.511, simple cubic 0.354)
    whatever their size; a random packing's bonds point everywhere and Q6 falls towards
    0 as 1/sqrt(bonds) (~0.02 for 10^4 bonds). Near-wall order (layers on flat walls)
    adds a little: compare packings in the same box."""
    from scipy.spatial import cKDTree  # heavy (~0.5 s): only the packing metrics need it
    from scipy.special import sph_harm_y  # heavy, the same

    x = np.asarray(positions, dtype=float)
    pairs = cKDTree(x).query_pairs(cutoff * d, output_type="ndarray")
    if not len(pairs):
        return float("nan")
    b = x[pairs[:, 1]] - x[pairs[:, 0]]
    polar = np.arccos(np.clip(b[:, 2] / np.linalg.norm(b, axis=1), -1.0, 1.0))
    azimuth = np.arctan2(b[:, 1], b[:, 0])
    q2 = sum(abs(np.mean(sph_harm_y(degree, m, polar, azimuth))) ** 2
             for m in range(-degree, degree + 1))
    return float(math.sqrt(4 * math.pi / (2 * degree + 1) * q2))


def packing_summary(positions: np.ndarray, d: float, area: float, bed_height: float
                    ) -> dict[str, float]:
    """What says how close a packing is to the paper's bed and that it is random: the
    solid fraction over ``bed_height`` (the paper's 24750 particles in 150 mm: 0.600),
    the bulk slab's (:func:`packed_bed`), the height that holds the bed at that bulk
    fraction, the contacts per particle (mean and spread) and Q6 (:func:`bond_order`)."""
    pb = packed_bed(positions, d, area)
    z = coordination(positions, d)
    return {"solid_fraction_over_bed_height": pb.solids_per_area / bed_height,
            "bed_height_ref_m": bed_height,
            "solid_fraction_bulk": 1 - pb.voidage, "equivalent_height_m": pb.height,
            "coordination_mean": float(z.mean()), "coordination_std": float(z.std()),
            "q6": bond_order(positions, d)}


# --------------------------------------------------------------------------- wall channels


@dataclass(frozen=True)
class FlowSplit:
    """The solved gas flux through the bed's columns: superficial velocity alpha U_z of
    the wall columns (the cells touching the side walls) against the core's, averaged
    over the bulk layers [layers_low, layers_high) and the depth."""

    u_inlet: float
    wall: float             # mean alpha U_z of the two wall columns [m/s]
    core: float             # ... of every other column
    wall_over_core: float
    layer_mean: float       # alpha U_z over the whole layer (= u_inlet if the cell
                            # values carry the face flux)
    alpha_wall: float
    alpha_core: float
    columns: tuple[float, ...]  # alpha U_z per column across the width

    def as_dict(self) -> dict:
        return asdict(self)


def flow_split(alpha: np.ndarray, u_z: np.ndarray, layers_low: int, layers_high: int,
               u_inlet: float) -> FlowSplit:
    """``alpha`` and ``u_z`` indexed [iz, iy, ix] (:func:`cell_alpha`'s order; blockMesh's
    cell order reshaped). Needs at least 3 columns across the width."""
    a = np.asarray(alpha, dtype=float)[layers_low:layers_high]
    s = a * np.asarray(u_z, dtype=float)[layers_low:layers_high]
    cols = s.mean(axis=(0, 2))
    acols = a.mean(axis=(0, 2))
    if len(cols) < 3:
        raise ValueError(f"need >= 3 columns across the width, got {len(cols)}")
    wall, core = float(cols[[0, -1]].mean()), float(cols[1:-1].mean())
    return FlowSplit(u_inlet=float(u_inlet), wall=wall, core=core,
                     wall_over_core=wall / core if core else float("nan"),
                     layer_mean=float(cols.mean()), alpha_wall=float(acols[[0, -1]].mean()),
                     alpha_core=float(acols[1:-1].mean()),
                     columns=tuple(float(v) for v in cols))


# --------------------------------------------------------------------------- fluidized window


@dataclass(frozen=True)
class WindowBalance:
    """The vertical momentum balance of a bed over a window: the gas Δp (drag per area)
    against the bed weight, with the particles' momentum change over the window removed
    (Δp A = W + dP_z/dt, so ``dp_corrected`` = Δp - ΔP_z / (A T) is what a window long
    enough for the bed's oscillations to average out would give).

    Two standard errors: ``dp_sem`` of the raw mean, and ``dp_corrected_sem`` of the
    corrected one, from batch means that are each corrected by their own batch's momentum
    change. The corrected mean is what a window is judged on, so its own SEM is what says
    whether the window is long enough: the momentum change is a control variate that
    removes the bubble eruptions which dominate the raw batch means. Its batches are
    ``batch_s`` long and it is NaN (the window undecided) below ``min_window_s``."""

    start: float
    end: float
    n: int
    dp_mean: float           # [Pa]
    dp_std: float
    dp_sem: float            # batch means
    dp_inertia: float        # ΔP_z / (A T) [Pa]
    dp_corrected: float
    dp_corrected_sem: float  # batch means, each less its own batch's momentum change
    weight: float            # bed weight per area (Eq. 40 as DPMFoam balances it) [Pa]
    dp_over_weight: float
    dp_corrected_over_weight: float
    sem_over_weight: float
    corrected_sem_over_weight: float


def corrected_batch_sem(t: np.ndarray, x: np.ndarray, t_momentum: np.ndarray,
                        momentum_z: np.ndarray, area: float, batch_s: float = BATCH_S,
                        min_window_s: float = MIN_WINDOW_S) -> float:
    """SEM of the momentum-corrected mean: batches of ``batch_s`` (equal sample counts),
    each batch's mean less ΔP_z / (A T_batch) over its own span (the batch's first sample
    to the next batch's first; the last to the window's last sample), momentum
    interpolated to the edges. NaN where the momentum does not cover the samples, or the
    window is shorter than ``min_window_s``: batches shorter than a bubble cycle scatter
    less than the window mean does (measured on the reference run: ten 55 ms batches gave
    2.8 % of W at 1.55 s; at 2.13 s 0.11 s batches give 4.4 %, 0.25 s 4.1 %; two 0.5 s
    batches are too few to say), as in Tables 4-5."""
    span = float(t[-1] - t[0]) if len(t) > 1 else 0.0
    if span < min_window_s - 1e-9:
        return float("nan")
    n_batches = max(int(span / batch_s + 1e-9), 1)
    m = len(x) // n_batches
    if m < 2 or n_batches < 2 or len(t_momentum) < 2:
        return float("nan")
    if t_momentum[0] > t[0] + 1e-9 or t_momentum[-1] < t[-1] - 1e-9:
        return float("nan")
    off = len(x) - m * n_batches
    tb, xb = t[off:], x[off:]
    edges = np.append(tb[::m][:n_batches], tb[-1])
    pz = np.interp(edges, t_momentum, momentum_z)
    means = xb.reshape(n_batches, m).mean(axis=1) - np.diff(pz) / (area * np.diff(edges))
    return float(means.std(ddof=1) / math.sqrt(n_batches))


def window_balance(t: Sequence[float], dp: Sequence[float], t_momentum: Sequence[float],
                   momentum_z: Sequence[float], area: float, weight: float, start: float,
                   end: float, n_batches: int = 10, batch_s: float = BATCH_S,
                   min_window_s: float = MIN_WINDOW_S) -> WindowBalance:
    """Δp mean ± SEM (``n_batches`` batch means) over the samples in [start, end], and the
    momentum-change correction from the particles' vertical momentum interpolated to the
    window's ends (NaN without two momentum samples covering it)."""
    ta = np.asarray(t, dtype=float)
    x = np.asarray(dp, dtype=float)
    sel = (ta >= start) & (ta <= end)
    if sel.sum() < 2 * n_batches:
        raise ValueError(f"{int(sel.sum())} samples in {start:g}..{end:g} s; need "
                         f">= {2 * n_batches}")
    tw, xw = ta[sel], x[sel]
    tm = np.asarray(t_momentum, dtype=float)
    pz = np.asarray(momentum_z, dtype=float)
    t0, t1 = float(tw[0]), float(tw[-1])
    inertia = float("nan")
    if len(tm) >= 2 and tm[0] <= t0 + 1e-9 and tm[-1] >= t1 - 1e-9:
        p0, p1 = np.interp([t0, t1], tm, pz)
        inertia = float((p1 - p0) / (area * (t1 - t0)))
    mean = float(xw.mean())
    corrected = mean - inertia if math.isfinite(inertia) else float("nan")
    sem = batch_sem(xw, n_batches)
    sem_c = (corrected_batch_sem(tw, xw, tm, pz, area, batch_s, min_window_s)
             if math.isfinite(inertia) else float("nan"))
    return WindowBalance(start=t0, end=t1, n=int(len(xw)), dp_mean=mean,
                         dp_std=float(xw.std(ddof=1)), dp_sem=sem, dp_inertia=inertia,
                         dp_corrected=corrected, dp_corrected_sem=sem_c, weight=weight,
                         dp_over_weight=mean / weight,
                         dp_corrected_over_weight=corrected / weight,
                         sem_over_weight=sem / weight,
                         corrected_sem_over_weight=sem_c / weight)

# -- which law a point is held to, and a fluidized window's verdict -----------------------

def check_range(u_over_umf: float | Sequence[float] | np.ndarray, ergun_below: float,
                weight_above: float) -> np.ndarray:
    """Which check each velocity is held to: ``"ergun"`` (Eq. 41) below ``ergun_below``
    Umf, ``"weight"`` (Eq. 40) above ``weight_above`` Umf, ``""`` in between, around
    fluidisation, where neither law describes the bed."""
    u = np.asarray(u_over_umf, dtype=float)
    return np.where(u < ergun_below, "ergun", np.where(u > weight_above, "weight", ""))


def window_verdict(dp_corrected_over_weight: float, corrected_sem_over_weight: float,
                   tol: float) -> tuple[str, float]:
    """A fluidized window against the bed weight: ``("pass"|"fail"|"n/a", deviation)``.

    Over a window of length T the momentum balance is exact, Δp A = W + ΔP_z / T, so it
    is the mean *less* the particles' momentum change that must equal the weight (the raw
    mean of a 0.2 s window holds a bubble eruption's +17 %). While the SEM of that
    corrected mean (:func:`corrected_batch_sem`) exceeds the tolerance the window cannot
    tell a pass from a fail, and it is not judged yet: ``"n/a"``."""
    dev = float(dp_corrected_over_weight) - 1.0
    sem = float(corrected_sem_over_weight)
    if not (math.isfinite(dev) and math.isfinite(sem)) or sem > tol:
        return "n/a", dev
    return ("pass" if abs(dev) <= tol else "fail"), dev

