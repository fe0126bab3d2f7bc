"""Where a bed's vertical momentum goes between the particles and the gas: pure functions.

The balance Δp·A = W + dP_z/dt (``metrics.bed.momentum_balance``) has two halves, and
DPMFoam writes what separates them at every written time: the momentum each cell's
parcels handed the gas in the last step (``kinematicCloud:UTrans``, so the drag on the
particles is −ΣUTrans/Δt), the implicit drag coefficient (``:UCoeff``), the gas fraction,
and each particle's collision force ``f``.

- particle side: W + dP_z/dt = drag + Σ f_z (Newton's second law; pair forces cancel,
  the walls' are what is left);
- gas side: Δp·A = drag + the gas's weight, if the gas's discretised momentum passed the
  cloud's force to the pressure unchanged.

DPMFoam (v1912 ``DPMFoam.C``/``pEqn.H``) does not put the cloud's explicit force in each
cell's momentum equation: it adds ``phicForces = flux(rAUc*F)`` to the face fluxes of the
pressure equation (and reconstructs the cell force as ``phicForces/rAUcf``), with the
semi-implicit drag in the diagonal A = α/Δt + UCoeff/(ρ V Δt). In a steady fixed bed the
force a face between cells 1 and 2 transmits is then (F1/A1 + F2/A2)/(1/A1 + 1/A2), not the
arithmetic mean: where α (and so A) varies from cell to cell the pressure sees more or
less than the cells' sum. :func:`transmitted_force` computes that sum for a column stack.
"""

from __future__ import annotations

import numpy as np


def momentum_diagonal(alpha: np.ndarray, u_coeff: np.ndarray, cell_volume: float,
                      dt: float, gas_density: float) -> np.ndarray:
    """DPMFoam's gas momentum diagonal per cell [1/s]: the Euler time term α/Δt plus the
    semi-implicit drag UCoeff/(ρ V Δt) (convection and viscosity are < 1 % of it here:
    U/Δz ~ 500 and ν/Δz² ~ 1 against α/Δt ~ 2e4 s⁻¹)."""
    return (np.asarray(alpha, float) / dt
            + np.asarray(u_coeff, float) / (gas_density * cell_volume * dt))


def transmitted_force(force: np.ndarray, diagonal: np.ndarray) -> float:
    """The vertical force the pressure carries when each cell's force ``force`` [N]
    reaches it through z-faces weighted by 1/A (``diagonal``), both shaped (nz, ...) on a
    uniform mesh: the inner faces' 1/A-weighted means plus half of the bottom and top
    layers (the inlet's and outlet's half cells, zero-gradient there). With A uniform it
    is exactly ``force.sum()``."""
    f, a = np.asarray(force, float), np.asarray(diagonal, float)
    inner = (f[:-1] / a[:-1] + f[1:] / a[1:]) / (1 / a[:-1] + 1 / a[1:])
    return float(inner.sum() + 0.5 * (f[0].sum() + f[-1].sum()))


def mean_se(x: np.ndarray) -> tuple[float, float]:
    """Mean and standard error of samples taken one per written time (each an
    instantaneous value of a quantity that scatters step to step)."""
    x = np.asarray(x, float)
    if len(x) < 2:
        return (float(x.mean()) if len(x) else float("nan")), float("nan")
    return float(x.mean()), float(x.std(ddof=1) / np.sqrt(len(x)))


def budget_batches(edges: np.ndarray, t: np.ndarray, drag: np.ndarray,
                   transmitted: np.ndarray, fz: np.ndarray, t_mom: np.ndarray,
                   pz: np.ndarray, t_dp: np.ndarray, dp_area: np.ndarray, weight: float,
                   gas_weight: float) -> list[dict[str, float]]:
    """The momentum budget over each interval (a, b] between consecutive ``edges``, in N:

    - ``gas_gap``: Δp·A − gas weight − drag, what the pressure carries beyond (or short of)
      the drag its particles feel (``transmission``: the 1/A face weighting's share);
    - ``walls``: Σ f_z, the walls' contact forces (pair forces cancel);
    - ``unrecorded``: W + dP_z/dt − drag − Σ f_z, a force on the particles outside both
      the drag and the contacts — the front/back planes' rebound friction;

    so that ``excess`` = Δp·A − (W + dP_z/dt) = gas weight + gas_gap − walls − unrecorded.
    The drag, its transmission and Σ f_z are one instantaneous sample per snapshot (their
    mean and its naive SE ``drag_se`` over the interval); Δp·A is the mean of the
    pressure samples in it (NaN if none; a time mean when they are evenly spaced, as the
    report's 1 ms means or the steps of a window at one gas step are); dP_z/dt the
    momentum change across it. An interval without a sample, or whose edges are not
    snapshot times, is left out."""
    t, t_mom, t_dp = (np.asarray(x, float) for x in (t, t_mom, t_dp))
    rows: list[dict[str, float]] = []
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        s = (t > a + 1e-9) & (t <= b + 1e-9)
        steps = (t_dp > a + 1e-9) & (t_dp <= b + 1e-9)
        ia, ib = np.argmin(np.abs(t_mom - a)), np.argmin(np.abs(t_mom - b))
        if not s.any() or abs(t_mom[ia] - a) > 1e-6 or abs(t_mom[ib] - b) > 1e-6:
            continue
        dpa = float(np.mean(dp_area[steps])) if steps.any() else float("nan")
        dr, dr_se = mean_se(drag[s])
        walls = float(np.mean(fz[s]))
        bed = weight + (pz[ib] - pz[ia]) / (b - a)
        rows.append({"start_s": float(a), "end_s": float(b), "samples": float(s.sum()),
                     "dp_area": dpa, "drag": dr, "drag_se": dr_se,
                     "transmission": float(np.mean(transmitted[s])) - dr, "walls": walls,
                     "weight_plus_dPdt": bed, "gas_gap": dpa - gas_weight - dr,
                     "unrecorded": bed - dr - walls, "excess": dpa - bed})
    return rows


BUDGET_PARTS = ("dp_area", "drag", "transmission", "walls", "weight_plus_dPdt", "gas_gap",
                "unrecorded", "excess")


def budget_split(t: np.ndarray, drag: np.ndarray, transmitted: np.ndarray, fz: np.ndarray,
                 t_mom: np.ndarray, pz: np.ndarray, t_dp: np.ndarray, dp_area: np.ndarray,
                 weight: float, gas_weight: float, start: float, end: float,
                 batch_s: float) -> dict[str, float]:
    """A bubbling window's :func:`budget_batches` over batches of ``batch_s``, as means
    over the batches ± the batch means' SE (NaN below 4 batches)."""
    rows = [r for r in budget_batches(np.arange(start, end + 1e-9, batch_s), t, drag,
                                      transmitted, fz, t_mom, pz, t_dp, dp_area, weight,
                                      gas_weight) if np.isfinite(r["dp_area"])]
    n = len(rows)
    out: dict[str, float] = {"batches": float(n), "batch_s": batch_s, "gas_weight": gas_weight,
                             "weight": weight,
                             "start_s": float(start), "end_s": float(start + n * batch_s)}
    for k in BUDGET_PARTS:
        x = np.array([r[k] for r in rows], float)
        out[k] = float(x.mean()) if n else float("nan")
        out[f"{k}_se"] = float(x.std(ddof=1) / np.sqrt(n)) if n >= 4 else float("nan")
    return out
