"""refdem's cloud on numba's threads gives the serial kernels' results to the bit.

Why it matters: refdem's agreement with DPMFoam (tests/test_refdem_cfd.py, the collision
traces at 1e-9) and its exact restarts are stated for the serial sums; the threaded
kernels (:mod:`dpmval.refdem.cfd.parcloud`) keep every sum's order. The quick bed, with
the velocities stirred after the injection step so that tracks cross cell faces and
rebound at walls and the Verlet list is rebuilt: serial kernels, one thread, two threads,
and two threads with the tracks' slots too few (their serial re-track) agree in every
array of the state, bit for bit; so do two beds stepped at once on two Python threads
(the local runner runs cases on threads; numba's workqueue layer must not be entered
twice at once: :data:`dpmval.refdem.cfd.parcloud.LOCK`). The threads are OpenMP's, with
their passive wait policy (faster than workqueue's on the bubbling bed, measured in
docs/refdem-cfd.md): the solver's Debian packages bring libgomp, so a machine set up by
``make test`` runs them.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numba
import numpy as np
import pytest

from dpmval.execution.refdem_bed import build
from dpmval.refdem.cfd import parcloud
from dpmval.scenes.bed.scene import BedScene

STEPS = 8
PARAMS = {"u_over_umf": 2.0, "np": 1, "end_time": 2e-4, "write_interval": 2e-4}


def _run(case: Path, params: dict, **kw) -> dict[str, np.ndarray]:
    slots = kw.pop("slots", None)
    system = build(case, params)
    system.serial = kw.get("serial", False)
    system.threads = 1 if system.serial else parcloud.set_threads(kw.get("threads"))
    if slots is not None:
        n = len(system.p.d)
        system.bufc = np.zeros((n, slots), dtype=np.int64)
        system.bufv = np.zeros((n, slots, 4))
    system.step()
    system.p.v += np.random.default_rng(7).normal(0.0, 0.3, system.p.v.shape)
    rebuilt = 0
    for _ in range(STEPS):
        before = system.nb_j
        system.step()
        rebuilt += system.nb_j.ctypes.data != before.ctypes.data
    out = dict(system.arrays())
    out["utrans"], out["ucoeff"] = system.utrans, system.ucoeff
    out["rebuilt"] = np.array(rebuilt)
    return {k: np.array(v, copy=True) for k, v in out.items()}


def test_threads_are_bit_identical_to_the_serial_cloud(tmp_path: Path) -> None:
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("numba has one thread here")
    scene = BedScene()
    params = scene.resolve(PARAMS, profile="quick")
    case = tmp_path / "case"
    scene.render(params, case)
    ref = _run(case, params, serial=True)
    assert int(ref["rebuilt"]) > 0  # the list was rebuilt at least once
    with ThreadPoolExecutor(2) as pool:
        pair = [pool.submit(_run, case, params, threads=2) for _ in range(2)]
        together = [f.result() for f in pair]
    runs = [_run(case, params, threads=1), _run(case, params, threads=2),
            _run(case, params, threads=2, slots=2), *together]
    for kw, got in zip(("1", "2", "2, 2 slots", "together a", "together b"), runs,
                       strict=True):
        for k, v in ref.items():
            assert got[k].dtype == v.dtype and got[k].shape == v.shape, (kw, k)
            assert got[k].tobytes() == v.tobytes(), (kw, k)
    parcloud.set_threads()
    assert numba.threading_layer() == "omp"
    assert os.environ["OMP_WAIT_POLICY"] == "PASSIVE"


def test_thread_count_follows_the_affinity_mask(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("NUMBA_NUM_THREADS", raising=False)
    want = min(len(os.sched_getaffinity(0)), numba.config.NUMBA_NUM_THREADS)
    assert parcloud.default_threads() == want
    monkeypatch.setenv("NUMBA_NUM_THREADS", "1")
    assert parcloud.default_threads() == 1
