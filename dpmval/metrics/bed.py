"""Fluidized-bed metrics of paper Sect. 4.2 as pure functions of arrays (no I/O).

Conventions: z is the height with gravity along -z and the floor at z = 0, so heights
(Eq. 32) and the potential energy (Eq. 34) are measured from the bottom of the bed:
E_pot = sum m g z. The paper's E_tot ~ 0.43 J at 1.25 Umf with m_total ~ 0.511 kg and
<h_p> ~ 0.085 m confirms that reference (0.511 * 9.81 * 0.085 = 0.426 J).
Cells for Eqs. 36-39 are the bins of a uniform grid (the scene's blockMesh cells).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dpmval import paper
from dpmval.metrics.frequency import (  # re-exported: the bed's metrics in one namespace
    CYCLE_BAND,
    cycle_frequency,
    cycle_periods,
    dominant_frequency,
    expansion_frequency,
    frequency_se,
)

ENERGY_TERMS = ("E_pot", "E_conv", "E_gran", "E_rot")
__all__ = ["CYCLE_BAND", "cycle_frequency", "cycle_periods", "dominant_frequency",
           "expansion_frequency", "frequency_se"]


@dataclass(frozen=True)
class Grid:
    """A uniform box grid: ``lo``/``hi`` corners and ``cells`` (nx, ny, nz) per axis."""

    lo: tuple[float, float, float]
    hi: tuple[float, float, float]
    cells: tuple[int, int, int]

    @property
    def n_cells(self) -> int:
        return int(np.prod(self.cells))

    @property
    def cell_volume(self) -> float:
        size = (np.asarray(self.hi) - np.asarray(self.lo)) / np.asarray(self.cells)
        return float(np.prod(size))

    def index(self, xyz: np.ndarray) -> np.ndarray:
        """Flat cell index (x fastest, as blockMesh numbers cells); -1 outside the box."""
        lo, hi = np.asarray(self.lo), np.asarray(self.hi)
        n = np.asarray(self.cells)
        ijk = np.floor((np.asarray(xyz, float) - lo) / (hi - lo) * n).astype(np.int64)
        inside = np.all((ijk >= 0) & (ijk < n), axis=1)
        ijk = np.clip(ijk, 0, n - 1)
        flat = ijk[:, 0] + n[0] * (ijk[:, 1] + n[1] * ijk[:, 2])
        return np.where(inside, flat, -1)


def sphere_mass(d: np.ndarray | float, rho: float) -> np.ndarray | float:
    return rho * math.pi / 6 * np.asarray(d, float) ** 3


def sphere_inertia(d: np.ndarray | float, m: np.ndarray | float) -> np.ndarray | float:
    """Moment of inertia of a solid sphere, 2/5 m r^2 = m d^2 / 10."""
    return np.asarray(m, float) * np.asarray(d, float) ** 2 / 10


def mean_height(z: np.ndarray) -> float:
    """Eq. 32: the mean particle height (0 for an empty cloud)."""
    return float(np.mean(z)) if len(z) else 0.0


def energies(xyz: np.ndarray, v: np.ndarray, omega: np.ndarray, m: np.ndarray | float,
             inertia: np.ndarray | float, g: float, grid: Grid) -> dict[str, float]:
    """Eqs. 33-39 for one snapshot: E_pot, E_kin, E_conv, E_gran, E_rot, E_tot in J.

    ``<v_p>_k`` is the mass-weighted mean velocity of the particles in cell k (the plain
    mean of Eq. 36 for equal masses), so E_kin = E_conv + E_gran exactly; E_gran is
    sum_k N_k 3/2 m theta_k with theta_k of Eq. 39. Particles outside the grid count
    in E_pot, E_kin and E_rot but not in the cell split.
    """
    n = len(xyz)
    m = np.broadcast_to(np.asarray(m, float), (n,))
    inertia = np.broadcast_to(np.asarray(inertia, float), (n,))
    v = np.asarray(v, float)
    omega = np.asarray(omega, float)
    e_pot = float(np.sum(m * g * np.asarray(xyz, float)[:, 2]))
    e_kin = float(0.5 * np.sum(m * np.einsum("ij,ij->i", v, v)))
    e_rot = float(0.5 * np.sum(inertia * np.einsum("ij,ij->i", omega, omega)))
    cell = grid.index(xyz)
    ok = cell >= 0
    c, mm, vv = cell[ok], m[ok], v[ok]
    mass_k = np.bincount(c, weights=mm, minlength=grid.n_cells)
    mom_k = np.stack([np.bincount(c, weights=mm * vv[:, j], minlength=grid.n_cells)
                      for j in range(3)], axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        vmean_k = np.where(mass_k[:, None] > 0, mom_k / mass_k[:, None], 0.0)
    e_conv = float(0.5 * np.sum(mass_k * np.einsum("ij,ij->i", vmean_k, vmean_k)))
    dv = vv - vmean_k[c]
    e_gran = float(0.5 * np.sum(mm * np.einsum("ij,ij->i", dv, dv)))
    return {"E_pot": e_pot, "E_kin": e_kin, "E_conv": e_conv, "E_gran": e_gran,
            "E_rot": e_rot, "E_tot": e_pot + e_conv + e_gran + e_rot}


def energy_percentages(mean_energies: dict[str, float]) -> dict[str, float]:
    """Table 5's split: each of E_pot, E_gran, E_conv, E_rot as % of E_tot."""
    tot = mean_energies["E_tot"]
    return {f"{k}_pct": (100.0 * mean_energies[k] / tot if tot else math.nan)
            for k in ENERGY_TERMS}


