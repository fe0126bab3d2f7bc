"""Pre-run stability and accuracy predictions: warn before a run that cannot be trusted.

The rules judge numbers, not parameter sets: :func:`collision_warnings` and
:func:`bed_warnings` take the contact's constants and the values only a scene can derive
(the inlet velocity, the start positions' overlap), and return
:class:`StabilityWarning` records. Each scene's parameters are mapped to them by
:func:`dpmval.scenes.predict.predict` (the scenes sit above this package). The
estimates follow what DPMFoam itself does:

- **contact resolution**: OpenFOAM sub-cycles the particle step with
  ``nSubCycles = ceil(dt / (5.429675 R_min (rho_max / (E* sqrt(U_max)))^0.4 / CRS))``
  (:func:`dpmval.physics.pair_sub_cycles` / ``wall_sub_cycles``). That estimate is
  ~0.61x the true Hertz contact time, so the sub-step count per real contact is
  ``tc_hertz / (dt / nSubCycles)``; below :data:`SUBSTEPS_UNSTABLE` the explicit spring
  gains energy, below :data:`SUBSTEPS_INACCURATE` the force history is coarse.
- **sampling** (collision scene): the trace and its metrics are sampled once per fluid
  step, so a contact shorter than :data:`SAMPLES_INACCURATE` fluid steps gives a wrong
  impulse and peak force (paper cases 8-10: E = 5e10, dt = 1e-5, tc = 7 us < dt).
- **overlap**: the Hertz maximum overlap at the fastest expected contact (and the static
  overlap under the bed's weight) against :data:`OVERLAP_INACCURATE` /
  :data:`~dpmval.stability.classify.OVERLAP_UNSTABLE` of the diameter (the limit the
  post-run classifier measures against).
- **gas Courant** (bed): interstitial inlet velocity in the packed bed, times a jet
  factor, times dt over the smallest cell size; > 0.5 inaccurate, > 1 unstable.
- **elutriation** (bed): inlet velocity above the single-particle terminal velocity
  blows particles out of the column.
- **initial overlap** (bed): the start positions' deepest pair overlap.

How commands call it: ``warnings = predict(scene.name, params)`` after
``scene.resolve(...)`` and before rendering; print each with :func:`format_warning`, and
with ``--strict`` raise :class:`PredictedUnstable` (a :class:`ParameterError`, exit 2)
through :func:`enforce`.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Iterable, Mapping
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from dpmval.errors import ParameterError
from dpmval.physics import (
    hertz_impact,
    hertz_overlap,
    pair_e_star,
    pair_sub_cycles,
    wall_e_star,
    wall_sub_cycles,
)
from dpmval.stability.classify import COURANT_UNSTABLE, OVERLAP_UNSTABLE

log = logging.getLogger(__name__)

SUBSTEPS_UNSTABLE = 2.5         # sub-steps per real contact (calibrated on the grid bench)
SUBSTEPS_INACCURATE = 6.0
SAMPLES_INACCURATE = 6.0        # fluid steps (trace samples) per contact, collision scene
SAMPLES_UNSTABLE = 0.5          # the run may end before the sampled contact does
OVERLAP_INACCURATE = 0.10       # max overlap / diameter (OVERLAP_UNSTABLE: classify)
COURANT_INACCURATE = 0.5        # (COURANT_UNSTABLE: classify)
JET_FACTOR = 2.0                # local gas speed over the mean interstitial one (bubbles)
PACKED_VOIDAGE = 0.4            # gas fraction of the packed bed
INITIAL_OVERLAP_UNSTABLE = 0.05  # initial overlap / diameter released as a spring kick

SEVERITIES = ("inaccurate", "unstable")


@dataclass(frozen=True)
class StabilityWarning:
    """One predicted problem: what, how bad, the value against its limit, what to change."""

    code: str
    severity: str  # "inaccurate" | "unstable"
    message: str
    value: float
    limit: float
    param: str = ""

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


class PredictedUnstable(ParameterError):
    """``--strict``: the settings are predicted unstable or inaccurate; nothing was run."""

    def __init__(self, warnings: list[StabilityWarning]):
        self.warnings = warnings
        first = warnings[0]
        text = "; ".join(f"{w.severity}: {w.message}" for w in warnings)
        super().__init__(first.param or first.code, first.value,
                         f"settings predicted stable (--strict): {text}")


def terminal_velocity(d: float, rho_p: float, rho_g: float, mu_g: float, g: float
                      ) -> float:
    """Single-sphere terminal velocity (Schiller-Naumann drag; 0.44 above Re = 1000)."""
    if g <= 0:
        return math.inf
    u = 1.0
    for _ in range(200):
        re = max(rho_g * u * d / mu_g, 1e-12)
        cd = 24.0 / re * (1 + 0.15 * re**0.687) if re < 1000 else 0.44
        u_new = math.sqrt(4.0 * (rho_p - rho_g) * g * d / (3.0 * cd * rho_g))
        if abs(u_new - u) < 1e-9 * u_new:
            break
        u = 0.5 * (u + u_new)
    return u


def positions_overlap_fraction(pts: Any, d: float) -> float:
    """Deepest overlap of equal spheres of diameter d at ``pts`` (N x 3), as a fraction of d."""
    pts = np.asarray(pts, dtype=float)
    if len(pts) < 2:
        return 0.0
    from scipy.spatial import cKDTree  # heavy (~0.5 s): only a packing's check needs it

    dist, _ = cKDTree(pts).query(pts, k=2)
    return float(max(0.0, (d - float(np.min(dist[:, 1]))) / d))


def bed_speed(inlet_velocity: float, gravity: float, bed_height: float) -> float:
    """Fastest particle speed expected in a bed: the gas speed or a free fall of the bed
    (at least 0.1 m/s)."""
    fall = math.sqrt(2.0 * gravity * max(bed_height, 0.0))
    return max(inlet_velocity, fall, 0.1)


# -- the rules ---------------------------------------------------------------------------

def contact_warnings(dt: float, crs: float, n_sub: int, tc: float, delta: float,
                     d_min: float, what: str) -> list[StabilityWarning]:
    """Sub-steps per contact and overlap of one contact kind (``what``: pair or wall)."""
    out: list[StabilityWarning] = []
    substeps = tc / (dt / n_sub)
    if substeps < SUBSTEPS_INACCURATE:
        sev = "unstable" if substeps < SUBSTEPS_UNSTABLE else "inaccurate"
        out.append(StabilityWarning(
            f"{what}-contact-substeps", sev,
            f"{what} contact (Hertz tc = {tc:.3g} s) resolved by only {substeps:.2g} "
            f"sub-steps (dt = {dt:.3g} s / {n_sub} sub-cycles); raise "
            f"collision_resolution_steps (now {crs:g}) or lower youngs_modulus",
            substeps, SUBSTEPS_UNSTABLE if sev == "unstable" else SUBSTEPS_INACCURATE,
            "collision_resolution_steps"))
    frac = delta / d_min
    if frac > OVERLAP_INACCURATE:
        sev = "unstable" if frac > OVERLAP_UNSTABLE else "inaccurate"
        out.append(StabilityWarning(
            f"{what}-overlap", sev,
            f"{what} contact overlaps {100 * frac:.3g}% of the diameter (Hertz at the "
            "fastest expected impact); raise youngs_modulus or lower the velocity",
            frac, OVERLAP_UNSTABLE if sev == "unstable" else OVERLAP_INACCURATE,
            "youngs_modulus"))
    return out


def collision_warnings(*, wall: bool, dt: float, crs: float, e_star: float, r_star: float,
                       m_star: float, v_n: float, d_min: float, rho_max: float,
                       u_max: float) -> list[StabilityWarning]:
    """One impact: contact sub-steps, trace samples per contact, overlap.

    ``e_star``, ``r_star``, ``m_star``, ``v_n``: the contact's Hertz constants and normal
    approach speed; ``d_min``, ``rho_max``, ``u_max``: the smallest diameter, densest
    body and fastest surface speed the sub-cycle rule sees; ``crs`` the model's
    collisionResolutionSteps.
    """
    h = hertz_impact(e_star, r_star, m_star, v_n)
    tc = h.t_contact_s
    rule = wall_sub_cycles if wall else pair_sub_cycles
    n_sub = rule(dt, d_min, rho_max, e_star, u_max, crs)
    out = contact_warnings(dt, crs, n_sub, tc, h.delta_max_m, d_min,
                           "wall" if wall else "pair")
    samples = tc / dt
    if samples < SAMPLES_INACCURATE:
        sev = "unstable" if samples < SAMPLES_UNSTABLE else "inaccurate"
        out.append(StabilityWarning(
            "contact-undersampled", sev,
            f"the contact lasts {samples:.2g} fluid steps (tc = {tc:.3g} s, dt = {dt:.3g} s): "
            "the per-step trace cannot resolve the impulse and peak force; lower dt "
            f"below {tc / SAMPLES_INACCURATE:.2g} s",
            samples, SAMPLES_UNSTABLE if sev == "unstable" else SAMPLES_INACCURATE, "dt"))
    return out


def bed_warnings(params: Mapping[str, Any], *, inlet_velocity: float,
                 initial_overlap: float | None = None) -> list[StabilityWarning]:
    """The fluidized bed: contacts (pair and wall), gas Courant, elutriation, start
    overlap. ``params``: the bed scene's resolved parameters; ``inlet_velocity`` the
    superficial gas velocity they give; ``initial_overlap`` the start positions' deepest
    overlap / d (None: not checked)."""
    out: list[StabilityWarning] = []
    d, rho, dt = params["particle_diameter"], params["particle_density"], params["dt"]
    m = rho * math.pi / 6 * d**3
    v = bed_speed(inlet_velocity, params["gravity"], params["bed_height"])
    if params["collisions"]:
        crs = params["collision_resolution_steps"]
        es_p = pair_e_star(params["youngs_modulus"], params["poisson_ratio"])
        es_w = wall_e_star(params["youngs_modulus"], params["poisson_ratio"],
                           params["wall_youngs_modulus"], params["wall_poisson_ratio"])
        # static load on the bottom layer: the bed's weight over one particle's footprint
        f_static = (rho * (1 - PACKED_VOIDAGE) * params["gravity"] * params["bed_height"]
                    * d * d)
        for what, es, r_star, m_star, v_rel, n_sub in (
                ("pair", es_p, d / 4, m / 2, 2 * v, pair_sub_cycles(dt, d, rho, es_p, v, crs)),
                ("wall", es_w, d / 2, m, v, wall_sub_cycles(dt, d, rho, es_w, v, crs))):
            h = hertz_impact(es, r_star, m_star, v_rel)
            delta_static = hertz_overlap(f_static, es, r_star)
            out += contact_warnings(dt, crs, n_sub, h.t_contact_s,
                                    max(h.delta_max_m, delta_static), d, what)
    u_in = inlet_velocity
    dx = min(params["depth"] / params["cells_depth"], params["width"] / params["cells_width"],
             params["height"] / params["cells_height"])
    co = JET_FACTOR * u_in / PACKED_VOIDAGE * dt / dx
    if co > COURANT_INACCURATE:
        sev = "unstable" if co > COURANT_UNSTABLE else "inaccurate"
        out.append(StabilityWarning(
            "gas-courant", sev,
            f"predicted gas Courant number {co:.3g} (inlet {u_in:.3g} m/s through a packed "
            f"bed, dt = {dt:.3g} s, cell {dx:.3g} m); lower dt",
            co, COURANT_UNSTABLE if sev == "unstable" else COURANT_INACCURATE, "dt"))
    if params["drag"]:
        ut = terminal_velocity(d, rho, params["gas_density"], params["gas_viscosity"],
                               params["gravity"])
        if u_in > ut:
            out.append(StabilityWarning(
                "elutriation", "unstable",
                f"inlet velocity {u_in:.3g} m/s exceeds the particles' terminal velocity "
                f"{ut:.3g} m/s: the bed is blown out of the column",
                u_in, ut, "inlet_velocity"))
    if initial_overlap is not None and initial_overlap > INITIAL_OVERLAP_UNSTABLE:
        out.append(StabilityWarning(
            "initial-overlap", "unstable",
            f"start positions overlap by up to {100 * initial_overlap:.3g}% of the diameter: "
            "the springs release that energy in the first steps",
            initial_overlap, INITIAL_OVERLAP_UNSTABLE, "positions_file"))
    return out


# -- using the warnings ------------------------------------------------------------------

def format_warning(w: StabilityWarning) -> str:
    return f"predicted {w.severity} [{w.code}]: {w.message}"


def enforce(warnings: Iterable[StabilityWarning], strict: bool = False,
            logger: logging.Logger | None = None) -> list[StabilityWarning]:
    """Log every warning; with ``strict`` raise :class:`PredictedUnstable` if there are any."""
    warnings = list(warnings)
    logger = logger or log
    for w in warnings:
        logger.warning(format_warning(w))
    if strict and warnings:
        raise PredictedUnstable(warnings)
    return warnings


def worst(warnings: Iterable[StabilityWarning]) -> str:
    """The predicted class: "unstable", "inaccurate" or "stable"."""
    sev = {w.severity for w in warnings}
    return "unstable" if "unstable" in sev else "inaccurate" if sev else "stable"
