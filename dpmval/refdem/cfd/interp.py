"""cellPoint interpolation of the gas velocity to the particles, as DPMFoam v1912 does it.

interpolationCellPoint (interpolationCellPointI.H 69-96) evaluates, in the tet of the
cell's decomposition that holds the particle, ``psi[cell] w0 + psip[a] w1 + psip[b] w2
+ psip[c] w3`` with the particle's barycentric coordinates, where ``psip`` are the point
values of volPointInterpolation (volPointInterpolation.C 157-243,
volPointInterpolate.C 273-341): inverse-distance weights of the surrounding cell centres
for an internal point, of the surrounding boundary face centres (their patch values) for
a boundary point, then the point constraints (symmetry planes: no normal component).

The tets of a box cell: the cell centre and, for each face, the two triangles of the fan
from the face's base point (point 0: its low-low corner) along the diagonal to the
high-high corner (tetIndices::faceTriIs; :mod:`.mesh`).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp

from dpmval.refdem.cfd.fv import SIDES
from dpmval.refdem.cfd.jit import njit
from dpmval.refdem.cfd.mesh import PATCHES, BoxMesh


def _boundary_face_centres(mesh: BoxMesh) -> list[tuple[tuple[int, int], np.ndarray]]:
    """Per patch side, its faces' centres (layer shape, 3) in :mod:`.fv`'s layer order."""
    out = []
    c = [mesh.centres(k) for k in range(3)]
    for d, side in SIDES:
        coords = [c[0], c[1], c[2]]
        coords[d] = np.array([mesh.lo[d] if side == 0 else mesh.hi[d]])
        z, y, x = np.meshgrid(coords[2], coords[1], coords[0], indexing="ij")
        pts = np.stack([x, y, z], axis=-1)
        out.append(((d, side), np.squeeze(pts, axis=2 - d)))
    return out


class PointInterpolation:
    """volPointInterpolation on the box: a sparse map from [cell values; boundary face
    values] to point values, and the symmetry-plane constraint."""

    def __init__(self, mesh: BoxMesh):
        self.mesh = mesh
        nx, ny, nz = mesh.cells
        px, py, pz = (mesh.points(k) for k in range(3))
        self.point_shape = (nz + 1, ny + 1, nx + 1)
        npts = (nx + 1) * (ny + 1) * (nz + 1)
        pid = np.arange(npts).reshape(self.point_shape)
        cid = np.arange(mesh.n_cells).reshape(mesh.shape)
        rows: list[int] = []
        cols: list[int] = []
        vals: list[float] = []
        cx, cy, cz = (mesh.centres(k) for k in range(3))
        # internal points: 1/|p - C| of the eight cells, normalised (makeInternalWeights)
        for iz in range(1, nz):
            for iy in range(1, ny):
                for ix in range(1, nx):
                    cells = [(iz - a, iy - b, ix - e) for a in (0, 1) for b in (0, 1)
                             for e in (0, 1)]
                    inv = [1.0 / math.dist((px[ix], py[iy], pz[iz]),
                                           (cx[k[2]], cy[k[1]], cz[k[0]])) for k in cells]
                    total = sum(inv)
                    rows += [int(pid[iz, iy, ix])] * 8
                    cols += [int(cid[k]) for k in cells]
                    vals += [w / total for w in inv]
        # boundary points: 1/|p - Cf| of the adjacent boundary faces (makeBoundaryWeights)
        offset = mesh.n_cells
        face_lists = []
        for s, centres in _boundary_face_centres(mesh):
            fid = offset + np.arange(centres[..., 0].size).reshape(centres.shape[:-1])
            offset += centres[..., 0].size
            face_lists.append((s, centres, fid))
        self.n_sources = offset
        acc: dict[int, list[tuple[int, float]]] = {}
        for (d, side), centres, fid in face_lists:
            # the four corner points of each face of this layer
            layer = [k for k in range(3) if k != d]     # tangential directions (low first)
            grid = [px, py, pz]
            for idx in np.ndindex(fid.shape):
                # idx is over (layer axes in z, y, x order restricted): map to (i_a, i_b)
                ia, ib = idx[1], idx[0]                 # fastest = lower direction index
                c = centres[idx]
                for da in (0, 1):
                    for db in (0, 1):
                        ijk = [0, 0, 0]
                        ijk[d] = 0 if side == 0 else mesh.cells[d]
                        ijk[layer[0]] = ia + da
                        ijk[layer[1]] = ib + db
                        p = (grid[0][ijk[0]], grid[1][ijk[1]], grid[2][ijk[2]])
                        acc.setdefault(int(pid[ijk[2], ijk[1], ijk[0]]), []).append(
                            (int(fid[idx]), 1.0 / math.dist(p, c)))
        for point, lst in acc.items():
            tot = sum(w for _, w in lst)
            for f, w in lst:
                rows.append(point)
                cols.append(f)
                vals.append(w / tot)
        self.weights = sp.csr_matrix((vals, (rows, cols)), shape=(npts, self.n_sources))
        # symmetry point constraint (basicSymmetryPointPatchField::evaluate): the points
        # on a frontAndBack plane lose their normal component
        self.symmetry = {d: np.concatenate([pid[(slice(None),) * (2 - d) + (0,)].ravel(),
                                            pid[(slice(None),) * (2 - d) + (-1,)].ravel()])
                         for (d, _), name in PATCHES.items() if name == "frontAndBack"}

    def point_values(self, U: np.ndarray, Ub: dict[tuple[int, int], np.ndarray]) -> np.ndarray:
        """Point values (npoints, 3) of the cell field ``U`` (3, nz, ny, nx) with boundary
        values ``Ub``."""
        src = np.concatenate([U.reshape(3, -1)] + [Ub[s].reshape(3, -1) for s in SIDES],
                             axis=1)
        out = np.ascontiguousarray(self.weights @ src.T)
        for d, pts in self.symmetry.items():
            out[pts, d] = 0.0
        return out


@njit(cache=True, inline="always")
def _pid(q0: int, q1: int, q2: int, nx: int, ny: int) -> int:
    return q0 + (nx + 1) * (q1 + (ny + 1) * q2)


@njit(cache=True, inline="always")
def cell_point(x0: float, x1: float, x2: float, cell: int, lo0: float, lo1: float,
               lo2: float, h0: float, h1: float, h2: float, nx: int, ny: int,
               uc: np.ndarray, up: np.ndarray) -> tuple[float, float, float]:
    """The cellPoint value at (x0, x1, x2) in cell ``cell`` (flat label): ``uc`` cell
    values (ncells, 3), ``up`` point values (npoints, 3); the box's low corner ``lo``,
    the cell size ``h`` and (nx, ny)."""
    ix = cell % nx
    iy = (cell // nx) % ny
    iz = cell // (nx * ny)
    r0 = (x0 - (lo0 + (ix + 0.5) * h0)) / (0.5 * h0)
    r1 = (x1 - (lo1 + (iy + 0.5) * h1)) / (0.5 * h1)
    r2 = (x2 - (lo2 + (iz + 0.5) * h2)) / (0.5 * h2)
    a0, a1, a2 = abs(r0), abs(r1), abs(r2)
    # the face pyramid holding the point: the largest |r_k|; (ri, rj) its face's axes
    if a0 >= a1 and a0 >= a2:
        a, ri, rj, side = a0, r1, r2, r0 > 0.0
    elif a1 >= a2:
        a, ri, rj, side = a1, r0, r2, r1 > 0.0
    else:
        a, ri, rj, side = a2, r0, r1, r2 > 0.0
    if a <= 0.0:
        return uc[cell, 0], uc[cell, 1], uc[cell, 2]
    s = min(max(0.5 * (ri / a + 1.0), 0.0), 1.0)
    t = min(max(0.5 * (rj / a + 1.0), 0.0), 1.0)
    k = 0 if (a0 >= a1 and a0 >= a2) else (1 if a1 >= a2 else 2)
    b0, b1, b2 = ix, iy, iz
    if k == 0:
        b0 += int(side)
        p00 = _pid(b0, b1, b2, nx, ny)
        p11 = _pid(b0, b1 + 1, b2 + 1, nx, ny)
        pm = _pid(b0, b1 + 1, b2, nx, ny) if s >= t else _pid(b0, b1, b2 + 1, nx, ny)
    elif k == 1:
        b1 += int(side)
        p00 = _pid(b0, b1, b2, nx, ny)
        p11 = _pid(b0 + 1, b1, b2 + 1, nx, ny)
        pm = _pid(b0 + 1, b1, b2, nx, ny) if s >= t else _pid(b0, b1, b2 + 1, nx, ny)
    else:
        b2 += int(side)
        p00 = _pid(b0, b1, b2, nx, ny)
        p11 = _pid(b0 + 1, b1 + 1, b2, nx, ny)
        pm = _pid(b0 + 1, b1, b2, nx, ny) if s >= t else _pid(b0, b1 + 1, b2, nx, ny)
    # the triangle of the face's split along its low-low to high-high diagonal
    if s >= t:
        w00, wm, w11 = a * (1.0 - s), a * (s - t), a * t
    else:
        w00, wm, w11 = a * (1.0 - t), a * (t - s), a * s
    wc = 1.0 - a
    return (uc[cell, 0] * wc + up[p00, 0] * w00 + up[pm, 0] * wm + up[p11, 0] * w11,
            uc[cell, 1] * wc + up[p00, 1] * w00 + up[pm, 1] * wm + up[p11, 1] * w11,
            uc[cell, 2] * wc + up[p00, 2] * w00 + up[pm, 2] * wm + up[p11, 2] * w11)
