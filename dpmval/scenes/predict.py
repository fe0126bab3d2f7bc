"""Each scene's parameters turned into the numbers the stability rules judge.

:mod:`dpmval.stability.predict` holds the rules and their limits; it sits below the
scenes and knows no scene, so the mapping from a scene's resolved parameters to the
contact constants, the inlet velocity or the start positions is here, in one place:
``warnings = predict(scene.name, params)`` after ``scene.resolve(...)`` and before
rendering (a scene without a predictor gets ``[]``).
"""

from __future__ import annotations

import logging
import math
from typing import Any

from dpmval.scenes.collision.params import contact_constants
from dpmval.stability.predict import (
    StabilityWarning,
    bed_speed,
    bed_warnings,
    collision_warnings,
    positions_overlap_fraction,
)

log = logging.getLogger(__name__)


def predict_collision(params: dict[str, Any]) -> list[StabilityWarning]:
    """The impact scene: its contact (pair or wall) with the speeds of its bodies."""
    cc = contact_constants(params)
    wall = params["target"] == "wall"
    bodies = ("1",) if wall else ("1", "2")

    def surface_speed(i: str) -> float:
        u = math.sqrt(sum(c * c for c in params["u" + i]))
        w = math.sqrt(sum(c * c for c in params["omega" + i]))
        return u + w * params["d" + i] / 2

    crs = ((params["wall_collision_resolution_steps"] or params["collision_resolution_steps"])
           if wall else params["collision_resolution_steps"])
    return collision_warnings(
        wall=wall, dt=params["dt"], crs=crs, e_star=cc["e_star"], r_star=cc["r_star"],
        m_star=cc["m_star"], v_n=cc["v_n"], d_min=min(params["d" + i] for i in bodies),
        rho_max=max(params["rho" + i] for i in bodies),
        u_max=max(surface_speed(i) for i in bodies))


def bed_particle_speed(params: dict[str, Any]) -> float:
    """Fastest particle speed expected in the bed: the gas speed or a free fall of the bed."""
    from dpmval.scenes.bed.scene import inlet_velocity  # heavy (the bed's reducer): bed only

    return bed_speed(inlet_velocity(params), params["gravity"], params["bed_height"])


def initial_overlap_fraction(params: dict[str, Any]) -> float | None:
    """Deepest pair overlap of a positions file's spheres / d (None if not applicable)."""
    if params.get("packing") != "file":
        return None  # dense and lattice packings do not overlap by construction
    from dpmval.scenes.bed.scene import initial_positions  # heavy, as above: bed only

    try:
        pts = initial_positions(params)
    except Exception as exc:  # noqa: BLE001 - a prediction must not break a run
        log.debug("initial overlap not computed: %s", exc)
        return None
    return positions_overlap_fraction(pts, params["particle_diameter"])


def predict_bed(params: dict[str, Any], check_initial: bool = True
                ) -> list[StabilityWarning]:
    """The fluidized bed (and the bed-overlap variant): contacts, gas Courant,
    elutriation and, with ``check_initial``, the start positions' overlap."""
    from dpmval.scenes.bed.scene import inlet_velocity  # heavy, as above: bed only

    return bed_warnings(params, inlet_velocity=inlet_velocity(params),
                        initial_overlap=initial_overlap_fraction(params) if check_initial
                        else None)


PREDICTORS = {"collision": predict_collision, "bed": predict_bed, "bed-overlap": predict_bed}


def predict(scene_name: str, params: dict[str, Any]) -> list[StabilityWarning]:
    """Predicted problems of running ``scene_name`` with resolved ``params`` (may be [])."""
    func = PREDICTORS.get(scene_name)
    return [] if func is None else func(params)
