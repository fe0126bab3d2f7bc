"""The gas's linear systems, solved to round-off (the case's solvers stop at tolerances).

* the pressure equation (symmetric positive definite once the top fixes p): a banded
  Cholesky factorisation (LAPACK dpbtrf through scipy) in blockMesh's cell order, whose
  bandwidth is nx*ny; the two pressure correctors of a step share it (same matrix).
  Measured on the paper's mesh: 7-11 ms of CPU per factorisation, where conjugate
  gradients preconditioned by the constant-coefficient Laplacian (by discrete cosine
  transforms) took 16-19 iterations and 9-16 ms per solve: alphacf*rAUcf varies 2.3-fold
  over a packed bed;
* the momentum equation (diagonally dominant by alpha/dt and the drag): symmetric
  Gauss-Seidel sweeps until the residual stops falling (at round-off).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from dpmval.refdem.cfd.fv import Topology
from dpmval.refdem.cfd.jit import njit

#: the largest relative residual the Gauss-Seidel solve accepts (it stops at round-off,
#: ~1e-16, unless the matrix is far from diagonally dominant)
GS_TOLERANCE = 1e-13


class BandedSPD:
    """K = diag + symmetric face couplings, factorised once, solved many times."""

    def __init__(self, topo: Topology, diag: np.ndarray, off: list[np.ndarray]):
        nx, ny, _ = topo.mesh.cells
        n = topo.mesh.n_cells
        bw = nx * ny
        ab = np.zeros((bw + 1, n))
        ab[bw] = diag.ravel()
        for d, k in enumerate((1, nx, nx * ny)):
            ab[bw - k, topo.neighbour[d]] = off[d].ravel()
        self.shape = diag.shape
        self.factor = sla.cholesky_banded(ab, overwrite_ab=True, check_finite=False)

    def solve(self, b: np.ndarray) -> np.ndarray:
        return sla.cho_solve_banded((self.factor, False), b.ravel(),
                                    check_finite=False).reshape(self.shape)


@njit(cache=True)
def _sgs(indptr, indices, offdata, diag, b, x, tol, max_sweeps):
    """Symmetric Gauss-Seidel on (diag + off) x = b until |r|_1 <= tol |b|_1 (or no
    progress); returns the number of sweeps."""
    n = b.shape[0]
    bnorm = 0.0
    for i in range(n):
        bnorm += abs(b[i])
    if bnorm == 0.0:
        bnorm = 1.0
    last = np.inf
    for sweep in range(max_sweeps):
        for i in range(n):
            s = b[i]
            for e in range(indptr[i], indptr[i + 1]):
                s -= offdata[e] * x[indices[e]]
            x[i] = s / diag[i]
        for i in range(n - 1, -1, -1):
            s = b[i]
            for e in range(indptr[i], indptr[i + 1]):
                s -= offdata[e] * x[indices[e]]
            x[i] = s / diag[i]
        res = 0.0
        for i in range(n):
            s = b[i] - diag[i] * x[i]
            for e in range(indptr[i], indptr[i + 1]):
                s -= offdata[e] * x[indices[e]]
            res += abs(s)
        if res <= tol * bnorm or res >= last:
            return sweep + 1
        last = res
    return max_sweeps


class OffDiagonal:
    """The face couplings of an lduMatrix as CSR rows (the diagonal kept apart)."""

    def __init__(self, topo: Topology, upper: list[np.ndarray], lower: list[np.ndarray]):
        a = topo.matrix(np.zeros(topo.mesh.shape), upper, lower)
        a.eliminate_zeros()
        self.a = a
        self.shape = topo.mesh.shape

    def dot(self, x: np.ndarray) -> np.ndarray:
        return (self.a @ x.ravel()).reshape(self.shape)

    def solve(self, diag: np.ndarray, b: np.ndarray, x0: np.ndarray) -> np.ndarray:
        """(diag + off) x = b by symmetric Gauss-Seidel from ``x0``."""
        x = np.ascontiguousarray(x0, float).ravel().copy()
        _sgs(self.a.indptr, self.a.indices, self.a.data, np.ascontiguousarray(diag.ravel()),
             np.ascontiguousarray(b.ravel()), x, GS_TOLERANCE, 200)
        return x.reshape(self.shape)

