"""refdem vs DPMFoam through the collision scene (runs the real DPMFoam; a few seconds)."""

from __future__ import annotations

from pathlib import Path

import pytest

pytestmark = pytest.mark.solver

METRICS = ("impulse_Ns", "peak_force_N", "interp_max_m", "e_estimated", "t_collision_s")


def test_scene_backends_agree(tmp_path: Path) -> None:
    """Cases 1 (head-on), 5 (contact on a sub-cycle boundary) and 26 (oblique, friction):
    every metric of `dpmval collisions --backend both` agrees to <= 1e-6 relative."""
    from dpmval.suites.collisions import run_collisions

    rows = run_collisions([1, 5, 26], tmp_path, backends=("openfoam", "refdem"), force=True)
    by = {(r["case"], r["backend"]): r for r in rows}
    for case in (1, 5, 26):
        foam, ref = by[(case, "openfoam")], by[(case, "refdem")]
        for k in METRICS:
            rel = abs(ref[k] - foam[k]) / abs(foam[k])
            assert rel <= 1e-6, (case, k, ref[k], foam[k])


def test_pour_dpmfoam_vs_refdem(tmp_path: Path) -> None:
    """The pour scene (200 spheres, 0.25 s) on both backends, through execute().

    Before first contact (free fall, t < 0.03 s) the two are the same computation: KE
    per step agrees to 1e-9 and the sub-cycle counts are equal. After it the pour is
    chaotic: refdem runs whose start differs by 1e-13 m settle to bed heights 8.55-9.43 mm
    and fractions 0.523-0.567 (measured), so DPMFoam is compared with such an ensemble:
    its height, solid fraction and mean centre height must lie within the ensemble's
    range widened by 1 %.
    """
    import numpy as np

    from dpmval.execution import execute
    from dpmval.refdem.pour import pour, pour_initial
    from dpmval.scenes.pour import PourScene, pour_measures

    scene = PourScene()
    params = scene.resolve(profile="smoke")
    foam = execute(scene, params, tmp_path / "foam", progress=False)
    ref = execute(scene, params, tmp_path / "ref", backend="refdem", progress=False)
    fa, ra = foam["arrays"], ref["arrays"]
    assert np.allclose(fa["t"], ra["t"], rtol=0, atol=1e-12)
    assert foam["n"] == ref["n"] == params["n"]
    free = fa["t"] < 0.03
    ke_f, ke_r = fa["ke_linear"][free], ra["ke_linear"][free]
    assert np.max(np.abs(ke_f - ke_r) / ke_r) < 1e-9
    assert np.array_equal(fa["subcycles"][free], ra["subcycles"][free])
    x0 = pour_initial(params["n"], params["seed"])
    rng = np.random.default_rng(1)
    members = [pour_measures(x)
               for x in [ra["x"]] + [pour(end_time=params["end_time"], dt=params["dt"],
                                          x0=x0 + rng.normal(0, 1e-13, x0.shape))["x"]
                                     for _ in range(5)]]
    for k in ("height_m", "phi", "z_mean_m"):
        lo = min(m[k] for m in members)
        hi = max(m[k] for m in members)
        assert 0.99 * lo <= foam[k] <= 1.01 * hi, (k, foam[k], lo, hi)


def test_refdem_bench_measures_dpmfoam_on_the_same_bed(tmp_path: Path, capsys) -> None:
    """`dpmval refdem bench`: both codes' collision throughput on the same positions
    (here 3000 touching spheres of the bed scene's dense packing), in the same run, and
    their ratio; both codes sub-cycle by the same rule (a step at its threshold may
    differ: the particles start at rest). What is asserted is that the numbers are
    measured and printed, not how fast either code is."""
    import math
    import re

    import numpy as np

    from dpmval.cli import main
    from dpmval.scenes.bed.scene import BedScene, dense_packing

    packing = tmp_path / "bed.npy"
    np.save(packing, dense_packing(BedScene().spec.resolve({"n_particles": 3000})))
    assert main(["refdem", "bench", "--packing", str(packing), "--steps", "10"]) == 0
    out = capsys.readouterr().out
    assert "37 paper collision cases on refdem" in out
    subs = re.findall(r"(\d+) sub-cycles \(mean", out)
    assert len(subs) == 2 and float(subs[0]) == pytest.approx(float(subs[1]), rel=0.1), out
    line = next(ln for ln in out.splitlines() if ln.startswith("refdem / DPMFoam"))
    ratio, ours, theirs = (float(v) for v in re.findall(
        r"throughput: (\S+)x \((\S+) / (\S+),", line)[0])
    assert all(math.isfinite(v) and v > 0 for v in (ratio, ours, theirs)), line
    assert ratio == pytest.approx(ours / theirs, rel=0.01)
