"""Write DPMFoam's traces of the 37 paper cases for the refdem agreement test.

The traces come from the collision suite itself (``run_collisions`` -> execution -> DPMFoam;
a cache hit when ``dpmval collisions`` already ran them), so the stored data is exactly
what ``dpmval collisions --backend openfoam`` computes, and the test can run the refdem
side live without DPMFoam. It runs a suite, so it sits with the suites, above the
reference DEM whose file it writes (:mod:`dpmval.refdem.reference` reads it).
"""

from __future__ import annotations

import json
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from dpmval.metrics.trace import CollisionTrace
from dpmval.refdem.reference import REFERENCE_NPZ
from dpmval.suites.collisions import run_collisions


def write_reference(out: Path = REFERENCE_NPZ, work_dir: Path | None = None,
                    cases: list[int] | None = None, cache: Any = None,
                    executor: Any = None) -> dict[str, Any]:
    """Run (or fetch) the DPMFoam side of the paper cases (through ``executor``, by
    default on this machine's cores) and store their traces."""
    numbers = cases or list(range(1, 38))
    if work_dir is None and executor is not None and executor.name != "local":
        work_dir = Path("runs") / "refdem-reference"  # the nodes cannot see our /tmp
    with tempfile.TemporaryDirectory(prefix="refdem-ref-") as tmp:
        rows = run_collisions(numbers, Path(work_dir or tmp), backends=("openfoam",), cache=cache,
                         executor=executor.using(cache) if executor else None)
    arrays: dict[str, np.ndarray] = {}
    meta: dict[str, Any] = {"cases": {}, "openfoam": None}
    for r in rows:
        trace = CollisionTrace.from_arrays(r["arrays"])
        arrays.update(trace.to_arrays(prefix=f"c{r['case']}_"))
        meta["cases"][str(r["case"])] = r["parameters"]
        meta["openfoam"] = r.get("openfoam")
    arrays["meta_json"] = np.array(json.dumps(meta, sort_keys=True, default=list))
    out.parent.mkdir(parents=True, exist_ok=True)
    # allow_pickle: numpy's default, named, else mypy matches the ** arrays to it
    np.savez_compressed(out, allow_pickle=True, **arrays)
    return {"path": out, "cases": len(rows), "bytes": out.stat().st_size}
