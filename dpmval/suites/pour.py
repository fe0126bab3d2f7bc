"""The pour comparison (``dpmval refdem pour``): the pour scene on DPMFoam and on refdem.

:func:`pour_both` runs the scene (:mod:`dpmval.scenes.pour`) on each backend, cached,
and writes ``pour.csv`` (one row per backend, with the relative differences),
``ke_curves.csv`` (KE per step, both backends side by side) and ``ke_decay.png``;
:func:`pour_ensemble` is the spread round-off alone gives refdem's settled bed. The
command exits 1 when height or solid fraction differ by more than :data:`POUR_TOL`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from dpmval.execution import CaseJob
from dpmval.execution.local import LocalExecutor
from dpmval.plotting import pyplot
from dpmval.refdem.pour import pour, pour_initial
from dpmval.scenes.pour import PourScene, pour_measures

POUR_TOL = 0.01  # DPMFoam vs refdem: settled height and solid fraction within 1 %
COMPARED = ("height_m", "phi", "z_mean_m")


def relative_differences(res: dict[str, dict[str, Any]]) -> dict[str, float]:
    """The second backend's bed against the first's, ``(b - a) / a`` per measure."""
    a, b = res.values()
    return {k: (b[k] - a[k]) / a[k] for k in COMPARED}


def pour_both(n: int, out: Path, *, end_time: float | None = None,
              backends: tuple[str, ...] = ("openfoam", "refdem"), force: bool = False,
              cache=None, ensemble: int = 0, executor=None) -> dict[str, dict]:
    """Run the pour scene on each backend (cached; through ``executor``, by default in
    this thread) and write the comparison to ``out``: pour.csv (one row per backend,
    with the relative differences), ke_curves.csv (KE per step, both backends side by
    side) and ke_decay.png (the overlaid curves)."""
    scene = PourScene()
    over = {"n": n} | ({} if end_time is None else {"end_time": end_time})
    params = scene.resolve(over)
    out.mkdir(parents=True, exist_ok=True)
    executor = (executor or LocalExecutor(progress=False)).using(cache)
    jobs = [CaseJob(scene.name, params, out / "cases" / b, backend=b, force=force)
            for b in backends]
    res = dict(zip(backends, executor.run(jobs), strict=True))
    for r in res.values():  # measures from the stored positions: older entries lack some
        r.update(pour_measures(r["arrays"]["x"]))
    keys = ("n", "height_m", "phi", "z_mean_m", "ke_peak_J", "t_ke_peak_s", "t_settled_s",
            "ke_final_J", "substeps", "cpu_s", "wall_s", "cached", "key")
    rows = pd.DataFrame([{"backend": b} | {k: r.get(k) for k in keys}
                         for b, r in res.items()])
    if len(backends) == 2:
        for k, rel in relative_differences(res).items():
            rows[f"{k}_rel_diff"] = rel
    rows.to_csv(out / "pour.csv", index=False)
    curves = pd.DataFrame({"t_s": res[backends[0]]["arrays"]["t"]})
    for b, r in res.items():
        if len(r["arrays"]["t"]) != len(curves) or not np.allclose(r["arrays"]["t"],
                                                                   curves["t_s"]):
            raise RuntimeError(f"pour: {b} sampled different steps")
        curves[f"ke_linear_{b}_J"] = r["arrays"]["ke_linear"]
        curves[f"ke_rotational_{b}_J"] = r["arrays"]["ke_rotational"]
        curves[f"subcycles_{b}"] = r["arrays"]["subcycles"]
    curves.to_csv(out / "ke_curves.csv", index=False, float_format="%.9g")
    pour_figure(curves, res, out / "ke_decay.png")
    if ensemble > 0:
        pour_ensemble(params, ensemble).to_csv(out / "pour_ensemble.csv", index=False)
    return res


def pour_ensemble(params: dict, k: int, sigma: float = 1e-13) -> pd.DataFrame:
    """k refdem pours from the scene's lattice plus N(0, sigma) m: the settled bed's
    spread from round-off alone (the pour is chaotic once the spheres touch)."""
    x0 = pour_initial(params["n"], params["seed"])
    rng = np.random.default_rng(1)
    rows = []
    for i in range(k):
        r = pour(end_time=params["end_time"], dt=params["dt"],
                 x0=x0 + rng.normal(0.0, sigma, x0.shape))
        rows.append({"member": i, "sigma_m": sigma, **pour_measures(r["x"]),
                     "cpu_s": r["cpu_seconds"]})
    return pd.DataFrame(rows)


def ensemble_summary(out: Path) -> str:
    """One line: the range of the ensemble's settled beds (``out/pour_ensemble.csv``)."""
    ens = pd.read_csv(Path(out) / "pour_ensemble.csv")
    return (f"refdem round-off ensemble ({len(ens)} runs, start +- 1e-13 m): height "
            f"{ens.height_m.min() * 1e3:.3f}-{ens.height_m.max() * 1e3:.3f} mm, solid "
            f"fraction {ens.phi.min():.4f}-{ens.phi.max():.4f}, mean centre height "
            f"{ens.z_mean_m.min() * 1e3:.3f}-{ens.z_mean_m.max() * 1e3:.3f} mm")


def pour_figure(curves: pd.DataFrame, res: dict[str, dict], path: Path) -> None:
    """Linear and rotational KE of each backend, overlaid (log scale, 9 decades)."""
    plt = pyplot()

    names = {"openfoam": "DPMFoam v1912", "refdem": "refdem"}
    styles: dict[str, dict[str, Any]] = {"openfoam": {"lw": 2.2, "alpha": 0.6},
                                         "refdem": {"lw": 1.0, "ls": "--"}}
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for b, r in res.items():
        label = (f"{names.get(b, b)}: h = {r['height_m'] * 1e3:.2f} mm, "
                 f"phi = {r['phi']:.4f}")
        ax.semilogy(curves["t_s"], curves[f"ke_linear_{b}_J"], label=label + " (linear)",
                    **styles.get(b, {}))
        ax.semilogy(curves["t_s"], curves[f"ke_rotational_{b}_J"], label="  rotational",
                    **styles.get(b, {}))
    peak = max(float(np.nanmax(curves[f"ke_linear_{b}_J"])) for b in res)
    ax.set_ylim(peak * 1e-9, peak * 3)  # rotational KE starts at 0: keep 9 decades
    n = next(iter(res.values()))["n"]
    ax.set_title(f"Pour of {n} spheres into a closed box (no fluid): kinetic energy",
                 fontsize=10)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("kinetic energy [J]")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