def energy_deviation_split(e_tot: float, pct: dict[str, float], e_tot_ref: float,
                           pct_ref: dict[str, float]) -> dict[str, float]:
    """Where an E_tot deviation sits: each share's E_k − E_k,ref in % of E_tot,ref (they
    add up to E_tot's deviation when both splits add up to 100 %). ``pct``: Table 5's
    ``E_<k>_pct``. E_pot is m·g·⟨h_p⟩, so its part is the mean height's deviation: the
    rest is the kinetic energy the bed carries, which no height check sees."""
    return {k: (e_tot * pct[f"{k}_pct"] - e_tot_ref * pct_ref[f"{k}_pct"]) / e_tot_ref
            for k in ENERGY_TERMS}


def window(t: np.ndarray, t_start: float, t_end: float | None = None) -> np.ndarray:
    """Boolean mask of the samples in [t_start, t_end] (the averaging window)."""
    t = np.asarray(t, float)
    hi = np.inf if t_end is None else t_end
    return (t >= t_start - 1e-12) & (t <= hi + 1e-12)


def time_average(t: np.ndarray, x: np.ndarray, t_start: float,
                 t_end: float | None = None) -> float:
    """Mean of the samples in the window (samples are evenly spaced snapshots)."""
    sel = window(t, t_start, t_end)
    return float(np.mean(np.asarray(x, float)[sel])) if sel.any() else math.nan


def height_statistics(t: np.ndarray, h: np.ndarray, t_start: float,
                      t_end: float | None = None) -> dict[str, float]:
    """Table 4 over the window: <h_p>_t, RMS of <h_p> about its mean, expansion frequency
    (:func:`~dpmval.metrics.frequency.expansion_frequency`, the estimator the frequency
    study chose)."""
    sel = window(t, t_start, t_end)
    tt, hh = np.asarray(t, float)[sel], np.asarray(h, float)[sel]
    if not len(hh):
        return {"mean_bed_height_m": math.nan, "rms_bed_height_m": math.nan,
                "expansion_frequency_Hz": math.nan}
    return {"mean_bed_height_m": float(hh.mean()),
            "rms_bed_height_m": float(np.sqrt(np.mean((hh - hh.mean()) ** 2))),
            "expansion_frequency_Hz": expansion_frequency(tt, hh)}


