"""stability: can a run be trusted (:mod:`.predict`, before it) and could it
(:mod:`.classify`, after).

Both judge against the same limits (the overlap and Courant numbers that make a run
unstable are :mod:`.classify`'s). The scenes map their parameters onto the prediction
rules (:func:`dpmval.scenes.predict.predict`); the stress sweep that runs both sides
against each other is :mod:`dpmval.suites.stress`.
"""

from dpmval.stability.classify import (
    INACCURATE,
    STABLE,
    UNSTABLE,
    Verdict,
    classify_bed,
    classify_collision,
)
from dpmval.stability.predict import (
    PredictedUnstable,
    StabilityWarning,
    enforce,
    format_warning,
    positions_overlap_fraction,
    worst,
)

__all__ = [
    "INACCURATE", "STABLE", "UNSTABLE", "PredictedUnstable", "StabilityWarning", "Verdict",
    "classify_bed", "classify_collision", "enforce", "format_warning",
    "positions_overlap_fraction", "worst",
]
