"""The pour scene: ~1000 spheres fall from rest into a closed box, DPMFoam or refdem.

The DPMFoam side of refdem's pour (:mod:`dpmval.refdem.pour`): the same initial lattice
(:func:`~dpmval.refdem.pour.pour_initial`), the Goldschmidt tutorial's contact
coefficients (:data:`~dpmval.refdem.pour.TUTORIAL`), gravity only (``coupled false``,
no drag) and the box's six faces as walls (wallSpringSliderDashpot with the tutorial's
wall properties, as refdem's six box planes). The settled bed height and solid fraction
are computed with the same functions for both backends, and the KE per step comes from
DPMFoam's log (``Linear/Rotational kinetic energy``, printed after each step's evolve)
or from refdem's step loop, so the two decay curves overlay sample for sample.

Particles are not injected: ``0/lagrangian/kinematicCloud`` holds every field
``readFields`` reads with MUST_READ (as in the collision scene), each in the cell that
contains it. The mesh cells (~5 mm) only bound the collision interaction lists; a single
cell would make DPMFoam test all N^2/2 pairs. Only the final time is written.
"""

from __future__ import annotations

import gzip
import math
import shutil
from pathlib import Path
from typing import Any

import numpy as np

from dpmval.errors import HarnessError, ParameterError
from dpmval.foam.logs import read_solver_log
from dpmval.foam.readers import read_case_cloud
from dpmval.foam.writers import write_initial_cloud
from dpmval.params import Param, ParamSpec
from dpmval.refdem.packing import bed_height, packing_fraction
from dpmval.refdem.pour import (
    POUR_BOX_MAX,
    POUR_BOX_MIN,
    RHO,
    TUTORIAL,
    D,
    pour,
    pour_initial,
)
from dpmval.scenes.base import Scene

RESULT_FILE = "pour.npz"
SETTLED_KE_FRACTION = 1e-4  # "settled": KE below this fraction of its peak


def _p(name: str, default: Any, unit: str = "", doc: str = "", **kw: Any) -> Param:
    return Param(name=name, default=default, unit=unit, doc=doc, **kw)


POUR_SPEC = ParamSpec((
    _p("n", 1000, "", "number of spheres (refdem's pour_initial lattice)", kind=int,
       low=1, high=3000),
    _p("seed", 0, "", "lattice jitter seed", kind=int, low=0),
    _p("end_time", 0.4, "s", "simulated time (the 1000-sphere pour settles in ~0.3 s)",
       low=0, low_open=True, high=10.0),
    _p("dt", 2e-5, "s", "time step (the tutorial's)", low=0, low_open=True, high=1e-3),
    _p("cell_size", 0.005, "m", "target mesh cell size (interaction lists only)",
       low=D, high=0.08),
))


def mesh_cells(cell_size: float) -> list[int]:
    """Cells per direction of the box for a target cell size (at least one)."""
    return [max(1, round((hi - lo) / cell_size))
            for lo, hi in zip(POUR_BOX_MIN, POUR_BOX_MAX, strict=True)]


def cell_index(x: np.ndarray, cells: list[int]) -> np.ndarray:
    """blockMesh's cell number (x fastest, then y, z) of each point of a 1-block box."""
    lo, hi = np.asarray(POUR_BOX_MIN), np.asarray(POUR_BOX_MAX)
    ijk = np.floor((x - lo) / (hi - lo) * np.asarray(cells)).astype(np.int64)
    ijk = np.clip(ijk, 0, np.asarray(cells) - 1)
    return ijk[:, 0] + cells[0] * (ijk[:, 1] + cells[1] * ijk[:, 2])


def pour_measures(x: np.ndarray) -> dict[str, float]:
    """Bed height and solid fraction, refdem's definitions (:mod:`dpmval.refdem.packing`),
    and the mean centre height: a bulk measure, less sensitive to the few top spheres."""
    return {"height_m": bed_height(x, D),
            "phi": packing_fraction(x, D, POUR_BOX_MIN, POUR_BOX_MAX),
            "z_mean_m": float(np.mean(x[:, 2]))}