def cell_sums(xyz: np.ndarray, v: np.ndarray, d: np.ndarray | float,
              grid: Grid) -> dict[str, np.ndarray]:
    """Per-cell particle volume, count and velocity sum (flat, grid order) of one snapshot.

    Summed over snapshots they give the time-averaged solid fraction (volume sum /
    (n_snapshots * cell volume)) and Fig. 9's particle velocity per cell (velocity
    sum / count: each particle in the cell weighs equally, i.e. volume-fraction weighted).
    """
    n = len(xyz)
    vol = np.broadcast_to(math.pi / 6 * np.asarray(d, float) ** 3, (n,))
    cell = grid.index(xyz)
    ok = cell >= 0
    c = cell[ok]
    out = {"volume": np.bincount(c, weights=vol[ok], minlength=grid.n_cells),
           "count": np.bincount(c, minlength=grid.n_cells).astype(float)}
    vv = np.asarray(v, float)[ok]
    out["velocity"] = np.stack([np.bincount(c, weights=vv[:, j], minlength=grid.n_cells)
                                for j in range(3)], axis=1)
    return out


def to_plane(flat: np.ndarray, grid: Grid) -> np.ndarray:
    """Sum a flat per-cell array over the depth (x): shape (nz, ny[, comps]) for maps."""
    nx, ny, nz = grid.cells
    arr = np.asarray(flat).reshape((nz, ny, nx) + np.shape(flat)[1:])
    return arr.sum(axis=2)


def solid_fraction_plane(volume_flat: np.ndarray, grid: Grid,
                         n_snapshots: float = 1) -> np.ndarray:
    """Depth-averaged solid fraction map (nz, ny) from summed particle volumes per cell
    (``n_snapshots`` the number summed, or the sum of their weights)."""
    nx = grid.cells[0]
    return to_plane(volume_flat, grid) / (n_snapshots * nx * grid.cell_volume)


def velocity_plane(velocity_flat: np.ndarray, count_flat: np.ndarray,
                   grid: Grid) -> np.ndarray:
    """Mean particle velocity per depth column (nz, ny, 3); NaN where no particle passed."""
    vel = to_plane(velocity_flat, grid)
    cnt = to_plane(count_flat, grid)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(cnt[..., None] > 0, vel / cnt[..., None], np.nan)


def block_means(t: np.ndarray, values: list[np.ndarray], width: float
                ) -> tuple[np.ndarray, list[np.ndarray]]:
    """Means over the time blocks ((k-1) width, k width] of samples at ``t``.

    A write time is a block edge (``width`` divides the write interval), so every block of
    a saved run is full and the mean of block means over a window starting on an edge is
    the mean of the samples; a block's time is its samples' mean (a linear signal is kept
    exactly).
    """
    t = np.asarray(t, float)
    if len(t) == 0:
        return t, values
    k = np.ceil(t / width - 1e-6).astype(np.int64)
    edges = np.flatnonzero(np.r_[True, np.diff(k) != 0])
    counts = np.diff(np.append(edges, len(t)))
    tm = np.add.reduceat(t, edges) / counts
    return tm, [np.add.reduceat(np.asarray(v, float), edges) / counts for v in values]


def pressure_drop(p_bottom: np.ndarray, p_top: np.ndarray, gas_density: float) -> np.ndarray:
    """Bed pressure drop in Pa from DPMFoam's kinematic pressure (p / rho) at the patches."""
    return (np.asarray(p_bottom, float) - np.asarray(p_top, float)) * gas_density


def mass_balance(n_initial: int, n: np.ndarray, mass: np.ndarray,
                 mass_initial: float) -> dict[str, float]:
    """Particles lost (escaped or deleted) and the relative mass error at the last sample."""
    n = np.asarray(n)
    mass = np.asarray(mass, float)
    last_n = int(n[-1]) if len(n) else 0
    last_m = float(mass[-1]) if len(mass) else 0.0
    return {"particles_lost": int(n_initial - last_n),
            "max_particles_lost": int(n_initial - int(n.min())) if len(n) else n_initial,
            "mass_error_rel": (last_m - mass_initial) / mass_initial if mass_initial else 0.0}


