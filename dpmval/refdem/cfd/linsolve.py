"""The gas's linear systems, solved to round-off (the case's solvers stop at tolerances).

* the pressure equation (symmetric positive definite once the top fixes p): a banded
  Cholesky factorisation (LAPACK dpbtrf through scipy) in blockMesh's cell order, whose
  bandwidth is nx*ny; the two pressure correctors of a step share it (same matrix).
  Measured on the paper's mesh: 7-11 ms of CPU per factorisation, where conjugate
  gradients preconditioned by the constant-coefficient Laplacian (by discrete cosine
  transforms) took 16-19 iterations and 9-16 ms per solve: alphacf*rAUcf varies 2.3-fold
  over a packed bed. The factorisation may run on a worker thread (``background``): the
  matrix is known before the momentum predictor, which then runs beside it (LAPACK
  releases the GIL; one thread, so OpenBLAS stays at one thread of its own);
* the momentum equation (diagonally dominant by alpha/dt and the drag): symmetric
  Gauss-Seidel sweeps until the residual stops falling (at round-off):
  :func:`dpmval.refdem.cfd.gaskern.sgs_solve`.
"""

from __future__ import annotations

import threading
from concurrent.futures import Future, ThreadPoolExecutor

import numpy as np
import scipy.linalg as sla

from dpmval.refdem.cfd.fv import Topology

#: the largest relative residual the Gauss-Seidel solve accepts (it stops at round-off,
#: ~1e-16, unless the matrix is far from diagonally dominant)
GS_TOLERANCE = 1e-13

_POOL: list[ThreadPoolExecutor] = []
_POOL_LOCK = threading.Lock()


def _factorise(ab: np.ndarray) -> np.ndarray:
    return sla.cholesky_banded(ab, overwrite_ab=True, check_finite=False)


def _in_background(ab: np.ndarray) -> Future[np.ndarray]:
    """The factorisation of ``ab`` on the worker thread. Returns once the worker has
    started it: the worker then holds the GIL only until LAPACK releases it, where a
    caller running on would keep the worker waiting for the GIL up to the interpreter's
    switch interval (5 ms, the factorisation's own length)."""
    with _POOL_LOCK:
        if not _POOL:
            _POOL.append(ThreadPoolExecutor(1, thread_name_prefix="refdem-pressure"))
    started = threading.Event()

    def job() -> np.ndarray:
        started.set()
        return _factorise(ab)

    future = _POOL[0].submit(job)
    started.wait()
    return future


class BandedSPD:
    """K = diag + symmetric face couplings, factorised once, solved many times."""

    def __init__(self, topo: Topology, diag: np.ndarray, off: list[np.ndarray],
                 background: bool = False):
        nx, ny, _ = topo.mesh.cells
        n = topo.mesh.n_cells
        bw = nx * ny
        ab = np.zeros((bw + 1, n))
        ab[bw] = diag.ravel()
        for d, k in enumerate((1, nx, nx * ny)):
            ab[bw - k, topo.neighbour[d]] = off[d].ravel()
        self.shape = diag.shape
        self._job = _in_background(ab) if background else None
        self._factor = None if background else _factorise(ab)

    @property
    def factor(self) -> np.ndarray:
        """The Cholesky factor (waits for the worker's)."""
        if self._factor is None:
            assert self._job is not None
            self._factor = self._job.result()
            self._job = None
        return self._factor

    def solve(self, b: np.ndarray) -> np.ndarray:
        return sla.cho_solve_banded((self.factor, False), b.ravel(),
                                    check_finite=False).reshape(self.shape)