class PourScene(Scene):
    """Pour into a closed box; parameters in :data:`POUR_SPEC`."""

    name = "pour"
    spec = POUR_SPEC
    profiles = {"smoke": {"n": 200, "end_time": 0.25}, "quick": {"n": 500, "end_time": 0.3},
                "paper": {}}
    result_version = "1"

    def n_steps(self, params: dict[str, Any]) -> int:
        return max(1, math.ceil(params["end_time"] / params["dt"] - 1e-9))

    def check(self, params: dict[str, Any]) -> None:
        try:
            pour_initial(params["n"], params["seed"])
        except ValueError as exc:
            raise ParameterError("n", params["n"], f"fewer spheres ({exc})") from None

    def context(self, params: dict[str, Any]) -> dict[str, Any]:
        ctx = dict(params)
        n = self.n_steps(params)
        ctx.update(TUTORIAL, d=D, rho=RHO, n_steps=n, end_time=n * params["dt"],
                   box_min=list(POUR_BOX_MIN), box_max=list(POUR_BOX_MAX),
                   cells=mesh_cells(params["cell_size"]))
        return ctx

    def write_extra(self, params: dict[str, Any], case_dir: Path) -> None:
        """The initial lattice as 0/lagrangian fields (every MUST_READ field), at rest."""
        x = pour_initial(params["n"], params["seed"])
        write_initial_cloud(case_dir, x, cell_index(x, mesh_cells(params["cell_size"])),
                            d=D, rho=RHO)

    def run_case(self, case_dir: Path, params: dict[str, Any], *, np: int = 1,
                 timeout: float | None = None, progress: bool = True,
                 backend: str = "openfoam") -> None:
        """Run, then reduce to ``pour.npz`` (KE curve, final positions, timing)."""
        case_dir = Path(case_dir)
        if backend == "refdem":
            res = pour(params["n"], params["end_time"], params["dt"], params["seed"])
            c = res["curve"]
            _save(case_dir, t=c["t_s"].to_numpy(), ke_linear=c["ke_trans_J"].to_numpy(),
                  ke_rotational=c["ke_rot_J"].to_numpy(), subcycles=c["subcycles"].to_numpy(),
                  x=res["x"], cpu_s=res["cpu_seconds"])
            return
        if backend != "openfoam":
            raise ParameterError("backend", backend, "'openfoam' or 'refdem'")
        super().run_case(case_dir, params, np=np, timeout=timeout, progress=progress)
        log = case_dir / "log.DPMFoam"
        df = read_solver_log(log)
        cloud = read_case_cloud(case_dir, fields=())
        if len(cloud["xyz"]) != params["n"]:
            raise HarnessError(f"{case_dir}: {len(cloud['xyz'])} parcels at the end, "
                               f"{params['n']} at the start (one left the box?)")
        _save(case_dir, t=df["time"].to_numpy(), ke_linear=df["ke_linear"].to_numpy(),
              ke_rotational=df["ke_rotational"].to_numpy(),
              # DPMFoam prints "N move-collide subCycles" only for N > 1
              # (a list, not np.ones: the ``np`` argument, the rank count, hides numpy here)
              subcycles=(df["subcycles"].fillna(1.0).to_numpy() if "subcycles" in df
                         else [1.0] * len(df)), x=cloud["xyz"],
              cpu_s=float(df["execution_s"].dropna().iloc[-1]))
        # ~30 lines per step: keep the log, compressed
        with open(log, "rb") as src, gzip.open(str(log) + ".gz", "wb") as dst:
            shutil.copyfileobj(src, dst)
        log.unlink()

    def collect(self, case_dir: Path, params: dict[str, Any], *,
                backend: str = "openfoam") -> tuple[dict[str, Any], dict[str, Any]]:
        with np.load(Path(case_dir) / RESULT_FILE) as npz:
            arrays = {k: npz[k] for k in npz.files}
        ke = arrays["ke_linear"] + arrays["ke_rotational"]
        peak = int(np.argmax(ke))
        quiet = np.nonzero(ke[peak:] < SETTLED_KE_FRACTION * ke[peak])[0]
        metrics = pour_measures(arrays["x"])
        metrics.update(
            n=int(len(arrays["x"])), ke_peak_J=float(ke[peak]),
            t_ke_peak_s=float(arrays["t"][peak]), ke_final_J=float(ke[-1]),
            t_settled_s=float(arrays["t"][peak + quiet[0]]) if len(quiet) else float("nan"),
            substeps=int(arrays["subcycles"].sum()), cpu_s=float(arrays["cpu_s"]),
            z_top_m=float(arrays["x"][:, 2].max() + D / 2))
        return metrics, arrays


def _save(case_dir: Path, **arrays: Any) -> None:
    # allow_pickle: numpy's default, named, else mypy matches the ** arrays to it
    np.savez_compressed(Path(case_dir) / RESULT_FILE, allow_pickle=True,
                        **{k: np.asarray(v) for k, v in arrays.items()})
