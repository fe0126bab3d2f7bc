"""Post-run: classify a finished (or failed) run as stable, inaccurate or unstable.

Pure functions (the pre-run side is :mod:`dpmval.stability.predict`; both judge against
the same :data:`OVERLAP_UNSTABLE` and :data:`COURANT_UNSTABLE`, defined here once).

*Unstable* means the run cannot be trusted at all: a solver failure, NaN, kinetic energy
growing without an energy input, particles escaping (lost parcels, a sphere through the
wall or through its partner), an overlap beyond :data:`OVERLAP_UNSTABLE` of the
diameter, or a gas Courant number above 1. *Inaccurate* means it ran cleanly but a
validated quantity misses its tolerance (impulse vs m·Δv, restitution, peak force or
overlap vs the finest run, bed statistics vs the stock settings). Everything else is
*stable*. The inputs are plain data (a :class:`CollisionTrace`, a metrics dict, a
per-step log table as dict of arrays or DataFrame), so the unit tests build runs that
fail on purpose.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from dpmval.metrics.collision import contact_window, distances, kinetic_energy
from dpmval.metrics.trace import CollisionTrace

STABLE, INACCURATE, UNSTABLE = "stable", "inaccurate", "unstable"
_RANK = {STABLE: 0, INACCURATE: 1, UNSTABLE: 2}

OVERLAP_UNSTABLE = 0.25       # max overlap / diameter (measured here, predicted there)
ENERGY_GROWTH = 0.01          # relative KE growth tolerated in a scene without input
COURANT_UNSTABLE = 1.0        # gas Courant number (measured here, predicted there)
TOL_PCT = 2.0                 # collision: impulse, restitution, peak force, overlap
BED_TOL_PCT = 3.0             # bed statistics vs the stock settings
SPEED_FACTOR = 3.0            # bed: rms particle speed above 3x what gas and gravity give
BLOWN_OUT = 0.5               # bed: mean particle height above half the column


@dataclass(frozen=True)
class Verdict:
    """The class of one run and every reason that led to it (worst first)."""

    status: str
    reasons: tuple[str, ...] = field(default=())

    @property
    def stable(self) -> bool:
        return self.status == STABLE

    def as_dict(self) -> dict[str, Any]:
        return {"status": self.status, "reasons": "; ".join(self.reasons)}


def _verdict(unstable: list[str], inaccurate: list[str]) -> Verdict:
    if unstable:
        return Verdict(UNSTABLE, tuple(unstable + inaccurate))
    if inaccurate:
        return Verdict(INACCURATE, tuple(inaccurate))
    return Verdict(STABLE)


def worse(a: str, b: str) -> str:
    return a if _RANK[a] >= _RANK[b] else b


def failed(error: BaseException | str) -> Verdict:
    """A run that did not finish (SolverError, lost parcel, no separation): unstable."""
    text = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
    return Verdict(UNSTABLE, (f"solver failure: {text[:200]}",))


# -- per-step log checks (both scenes) --------------------------------------------------

def _col(log: Any, name: str) -> np.ndarray | None:
    if log is None:
        return None
    try:
        if name not in log:
            return None
        return np.asarray(log[name], dtype=float)
    except (TypeError, ValueError):
        return None


def log_problems(log: Any, *, energy_input: bool, n_expected: int | None = None
                 ) -> list[str]:
    """Unstable signs in a per-step log table (``read_solver_log`` columns)."""
    out: list[str] = []
    if log is None:
        return out
    for name in ("courant_max", "ke_linear", "momentum_mag", "mass", "cont_local"):
        col = _col(log, name)
        if col is not None and col.size and not np.all(np.isfinite(col)):
            out.append(f"NaN/inf in {name}")
    co = _col(log, "courant_max")
    if co is not None and co.size and np.nanmax(co) > COURANT_UNSTABLE:
        out.append(f"gas Courant number {np.nanmax(co):.3g} > {COURANT_UNSTABLE:g}")
    n = _col(log, "n_parcels")
    if n is not None and n.size:
        ref = n_expected if n_expected is not None else n[0]
        if np.nanmin(n) < ref:
            out.append(f"particles escaping: {int(ref - np.nanmin(n))} of {int(ref)} lost")
    ke = _col(log, "ke_linear")
    if not energy_input and ke is not None and ke.size > 1 and ke[0] > 0:
        growth = np.nanmax(ke) / ke[0] - 1
        if growth > ENERGY_GROWTH:
            out.append(f"kinetic energy grows {100 * growth:.3g}% without input")
    return out


# -- the impact scene ------------------------------------------------------------------

def trace_problems(trace: CollisionTrace) -> list[str]:
    """Unstable signs visible in the per-step trace of a two-body impact."""
    out: list[str] = []
    arrays = [trace.t, trace.x1, trace.u1, trace.f1]
    if not trace.is_wall:
        arrays += [trace.x2, trace.u2, trace.f2]
    if not all(np.all(np.isfinite(np.asarray(a, dtype=float))) for a in arrays):
        return ["NaN/inf in the trace"]
    dist, contact = distances(trace)
    d_min = trace.d1 if trace.is_wall else min(trace.d1, trace.d2)
    overlap = float(contact - dist.min())
    if overlap > OVERLAP_UNSTABLE * d_min:
        out.append(f"overlap {100 * overlap / d_min:.3g}% of the diameter "
                   f"> {100 * OVERLAP_UNSTABLE:g}%")
    if trace.is_wall:
        if np.any(trace.x1[:, 0] >= trace.wall_x):
            out.append("particle escaping: its centre passed the wall")
    else:
        # the line of centres must not flip: the spheres would have passed through
        sep = trace.x2 - trace.x1
        if np.any(np.sum(sep * sep[0], axis=1) < 0):
            out.append("particles escaping: they passed through each other")
    _, end = contact_window(dist, contact)
    if end is None and dist.min() < contact:
        out.append("bodies still in contact at the end of the run")
    ke = kinetic_energy(trace)
    if ke[0] > 0 and ke.max() > ke[0] * (1 + ENERGY_GROWTH):
        out.append(f"kinetic energy grows {100 * (ke.max() / ke[0] - 1):.3g}% without input")
    return out


def rel_err_pct(value: float, ref: float) -> float:
    if ref == 0 or not (math.isfinite(value) and math.isfinite(ref)):
        return math.nan
    return 100.0 * (value - ref) / ref


def collision_errors(metrics: Mapping[str, Any], *, e_input: float | None = None,
                     reference: Mapping[str, Any] | None = None,
                     tangential: Mapping[str, float] | None = None) -> dict[str, float]:
    """Signed errors (%): impulse vs m·Δv, e vs input, peak force and overlap vs reference,
    and ``tangential``'s (the tangential impulse and spin against their theory, measured
    by the caller: :func:`dpmval.suites.oblique.tangential_errors`), so that a setting
    within the normal budget but not the tangential one is not within budget.

    An oblique impact (``regime`` sliding or sticking) is held to its normal impulse
    against m_n (1 + e) v_n at the run's own incidence (``jn_theory_Ns``) and to its normal
    restitution (``e_normal``): the nominal impulse misses the line of centres' turn
    during a pair's contact (-5.8 % at 60 deg, -52 % at 85 deg on the finest step) and
    ``e_estimated``, the kinetic energy's, holds friction's loss."""
    oblique = metrics.get("regime") in ("sliding", "sticking") and "jn_theory_Ns" in metrics
    out = {"impulse_error_pct": (
        rel_err_pct(float(metrics["impulse_Ns"]), float(metrics["jn_theory_Ns"])) if oblique
        else float(metrics.get("impulse_error_pct", math.nan)))}
    if e_input is not None:
        e = metrics["e_normal"] if oblique else metrics["e_estimated"]
        out["e_error_pct"] = rel_err_pct(float(e), e_input)
    if reference is not None:
        out["peak_force_error_pct"] = rel_err_pct(float(metrics["peak_force_N"]),
                                                  float(reference["peak_force_N"]))
        out["overlap_error_pct"] = rel_err_pct(float(metrics["interp_max_m"]),
                                               float(reference["interp_max_m"]))
    out.update({k: float(v) for k, v in (tangential or {}).items()})
    return out


def classify_collision(trace: CollisionTrace | None = None,
                       metrics: Mapping[str, Any] | None = None, *,
                       e_input: float | None = None,
                       reference: Mapping[str, Any] | None = None,
                       log: Any = None, error: BaseException | str | None = None,
                       tol_pct: float = TOL_PCT,
                       tangential: Mapping[str, float] | None = None) -> Verdict:
    """Class of one impact run; ``error`` is the exception of a run that did not finish;
    ``tangential``: its tangential errors, held to the same tolerance
    (:func:`collision_errors`)."""
    if error is not None:
        return failed(error)
    unstable: list[str] = []
    if trace is not None:
        unstable += trace_problems(trace)
    unstable += log_problems(log, energy_input=False)
    inaccurate: list[str] = []
    if metrics is not None and not unstable:
        for name, err in collision_errors(metrics, e_input=e_input, reference=reference,
                                          tangential=tangential).items():
            if not math.isfinite(err) or abs(err) > tol_pct:
                inaccurate.append(f"{name.removesuffix('_pct')} {err:+.3g}% "
                                  f"(tolerance {tol_pct:g}%)")
    return _verdict(unstable, inaccurate)


# -- the bed -----------------------------------------------------------------------------

def bed_problems(log: Any, *, n_particles: int, particle_mass: float,
                 speed_limit: float, max_overlap_fraction: float | None = None,
                 particles_lost: int | None = None,
                 mean_height_fraction: float | None = None) -> list[str]:
    """Unstable signs of a bed run: the log's checks, lost particles, overlap, runaway KE.

    ``speed_limit`` is the largest rms particle speed the gas and gravity can explain
    (:func:`dpmval.scenes.predict.bed_particle_speed`); the bed's KE above
    ``SPEED_FACTOR`` times that is energy growth the input does not account for.
    ``mean_height_fraction`` (largest mean particle height / column height) above
    :data:`BLOWN_OUT` is a bed blown to the outlet: the column's top patch rebounds the
    particles, so they are not counted as lost, yet they have left the bed.
    """
    out = log_problems(log, energy_input=True, n_expected=n_particles)
    if particles_lost and not any(r.startswith("particles escaping") for r in out):
        out.append(f"particles escaping: {particles_lost} of {n_particles} lost")
    if max_overlap_fraction is not None and max_overlap_fraction > OVERLAP_UNSTABLE:
        out.append(f"overlap {100 * max_overlap_fraction:.3g}% of the diameter "
                   f"> {100 * OVERLAP_UNSTABLE:g}%")
    if mean_height_fraction is not None and mean_height_fraction > BLOWN_OUT:
        out.append(f"particles escaping: the bed is blown to the outlet (mean height "
                   f"{100 * mean_height_fraction:.3g}% of the column)")
    ke = _col(log, "ke_linear")
    if ke is not None and ke.size and np.all(np.isfinite(ke)):
        v_rms = math.sqrt(2 * float(np.max(ke)) / (n_particles * particle_mass))
        if v_rms > SPEED_FACTOR * speed_limit:
            out.append(f"kinetic energy runaway: rms particle speed {v_rms:.3g} m/s "
                       f"> {SPEED_FACTOR:g} x {speed_limit:.3g} m/s")
    return out


def bed_deviations(stats: Mapping[str, float], reference: Mapping[str, float]
                   ) -> dict[str, float]:
    """Relative deviation (%) of each statistic from the reference run's."""
    return {k: rel_err_pct(float(stats[k]), float(v)) for k, v in reference.items()
            if k in stats}


def classify_bed(log: Any = None, *, n_particles: int, particle_mass: float,
                 speed_limit: float, stats: Mapping[str, float] | None = None,
                 reference: Mapping[str, float] | None = None,
                 max_overlap_fraction: float | None = None,
                 particles_lost: int | None = None,
                 mean_height_fraction: float | None = None,
                 error: BaseException | str | None = None,
                 tol_pct: float = BED_TOL_PCT) -> Verdict:
    """Class of one bed run: unstable signs first, then statistics vs the reference."""
    if error is not None:
        return failed(error)
    unstable = bed_problems(log, n_particles=n_particles, particle_mass=particle_mass,
                            speed_limit=speed_limit,
                            max_overlap_fraction=max_overlap_fraction,
                            particles_lost=particles_lost,
                            mean_height_fraction=mean_height_fraction)
    inaccurate: list[str] = []
    if stats is not None and reference is not None and not unstable:
        for name, dev in bed_deviations(stats, reference).items():
            if not math.isfinite(dev) or abs(dev) > tol_pct:
                inaccurate.append(f"{name} {dev:+.3g}% vs stock (tolerance {tol_pct:g}%)")
    return _verdict(unstable, inaccurate)
