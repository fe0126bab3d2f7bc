"""refdem vs DPMFoam through the collision scene (runs the real DPMFoam; a few seconds)."""

from __future__ import annotations

from pathlib import Path

import pytest

pytestmark = pytest.mark.solver

METRICS = ("impulse_Ns", "peak_force_N", "interp_max_m", "e_estimated", "t_collision_s")


def test_scene_backends_agree(tmp_path: Path) -> None:
    """Cases 1 (head-on), 5 (contact on a sub-cycle boundary) and 26 (oblique, friction):
    every metric of `dpmval collisions --backend both` agrees to <= 1e-6 relative."""
    from dpmval.commands.collisions import run_suite

    rows = run_suite([1, 5, 26], tmp_path, backends=("openfoam", "refdem"), force=True)
    by = {(r["case"], r["backend"]): r for r in rows}
    for case in (1, 5, 26):
        foam, ref = by[(case, "openfoam")], by[(case, "refdem")]
        for k in METRICS:
            rel = abs(ref[k] - foam[k]) / abs(foam[k])
            assert rel <= 1e-6, (case, k, ref[k], foam[k])
