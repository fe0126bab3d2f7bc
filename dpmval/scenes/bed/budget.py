"""One written time's share of the momentum budget, from DPMFoam's own fields: the drag
its particles got (−ΣUTrans_z/Δt), what the gas's pressure carries of it through the
1/A-weighted faces (:mod:`dpmval.metrics.coupling` says why they differ), and Σ f_z.

Read by the reducer at every snapshot (``reduced/coupling.csv``, so a long run keeps its
budget after its raw folders are gone) and by ``dpmval coupling`` on a raw case. The mesh
must be the bed scene's single uniform block (cell ``i + nx*(j + ny*k)``, z the height),
serial or decomposed (``cellProcAddressing`` maps each rank's cells back).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from dpmval.foam.readers import read_internal, read_label_list
from dpmval.metrics.coupling import momentum_diagonal, transmitted_force

UTRANS, UCOEFF, ALPHA = "kinematicCloud:UTrans", "kinematicCloud:UCoeff", "alpha.air"
BUDGET_FILE = "coupling.csv"
BUDGET_COLUMNS = ("time", "drag_N", "transmitted_N", "collision_fz_N")


def field_roots(case: Path) -> list[Path]:
    """The processor folders of a decomposed case, else the case itself."""
    procs = sorted(case.glob("processor[0-9]*"), key=lambda p: int(p.name[9:]))
    return procs or [case]


def budget_dir(root: Path, t: float) -> Path | None:
    """``root``'s time folder for ``t`` if it holds the cloud's ``UTrans``."""
    for child in root.iterdir():
        try:
            tc = float(child.name)
        except ValueError:
            continue
        if abs(tc - t) <= 1e-9 * max(1.0, abs(t)) and (child / UTRANS).is_file():
            return child
    return None


def budget_row(budget: dict[str, float], name: str) -> list[str]:
    """A ``coupling.csv`` row: the time as the store names it, the rest to 9 digits."""
    return [name] + [f"{budget[c]:.9g}" for c in BUDGET_COLUMNS[1:]]


class BudgetReader:
    """The budget of one case's written times. The mesh's shape and each rank's global
    cell indices are read once (the reducer calls :meth:`at` at every snapshot)."""

    def __init__(self, case: Path | str, params: dict[str, Any]):
        self.case = Path(case)
        nx, ny, nz = params["cells_depth"], params["cells_width"], params["cells_height"]
        self.shape = (nz, ny, nx)
        self.n_cells = nx * ny * nz
        self.volume = params["width"] * params["depth"] * params["height"] / self.n_cells
        self.dt, self.rho = params["dt"], params["gas_density"]
        self._cells: list[tuple[Path, np.ndarray]] | None = None

    def _ranks(self) -> list[tuple[Path, np.ndarray]]:
        """(root, its cells' global indices): read on first use, after decomposePar."""
        if self._cells is None:
            roots = field_roots(self.case)
            self._cells = [(root, np.arange(self.n_cells) if len(roots) == 1 else
                            read_label_list(root / "constant" / "polyMesh"
                                            / "cellProcAddressing")) for root in roots]
        return self._cells

    def at(self, t: float, collision_fz: float) -> dict[str, float] | None:
        """The drag and its face-weighted transmission at written time ``t`` (``None`` if
        the time has no ``UTrans``, e.g. an uncoupled run), with the caller's Σ f_z."""
        fields = {UTRANS: np.zeros((self.n_cells, 3)), UCOEFF: np.zeros(self.n_cells),
                  ALPHA: np.zeros(self.n_cells)}
        for root, cells in self._ranks():
            tdir = budget_dir(root, t)
            if tdir is None or not all((tdir / name).is_file() for name in fields):
                return None
            for name, out in fields.items():
                out[cells] = np.broadcast_to(read_internal(tdir / name), out[cells].shape)
        return budget_of(t, fields[UTRANS], fields[UCOEFF], fields[ALPHA], self.shape,
                         self.volume, self.dt, self.rho, collision_fz)


def budget_of(t: float, utrans: np.ndarray, ucoeff: np.ndarray, alpha: np.ndarray,
              shape: tuple[int, int, int], volume: float, dt: float, rho: float,
              collision_fz: float) -> dict[str, float]:
    """The budget row of one time from the cloud's UTrans (cells, 3), UCoeff and alpha
    (cells, blockMesh order): the drag -sum UTrans_z/dt and its 1/A-weighted transmission."""
    force = (-np.asarray(utrans)[:, 2] / dt).reshape(shape)
    diag = momentum_diagonal(np.asarray(alpha), np.asarray(ucoeff), volume, dt,
                             rho).reshape(shape)
    return {"time": t, "drag_N": float(force.sum()),
            "transmitted_N": transmitted_force(force, diag), "collision_fz_N": collision_fz}