# -- standard errors of window statistics (batch means) ------------------------------------
# A bubbling bed's signals are correlated over a bubble period (0.4-0.7 s at the paper's
# 1.4-2.6 Hz), so samples are not independent. Batch means: split the window into B equal
# contiguous batches, take each batch's statistic; the spread of those B values over
# sqrt(B) is the standard error of the window's statistic. Batches of BATCH_S = 0.5 s hold
# about one bubble period, so their means are nearly independent, and the paper's 5 s
# window still gives B = 10.
BATCH_S = 0.5
# a window's statistics are decided once it holds this much bubbling (the paper averages
# 5 s, 15-20 s): Tables 4-5 and the fluidized Δp alike, 6 batches (tolerances.csv says why)
MIN_WINDOW_S = paper.tolerance("bed_min_window_s")
# the paper's protocol: 20 s simulated (Table 3), statistics over the last 5 s (Sect. 4.2)
PROTOCOL_END_S = float(paper.bed_parameters()["simulated_time"])
PROTOCOL_WINDOW_S = paper.setup("bed_protocol_window")
def batches(t: np.ndarray, t_start: float, t_end: float, batch_s: float) -> list[np.ndarray]:
    """Index arrays of the samples in each whole batch of ``batch_s`` from ``t_start``."""
    t = np.asarray(t, float)
    n = int(math.floor((t_end - t_start) / batch_s + 1e-6))
    out = []
    for k in range(n):
        lo, hi = t_start + k * batch_s, t_start + (k + 1) * batch_s
        idx = np.flatnonzero((t >= lo - 1e-12) & (t < hi - 1e-12 if k < n - 1 else
                                                  t <= hi + 1e-12))
        if len(idx):
            out.append(idx)
    return out


def batch_se(values: list[float] | np.ndarray) -> float:
    """Standard error of the mean of B batch values (NaN for fewer than 2)."""
    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    return float(np.std(v, ddof=1) / math.sqrt(len(v))) if len(v) >= 2 else math.nan


def mean_se(t: np.ndarray, x: np.ndarray, t_start: float, t_end: float,
            batch_s: float = BATCH_S) -> dict[str, float]:
    """Window mean of ``x(t)`` and its batch-means standard error."""
    x = np.asarray(x, float)
    sel = window(t, t_start, t_end)
    groups = batches(t, t_start, t_end, batch_s)
    return {"mean": float(x[sel].mean()) if sel.any() else math.nan,
            "se": batch_se([x[g].mean() for g in groups]), "n_batches": len(groups)}


def height_statistics_se(t: np.ndarray, h: np.ndarray, t_start: float, t_end: float,
                         batch_s: float = BATCH_S) -> dict[str, float]:
    """Table 4 with standard errors: the mean (batch means), the RMS about the window mean
    (per-batch mean squares about it; SE by the delta method), the frequency (its SE from
    the frequency study at the window's length, :func:`frequency_se`: a batch of 0.5-1 s
    cannot resolve a 1.3-2 Hz bed). The spectral peak (the paper's "dominant frequency")
    and the cycle count are given beside it for comparison, not used."""
    t, h = np.asarray(t, float), np.asarray(h, float)
    base = height_statistics(t, h, t_start, t_end)
    hbar = base["mean_bed_height_m"]
    groups = batches(t, t_start, t_end, batch_s)
    ms = [float(np.mean((h[g] - hbar) ** 2)) for g in groups]
    rms = base["rms_bed_height_m"]
    sel = window(t, t_start, t_end)
    cycles = cycle_frequency(t[sel], h[sel])
    span = float(t[sel][-1] - t[sel][0]) if sel.sum() > 1 else 0.0
    return {**base,
            "mean_bed_height_se_m": batch_se([h[g].mean() for g in groups]),
            "rms_bed_height_se_m": (batch_se(ms) / (2 * rms) if rms > 0 else math.nan),
            "expansion_frequency_se_Hz": frequency_se(base["expansion_frequency_Hz"], span),
            "spectral_peak_Hz": dominant_frequency(t[sel], h[sel]),
            "cycle_frequency_Hz": cycles["cycle_frequency_Hz"],
            "n_cycles": cycles["n_cycles"], "n_batches": len(groups)}


