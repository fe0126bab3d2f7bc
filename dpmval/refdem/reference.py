"""DPMFoam's traces of the 37 paper cases, stored for the refdem agreement test.

The traces come from the collision scene itself (``run_collisions`` -> ``execute`` ->
DPMFoam; a cache hit when ``dpmval collisions`` already ran them), so the stored data is
exactly what ``dpmval collisions --backend openfoam`` computes, and the test can run the
refdem side live without DPMFoam. ``meta_json`` records each case's scene parameters and
the OpenFOAM build; the test checks the live parameters against it, so a change of the
case set-up (speed, gap rule, ...) fails loudly instead of comparing different impacts.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from dpmval.metrics.trace import CollisionTrace

REFERENCE_NPZ = Path(__file__).resolve().parents[2] / "tests" / "data" / \
    "refdem_dpmfoam_traces.npz"


def write_reference(out: Path = REFERENCE_NPZ, work_dir: Path | None = None,
                    cases: list[int] | None = None, cache: Any = None,
                    executor: Any = None) -> dict[str, Any]:
    """Run (or fetch) the DPMFoam side of the paper cases (through ``executor``, by
    default on this machine's cores) and store their traces."""
    import tempfile

    from dpmval.suites.collisions import run_collisions

    numbers = cases or list(range(1, 38))
    if work_dir is None and executor is not None and executor.name != "local":
        work_dir = Path("runs") / "refdem-reference"  # the nodes cannot see our /tmp
    with tempfile.TemporaryDirectory(prefix="refdem-ref-") as tmp:
        rows = run_collisions(numbers, Path(work_dir or tmp), backends=("openfoam",),
                              cache=cache, executor=executor.using(cache) if executor else None)
    arrays: dict[str, np.ndarray] = {}
    meta: dict[str, Any] = {"cases": {}, "openfoam": None}
    for r in rows:
        trace = CollisionTrace.from_arrays(r["arrays"])
        arrays.update(trace.to_arrays(prefix=f"c{r['case']}_"))
        meta["cases"][str(r["case"])] = r["parameters"]
        meta["openfoam"] = r.get("openfoam")
    arrays["meta_json"] = np.array(json.dumps(meta, sort_keys=True, default=list))
    out.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(out, **arrays)
    return {"path": out, "cases": len(rows), "bytes": out.stat().st_size}


def load_reference(path: Path = REFERENCE_NPZ
                   ) -> tuple[dict[int, CollisionTrace], dict[str, Any]]:
    """case -> DPMFoam trace, and the metadata (``meta["cases"][str(n)]`` = parameters)."""
    with np.load(path) as npz:
        data = {k: npz[k] for k in npz.files}
    meta = json.loads(str(data.pop("meta_json")))
    numbers = sorted(int(n) for n in meta["cases"])
    return ({n: CollisionTrace.from_arrays(data, prefix=f"c{n}_") for n in numbers}, meta)
