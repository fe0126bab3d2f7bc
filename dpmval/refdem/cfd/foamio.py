"""A DPMFoam bed case's gas fields on refdem's box layout (the comparison tests read them).

blockMesh's face order (internal faces by owner, then neighbour; boundary faces patch by
patch in the order of the block's faces) is read from the case's own ``owner`` and
``neighbour`` files, not assumed: each face is placed by the cells it joins, so
``phi.air`` lands on :mod:`.mesh`'s +d oriented face arrays.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import numpy as np

from dpmval.foam.readers import read_internal, read_label_list, read_vol_field
from dpmval.refdem.cfd.mesh import PATCHES, BoxMesh


def _boundary_patches(case: Path) -> dict[str, tuple[int, int]]:
    text = (case / "constant" / "polyMesh" / "boundary").read_text(encoding="utf-8")
    out = {}
    for m in re.finditer(r"(\w+)\s*\{[^}]*?nFaces\s+(\d+);\s*startFace\s+(\d+);", text):
        out[m.group(1)] = (int(m.group(3)), int(m.group(2)))
    return out


class FaceMap:
    """Where each OpenFOAM face of the case lies in the (d, index) face arrays."""

    def __init__(self, case: Path, mesh: BoxMesh):
        poly = Path(case) / "constant" / "polyMesh"
        owner = read_label_list(poly / "owner")
        neighbour = read_label_list(poly / "neighbour")
        nx, ny, _ = mesh.cells
        n_int = len(neighbour)
        self.mesh = mesh
        self.n_internal = n_int
        ijk = np.stack(np.unravel_index(owner, mesh.shape), axis=1)  # (iz, iy, ix)
        step = neighbour - owner[:n_int]
        self.internal = []
        for d, k in enumerate((1, nx, nx * ny)):
            sel = np.flatnonzero(step == k)
            idx = ijk[sel].copy()
            idx[:, 2 - d] += 1  # the face above the owner along d
            self.internal.append((sel, idx))
        self.patches = _boundary_patches(Path(case))
        self.boundary: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = {}
        for (d, side), name in PATCHES.items():
            start, size = self.patches[name]
            faces = np.arange(start, start + size)
            idx = ijk[faces]
            at = idx[:, 2 - d] == (0 if side == 0 else mesh.cells[d] - 1)
            # a patch of two opposite sides (walls, frontAndBack): keep this side's faces;
            # a one-cell-wide direction leaves both, told apart by the face's order below
            sel = faces[at] - start
            face_idx = idx[at].copy()
            if side == 1:
                face_idx[:, 2 - d] += 1
            self.boundary[(d, side)] = (sel, face_idx)

    def surface(self, internal: np.ndarray, patches: dict[str, np.ndarray]) -> list[np.ndarray]:
        """+d oriented face arrays of a surfaceScalarField (OpenFOAM's boundary values are
        outward: negated on low sides)."""
        out = [np.zeros(self.mesh.face_shape(d)) for d in range(3)]
        for d, (sel, idx) in enumerate(self.internal):
            out[d][idx[:, 0], idx[:, 1], idx[:, 2]] = internal[sel]
        for (d, side), (sel, idx) in self.boundary.items():
            vals = np.asarray(patches[PATCHES[(d, side)]], float)
            vals = np.broadcast_to(vals, (self.patches[PATCHES[(d, side)]][1],))[sel]
            out[d][idx[:, 0], idx[:, 1], idx[:, 2]] = vals if side == 1 else -vals
        return out

    def patch_values(self, values: np.ndarray, d: int, side: int) -> np.ndarray:
        """A patch's face values (vector (n, 3) or scalar (n,)) on its layer (.., a, b)."""
        sel, idx = self.boundary[(d, side)]
        vals = np.asarray(values, float)
        n = self.patches[PATCHES[(d, side)]][1]
        if vals.ndim == 0:
            vals = np.full(n, float(vals))
        elif vals.shape == (3,):
            vals = np.broadcast_to(vals, (n, 3))
        vals = vals[sel]
        shape = list(self.mesh.shape)
        del shape[2 - d]
        keep = [k for k in range(3) if k != 2 - d]
        out = np.zeros((*shape, 3) if vals.ndim == 2 else shape)
        out[idx[:, keep[0]], idx[:, keep[1]]] = vals
        return np.moveaxis(out, -1, 0) if vals.ndim == 2 else out


def cells(values: object, mesh: BoxMesh) -> np.ndarray:
    """Cell values (n,) or (n, 3) as (nz, ny, nx) or (3, nz, ny, nx)."""
    a = np.asarray(values, float)
    if a.ndim == 0:
        return np.full(mesh.shape, float(a))
    if a.ndim == 1 and a.shape == (3,):
        return np.broadcast_to(a[:, None, None, None], (3, *mesh.shape)).copy()
    if a.ndim == 2:
        return np.moveaxis(a.reshape(*mesh.shape, 3), -1, 0)
    return a.reshape(mesh.shape)


def read_gas(case: Path, time: str, mesh: BoxMesh, fmap: FaceMap | None = None
             ) -> dict[str, Any]:
    """U.air, p (with the fixedFluxPressure patches' gradients), phi.air, alpha.air and the
    cloud's UTrans/UCoeff of one written time."""
    case = Path(case)
    fmap = fmap or FaceMap(case, mesh)
    folder = case / time
    out: dict[str, Any] = {}
    u = read_vol_field(folder / "U.air")
    out["U"] = cells(u.internal, mesh)
    out["Ub"] = {s: fmap.patch_values(np.asarray(u.patches[PATCHES[s]]["value"]), *s)
                 for s in PATCHES if "value" in u.patches[PATCHES[s]]}
    pf = read_vol_field(folder / "p")
    out["p"] = cells(pf.internal, mesh)
    out["pb"] = {s: fmap.patch_values(np.asarray(pf.patches[PATCHES[s]]["value"]), *s)
                 for s in PATCHES if "value" in pf.patches[PATCHES[s]]}
    out["pgrad"] = {s: fmap.patch_values(np.asarray(pf.patches[PATCHES[s]]["gradient"]), *s)
                    for s in PATCHES if "gradient" in pf.patches[PATCHES[s]]}
    if (folder / "phi.air").is_file():
        ph = read_vol_field(folder / "phi.air")
        out["phi"] = fmap.surface(np.asarray(ph.internal, float),
                                  {k: np.asarray(v.get("value", 0.0), float)
                                   for k, v in ph.patches.items()})
    if (folder / "alpha.air").is_file():
        out["alpha"] = cells(read_vol_field(folder / "alpha.air").internal, mesh)
    for name in ("UTrans", "UCoeff"):
        path = folder / f"kinematicCloud:{name}"
        if path.is_file():
            out[name] = cells(read_internal(path), mesh)
    return out
