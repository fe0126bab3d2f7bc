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
