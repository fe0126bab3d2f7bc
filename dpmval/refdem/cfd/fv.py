"""Finite-volume pieces of OpenFOAM v1912 on the box mesh (:mod:`.mesh`'s array layout).

The face and cell-layer indexing in which :mod:`.gas` states the pressure part of a
step: linear interpolation (weights 1/2 on a uniform mesh), boundary layers, Gauss
divergence by surfaceIntegrate, the owner/neighbour labels of the internal faces.
Source lines are cited in docs/refdem-cfd.md.
"""

from __future__ import annotations

import numpy as np

from dpmval.refdem.cfd.mesh import BoxMesh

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


def face_diff(f: np.ndarray, d: int) -> np.ndarray:
    """Per cell, high face minus low face along ``d`` (the cell's share of a surface sum of
    an oriented face field: surfaceIntegrate times V)."""
    ax = cell_axis(d, f.ndim)
    return f[_sl(f.ndim, ax, slice(1, None))] - f[_sl(f.ndim, ax, slice(None, -1))]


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
