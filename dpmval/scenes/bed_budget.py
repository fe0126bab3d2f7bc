"""One written time's share of the momentum budget, from DPMFoam's own fields: the drag
its particles got (−ΣUTrans_z/Δt), what the gas's pressure carries of it through the
1/A-weighted faces (:mod:`dpmval.metrics.coupling` says why they differ), and Σ f_z.

Read by the reducer at every snapshot (``reduced/coupling.csv``, so a long run keeps its
budget after its raw folders are gone) and by ``dpmval coupling`` on a raw case. The mesh
must be the bed scene's single uniform block (cell ``i + nx*(j + ny*k)``, z the height),
serial or decomposed (``cellProcAddressing`` maps each rank's cells back).
"""

from __future__ import annotations

import csv
import io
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


def _global(case: Path, t: float, name: str, n_cells: int, comps: int) -> np.ndarray | None:
    """A cell field at ``t`` on the whole mesh (ranks put back by cellProcAddressing)."""
    roots = field_roots(case)
    out = np.zeros((n_cells, comps) if comps > 1 else n_cells)
    for root in roots:
        tdir = budget_dir(root, t)
        if tdir is None or not (tdir / name).is_file():
            return None
        values = read_internal(tdir / name)
        cells = (np.arange(n_cells) if len(roots) == 1 else
                 read_label_list(root / "constant" / "polyMesh" / "cellProcAddressing"))
        out[cells] = np.broadcast_to(values, out[cells].shape)
    return out


def budget_at(case: Path | str, t: float, params: dict[str, Any], collision_fz: float
              ) -> dict[str, float] | None:
    """The drag and its face-weighted transmission at written time ``t`` (``None`` if the
    time has no ``UTrans``, e.g. an uncoupled run), with the caller's Σ f_z."""
    case = Path(case)
    nx, ny, nz = params["cells_depth"], params["cells_width"], params["cells_height"]
    n_cells = nx * ny * nz
    volume = params["width"] * params["depth"] * params["height"] / n_cells
    dt, rho = params["dt"], params["gas_density"]
    ut = _global(case, t, UTRANS, n_cells, 3)
    uc = _global(case, t, UCOEFF, n_cells, 1)
    alpha = _global(case, t, ALPHA, n_cells, 1)
    if ut is None or uc is None or alpha is None:
        return None
    force = (-ut[:, 2] / dt).reshape(nz, ny, nx)
    diag = momentum_diagonal(alpha, uc, volume, dt, rho).reshape(nz, ny, nx)
    return {"time": t, "drag_N": float(force.sum()),
            "transmitted_N": transmitted_force(force, diag), "collision_fz_N": collision_fz}


def append_budget(path: Path, row: dict[str, float], name: str) -> None:
    """Append one row (time written as ``name``) to ``coupling.csv``, header first;
    a failed write leaves no partial row."""
    buf = io.StringIO()
    w = csv.writer(buf)
    if not path.is_file():
        w.writerow(BUDGET_COLUMNS)
    w.writerow([name] + [f"{row[c]:.9g}" for c in BUDGET_COLUMNS[1:]])
    with open(path, "a", newline="") as fh:
        size = fh.tell()
        try:
            fh.write(buf.getvalue())
            fh.flush()
        except OSError:
            fh.truncate(size)
            raise
