"""Finite-volume pieces of OpenFOAM v1912 on the box mesh (:mod:`.mesh`'s array layout).

Only what the bed case's fvSchemes selects (case_templates/bed/system/fvSchemes.j2):
linear interpolation (weights 1/2 on a uniform mesh), Gauss linear gradients with
gaussGrad's boundary correction, Gauss divergence by surfaceIntegrate, the reconstruct
of a face field to cells, and an lduMatrix-like operator (diagonal, one coefficient per
face side, per-component boundary coefficients) assembled into a sparse matrix. Source
lines are cited in docs/refdem-cfd.md.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from dpmval.refdem.cfd.mesh import BoxMesh

VSMALL = 1e-300  # OpenFOAM's VSMALL for double
SMALL = 1e-15    # OpenFOAM's SMALL for double

SIDES = ((0, 0), (0, 1), (1, 0), (1, 1), (2, 0), (2, 1))


def cell_axis(d: int, ndim: int = 3) -> int:
    """Array axis of direction ``d`` in a field whose last three axes are (z, y, x)."""
    return ndim - 1 - d


def _sl(ndim: int, axis: int, s: slice | int) -> tuple:
    idx: list[slice | int] = [slice(None)] * ndim
    idx[axis] = s
    return tuple(idx)


def boundary_cells(a: np.ndarray, d: int, side: int) -> np.ndarray:
    """The cell layer of ``a`` next to boundary (d, side) (the patchInternalField)."""
    return a[_sl(a.ndim, cell_axis(d, a.ndim), 0 if side == 0 else -1)]


def faces(a: np.ndarray, d: int, b0: np.ndarray, b1: np.ndarray) -> np.ndarray:
    """Face values along ``d``: linear interpolation inside, ``b0``/``b1`` on the low/high
    boundary (surfaceInterpolationScheme::interpolate: boundary = the patch values)."""
    ax = cell_axis(d, a.ndim)
    inner = 0.5 * (a[_sl(a.ndim, ax, slice(None, -1))] + a[_sl(a.ndim, ax, slice(1, None))])
    return np.concatenate([np.expand_dims(b0, ax), inner, np.expand_dims(b1, ax)], axis=ax)


def faces_zero_gradient(a: np.ndarray, d: int) -> np.ndarray:
    """Face values along ``d`` with the boundary values equal to the adjacent cells'."""
    return faces(a, d, boundary_cells(a, d, 0), boundary_cells(a, d, 1))


def face_diff(f: np.ndarray, d: int) -> np.ndarray:
    """Per cell, high face minus low face along ``d`` (the cell's share of a surface sum of
    an oriented face field: surfaceIntegrate times V)."""
    ax = cell_axis(d, f.ndim)
    return f[_sl(f.ndim, ax, slice(1, None))] - f[_sl(f.ndim, ax, slice(None, -1))]


def face_sum(f: np.ndarray, d: int) -> np.ndarray:
    """Per cell, the sum of its two faces along ``d`` (fvc::surfaceSum of an axis-aligned
    face field: owner and neighbour both get the face value)."""
    ax = cell_axis(d, f.ndim)
    return f[_sl(f.ndim, ax, slice(1, None))] + f[_sl(f.ndim, ax, slice(None, -1))]


def inner_faces(f: np.ndarray, d: int) -> np.ndarray:
    """The internal faces of a face field along ``d``."""
    return f[_sl(f.ndim, cell_axis(d, f.ndim), slice(1, -1))]


def boundary_face(f: np.ndarray, d: int, side: int) -> np.ndarray:
    """The boundary layer (d, side) of a face field."""
    return f[_sl(f.ndim, cell_axis(d, f.ndim), 0 if side == 0 else -1)]


def set_boundary_face(f: np.ndarray, d: int, side: int, value: np.ndarray | float) -> None:
    f[_sl(f.ndim, cell_axis(d, f.ndim), 0 if side == 0 else -1)] = value


def surface_integrate(flux: tuple[np.ndarray, np.ndarray, np.ndarray]) -> np.ndarray:
    """Sum over each cell's faces of the outward flux (fvc::surfaceIntegrate times V)."""
    return face_diff(flux[0], 0) + face_diff(flux[1], 1) + face_diff(flux[2], 2)


def reconstruct(mesh: BoxMesh, s: tuple[np.ndarray, np.ndarray, np.ndarray]) -> np.ndarray:
    """fvc::reconstruct of a flux-like face field (+d oriented) to a cell vector:
    inv(sum Sf Sf/|Sf|) & sum (Sf/|Sf|) s, i.e. component d = (s_low + s_high)/(2 A_d)."""
    a = mesh.area
    return np.stack([face_sum(s[d], d) / (2.0 * a[d]) for d in range(3)])


class Topology:
    """Owner/neighbour labels of the internal faces of each direction (flat cell labels)."""

    def __init__(self, mesh: BoxMesh):
        self.mesh = mesh
        label = np.arange(mesh.n_cells).reshape(mesh.shape)
        self.owner = []
        self.neighbour = []
        for d in range(3):
            ax = cell_axis(d)
            self.owner.append(label[_sl(3, ax, slice(None, -1))].ravel())
            self.neighbour.append(label[_sl(3, ax, slice(1, None))].ravel())
        self.rows = np.concatenate([label.ravel(), *self.owner, *self.neighbour])
        self.cols = np.concatenate([label.ravel(), *self.neighbour, *self.owner])
        # the CSR pattern, once: data in COO order scattered through this permutation
        n = mesh.n_cells
        coo = sp.coo_matrix((np.arange(1, len(self.rows) + 1, dtype=float),
                             (self.rows, self.cols)), shape=(n, n)).tocsr()
        coo.sort_indices()
        self.indptr = coo.indptr.copy()
        self.indices = coo.indices.copy()
        self.perm = (coo.data - 1).astype(np.int64)

    def matrix(self, diag: np.ndarray, upper: list[np.ndarray], lower: list[np.ndarray]
               ) -> sp.csr_matrix:
        """The sparse matrix of an lduMatrix: ``upper[d]`` is the coefficient in the owner's
        row of the neighbour's value, ``lower[d]`` the neighbour's row's of the owner's."""
        coo = np.concatenate([diag.ravel(), *(u.ravel() for u in upper),
                              *(lo.ravel() for lo in lower)])
        n = self.mesh.n_cells
        return sp.csr_matrix((coo[self.perm], self.indices.copy(), self.indptr.copy()),
                             shape=(n, n))


def solve(a: sp.csr_matrix, b: np.ndarray) -> np.ndarray:
    """A direct sparse solve (SuperLU): exact to round-off, where the solvers of the case
    stop at their tolerances (the comparison tests measure what that leaves)."""
    return spla.spsolve(a.tocsc(), b.ravel())
