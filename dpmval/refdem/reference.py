"""DPMFoam's traces of the 37 paper cases, stored for the refdem agreement test.

:func:`load_reference` reads them; :func:`dpmval.suites.refdem_reference.write_reference`
runs the collision suite to write them. ``meta_json`` records each case's scene
parameters and the OpenFOAM build; the test checks the live parameters against it, so a
change of the case set-up (speed, gap rule, ...) fails loudly instead of comparing
different impacts.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from dpmval.metrics.trace import CollisionTrace

REFERENCE_NPZ = Path(__file__).resolve().parents[2] / "tests" / "data" / \
    "refdem_dpmfoam_traces.npz"


def load_reference(path: Path = REFERENCE_NPZ
                   ) -> tuple[dict[int, CollisionTrace], dict[str, Any]]:
    """case -> DPMFoam trace, and the metadata (``meta["cases"][str(n)]`` = parameters)."""
    with np.load(path) as npz:
        data = {k: npz[k] for k in npz.files}
    meta = json.loads(str(data.pop("meta_json")))
    numbers = sorted(int(n) for n in meta["cases"])
    return ({n: CollisionTrace.from_arrays(data, prefix=f"c{n}_") for n in numbers}, meta)