def energy_statistics_se(t: np.ndarray, energies: dict[str, np.ndarray], t_start: float,
                         t_end: float, batch_s: float = BATCH_S) -> dict[str, float]:
    """Table 5 with standard errors: E_tot's batch-means SE, and each share's (a ratio of
    means per batch) SE over the batches."""
    groups = batches(t, t_start, t_end, batch_s)
    out: dict[str, float] = {}
    e_tot = mean_se(t, energies["E_tot"], t_start, t_end, batch_s)
    out["E_tot_J"], out["E_tot_se_J"] = e_tot["mean"], e_tot["se"]
    sel = window(t, t_start, t_end)
    for k in ENERGY_TERMS:
        x, tot = np.asarray(energies[k], float), np.asarray(energies["E_tot"], float)
        out[f"{k}_pct"] = (100 * float(x[sel].mean() / tot[sel].mean())
                           if sel.any() else math.nan)
        out[f"{k}_se_pct"] = batch_se([100 * x[g].mean() / tot[g].mean() for g in groups])
    return out


def momentum_balance(t_snap: np.ndarray, momentum_z: np.ndarray, t_dp: np.ndarray,
                     dp: np.ndarray, weight_n: float, area: float) -> dict[str, np.ndarray]:
    """The bed's vertical momentum balance over each interval between snapshots.

    With no particle resting on a wall, what the gas pushes through the bed, Δp·A, must
    carry the bed's weight less buoyancy and accelerate it: Δp·A = W + dP_z/dt (the gas's
    own weight, inertia and wall shear are < 0.3 % of W for the Goldschmidt bed: its mass
    is 1/400 of the particles'). Returns the interval midpoints, the mean Δp·A over each
    interval, W + ΔP_z/Δt, and the residual (their difference) in % of W.
    """
    t_snap, momentum_z = np.asarray(t_snap, float), np.asarray(momentum_z, float)
    t_dp, dp = np.asarray(t_dp, float), np.asarray(dp, float)
    mids, gas, bed = [], [], []
    for a, b, pa, pb in zip(t_snap[:-1], t_snap[1:], momentum_z[:-1], momentum_z[1:],
                            strict=True):
        sel = (t_dp > a + 1e-12) & (t_dp <= b + 1e-12)
        if not sel.any():
            continue
        mids.append(0.5 * (a + b))
        gas.append(float(dp[sel].mean()) * area)
        bed.append(weight_n + (pb - pa) / (b - a))
    gas_a, bed_a = np.array(gas), np.array(bed)
    return {"time": np.array(mids), "dp_area_N": gas_a, "weight_plus_dPdt_N": bed_a,
            "residual_pct": 100 * (gas_a - bed_a) / weight_n}


def rms_over_members(deviations: list[np.ndarray]) -> np.ndarray:
    """The RMS over an ensemble's members of their deviations from a reference, per time:
    the spread round-off alone produces by then (a member and the reference are two
    realisations; their difference's RMS is what a further realisation's is expected to be)."""
    return np.sqrt(np.mean(np.square(np.asarray(deviations, float)), axis=0))


def spread_envelope(rms: np.ndarray) -> np.ndarray:
    """The largest spread reached up to each time (a running maximum of the RMS, in time
    order). Realisations parted by chaos do not close again within a start-up; what one
    ensemble of a few members shows at a single time is a few draws of a signal that
    zigzags (Δp's 1 ms means change sign from block to block), so the bound at ``t`` is
    the spread the members had reached by ``t``, not their RMS at that instant."""
    return np.maximum.accumulate(np.asarray(rms, float))


def noise_ratio(dev: np.ndarray, noise: np.ndarray, k: float, floor: float) -> np.ndarray:
    """|dev| in units of the allowed k · max(noise, floor), per time (<= 1 is within)."""
    return np.abs(np.asarray(dev, float)) / (k * np.maximum(np.asarray(noise, float), floor))
