"""The generic impact scene: two spheres, or a sphere and a plane wall, in DPMFoam.

What the scene leaves out, and why: the fluid is uncoupled (``coupled false``), there
is no drag and no gravity, so only the contact forces act; the mesh is one cell a few
diameters wide (the +x face is the wall of a wall impact); the particles start ~2.5 steps
of approach apart (first contact placed mid-sub-cycle, see ``collision_params``) and the
run stops ~1.3 Hertz contact times later (2x with cohesion).

Particles are not injected: ``0/lagrangian/kinematicCloud`` holds every field
``KinematicParcel``/``CollidingParcel::readFields`` reads with MUST_READ, which gives
each particle its own d, rho, U and angularMomentum. E and nu are cloud-wide in OpenFOAM
(``constantProperties``): both particles share them; the wall model has its own.

No time folders are written. ``dataCloud`` function objects write one small text file
per field and step (``postProcessing/trace/<field>/``, full double precision); while
DPMFoam runs, :class:`TraceCollector` reads and deletes every completed step's files
(on the runner's ``Time =`` callback), so a case never holds more than a step or two of
them; the result is one ``trace.npz`` (a :class:`CollisionTrace`) in the case. A case run
by hand with ``./Allrun`` keeps its files until :meth:`CollisionScene.collect` reads it.
(``particleTracks`` does not work here: in v1912 it samples on face hits, ``postFace``,
not per step; ``vtkCloud`` writes float32 and rewrites its ``.series`` index every step,
2.5x slower.)

``backend="refdem"`` (or ``refdem-kept``) runs the same impact on the reference DEM
instead: a runner registered in :mod:`.collision_backends` by the execution layer writes
the same ``trace.npz``, and :meth:`CollisionScene.collect` reads either alike.
"""

from __future__ import annotations

import math
import os
import shutil
from pathlib import Path
from typing import Any

import numpy as np

from dpmval.errors import HarnessError, ParameterError
from dpmval.foam.mesh_cache import block_mesh
from dpmval.foam.runner import run_solver
from dpmval.foam.writers import write_initial_cloud
from dpmval.metrics.collision import collision_metrics, theoretical_impulse
from dpmval.metrics.trace import CollisionTrace
from dpmval.physics import hertz_impact, restitution_from_alpha
from dpmval.scenes.base import Scene
from dpmval.scenes.collision import params as collision_params
from dpmval.scenes.collision.backends import get_runner
from dpmval.scenes.collision.oblique import oblique_fields
from dpmval.scenes.collision.paper_cases import base_params
from dpmval.scenes.collision.params import (
    COLLISION_SPEC,
    check_collision_params,
    contact_constants,
    initial_geometry,
    pair_alpha,
    wall_alpha,
)

TRACE_DIR = "postProcessing/trace"
TRACE_FIELDS = ("U", "f", "angularMomentum", "torque")
MAX_STEPS = 200_000        # a typo in dt should not start a day-long run


class CollisionScene(Scene):
    """Two-body impact; parameters in :data:`COLLISION_SPEC`."""

    name = "collision"
    spec = COLLISION_SPEC
    #: "paper": Table 1 case 1's inferred set-up (see inferences.md)
    profiles = {"smoke": {}, "quick": {"dt": 1e-6}, "paper": base_params()}
    result_version = "2"  # 2: tangential fields (collision_oblique.oblique_fields)

    # -- parameters ----------------------------------------------------------------
    def check(self, params: dict[str, Any]) -> None:
        check_collision_params(params)
        n = self.n_steps(params)
        if n > MAX_STEPS:
            raise ParameterError("dt", params["dt"],
                                 f"a step giving at most {MAX_STEPS} steps (this gives {n}; "
                                 "raise dt or set end_time)")

    def timing(self, params: dict[str, Any]) -> dict[str, float]:
        """Hertz contact time and the first-contact time that size the run."""
        return collision_params.timing(params)

    def n_steps(self, params: dict[str, Any]) -> int:
        """Fluid steps of the run (:func:`dpmval.scenes.collision.params.n_steps`)."""
        return collision_params.n_steps(params)

    # -- rendering -------------------------------------------------------------------
    def context(self, params: dict[str, Any]) -> dict[str, Any]:
        ctx = dict(params)
        geo = initial_geometry(params)
        n = self.n_steps(params)
        end_time = n * params["dt"]
        wall = params["target"] == "wall"
        centres = [np.array(geo["x1"])] + ([] if wall else [np.array(geo["x2"])])
        radii = [params["d1"] / 2] + ([] if wall else [params["d2"] / 2])
        speeds = [np.linalg.norm(params["u1"])] + ([] if wall
                                                    else [np.linalg.norm(params["u2"])])
        margin = max(speeds) * end_time + max(radii)
        lo = np.min([c - r for c, r in zip(centres, radii, strict=True)], axis=0) - margin
        hi = np.max([c + r for c, r in zip(centres, radii, strict=True)], axis=0) + margin
        if wall:
            hi[0] = geo["wall_x"]
        pa, wa = pair_alpha(params), wall_alpha(params)
        ctx.update(
            n_steps=n, end_time=end_time, box_min=[float(v) for v in lo],
            box_max=[float(v) for v in hi],
            max_interaction_distance=max(params["d1"], params["d2"]),
            pair_alpha=pa, pair_e=restitution_from_alpha(pa),
            wall_alpha_value=wa, wall_e=restitution_from_alpha(wa),
            wall_crs=(params["wall_collision_resolution_steps"]
                      or params["collision_resolution_steps"]),
            trace_fields=TRACE_FIELDS,
        )
        return ctx

    def write_extra(self, params: dict[str, Any], case_dir: Path) -> None:
        """Initial parcels as 0/lagrangian fields (each with its own d, rho, U, spin)."""
        geo = initial_geometry(params)
        idx = ["1"] if params["target"] == "wall" else ["1", "2"]
        write_initial_cloud(
            case_dir, xyz=[geo["x" + i] for i in idx], celli=[0] * len(idx),  # one cell
            d=[params["d" + i] for i in idx], rho=[params["rho" + i] for i in idx],
            u=[params["u" + i] for i in idx], omega=[params["omega" + i] for i in idx])

    # -- running ---------------------------------------------------------------------
    def run_case(self, case_dir: Path, params: dict[str, Any], *, np: int = 1,
                 timeout: float | None = None, progress: bool = True,
                 backend: str = "openfoam") -> None:
        if backend != "openfoam":  # refdem, refdem-kept (the A/B switch): a registered runner
            trace = get_runner(backend)(params, backend)
            np_save_trace(Path(case_dir) / "trace.npz", trace)
            return
        if np != 1:
            raise ParameterError("np", np, "1: a two-particle impact on one cell is serial")
        # the suite's 37 cases have 20 distinct boxes: a mesh made before is copied
        block_mesh(case_dir, timeout=timeout)
        # read and delete each step's trace files while DPMFoam runs: a fine-dt case
        # never holds more than a step or two of them on disk
        collector = TraceCollector(Path(case_dir) / TRACE_DIR, params["dt"])
        run_solver(case_dir, "DPMFoam", np=1, timeout=timeout, progress=progress,
                   on_time=collector.on_time)
        collector.ingest()
        np_save_trace(Path(case_dir) / "trace.npz", assemble_trace(collector.rows, params))
        shutil.rmtree(Path(case_dir) / TRACE_DIR, ignore_errors=True)

    def collect(self, case_dir: Path, params: dict[str, Any], *,
                backend: str = "openfoam") -> tuple[dict[str, Any], dict[str, Any]]:
        case_dir = Path(case_dir)
        if (case_dir / "trace.npz").is_file():
            trace = load_trace(case_dir / "trace.npz")
        else:  # a case run by hand (./Allrun): the step files are still there
            trace = read_trace(case_dir, params)
            np_save_trace(case_dir / "trace.npz", trace)
            shutil.rmtree(case_dir / TRACE_DIR, ignore_errors=True)
        cc = contact_constants(params)
        theory = theoretical_impulse(cc["m_star"], cc["v_n"], cc["e"])
        metrics = collision_metrics(trace, impulse_theory=theory)
        if metrics["contact"] and not metrics["separated"]:
            raise HarnessError(f"{case_dir}: the bodies had not separated by end_time="
                               f"{trace.t[-1]:.6g} s; set a larger end_time")
        if not metrics["contact"]:
            # a contact shorter than a step can fall entirely between two samples: fine,
            # as long as the bodies did rebound (that is what cases 8-10 are about)
            w0 = trace.u1[0] - (0 if trace.is_wall else trace.u2[0])
            w1 = trace.u1[-1] - (0 if trace.is_wall else trace.u2[-1])
            if float(np.dot(w0, w1)) > 0.999 * float(np.dot(w0, w0)):
                raise HarnessError(f"{case_dir}: no contact by end_time={trace.t[-1]:.6g} s; "
                                   "set a larger end_time or a smaller gap")
        h = hertz_impact(cc["e_star"], cc["r_star"], cc["m_star"], cc["v_n"])
        metrics.update(hertz_delta_max_m=h.delta_max_m, hertz_f_max_N=h.f_max_N,
                       hertz_t_contact_s=h.t_contact_s, e_input=cc["e"],
                       alpha_input=cc["alpha"], samples=len(trace.t))
        # tangential impulse, restitutions, spins, psi1/psi2 and their theory
        metrics.update(oblique_fields(trace, params))
        return metrics, trace.to_arrays()


# -- trace I/O ------------------------------------------------------------------------

def _read_dat(path: str) -> np.ndarray:
    """One dataCloud file: rows of ``x y z value...`` (one row per parcel).

    The 37-case suite reads 18 500 of them: read as bytes with ``os.read`` and parsed by
    numpy's text parser in one call (a third of the cost of a text read split into
    Python floats; the same doubles, checked bit for bit on the suite's files)."""
    fd = os.open(path, os.O_RDONLY)
    try:
        chunks = [os.read(fd, 1 << 16)]
        while len(chunks[-1]) == 1 << 16:  # a regular file's short read is its end
            chunks.append(os.read(fd, 1 << 16))
    finally:
        os.close(fd)
    rows = [line for line in b"".join(chunks).splitlines()
            if line.strip() and not line.startswith(b"#")]
    try:
        values = np.fromstring(b" ".join(rows), sep=" ")
    except ValueError:  # text that is no number
        values = np.zeros(0)
    if not rows or values.size != len(rows) * len(rows[0].split()):
        raise HarnessError(f"{path}: not a table of numbers (a dataCloud file cut short?)")
    return values.reshape(len(rows), -1)


#: the trace files are read (and deleted) every this many steps while DPMFoam runs: at
#: every step the reader, lagging behind the solver's buffered output, rescanned every
#: newer step's files each time (1.1 M names parsed in the 37-case suite); the disk
#: holds at most this many steps' files more
INGEST_STEPS = 64


class TraceCollector:
    """Reads (and deletes) the per-step dataCloud files of a running or finished case."""

    def __init__(self, root: Path, dt: float):
        self.root = root
        self.dt = dt
        self.rows: dict[int, dict[str, np.ndarray]] = {}
        self._partial: dict[int, dict[str, np.ndarray]] = {}
        self._next = INGEST_STEPS

    def on_time(self, sim_time: float) -> None:
        """Runner callback at "Time = t": every step before t is completely written."""
        below = int(round(sim_time / self.dt))
        if below >= self._next:
            self.ingest(below=below)
            self._next = below + INGEST_STEPS

    def ingest(self, below: int | None = None) -> None:
        for fld in TRACE_FIELDS:
            folder = self.root / fld
            if not folder.is_dir():
                continue
            for entry in os.scandir(folder):
                stem = entry.name.rsplit(".", 1)[0]
                try:
                    step = int(stem.rsplit("_", 1)[1])
                except (IndexError, ValueError):
                    continue
                if below is not None and step >= below:
                    continue
                self._partial.setdefault(step, {})[fld] = _read_dat(entry.path)
                os.unlink(entry.path)
        for step in [k for k, v in self._partial.items() if len(v) == len(TRACE_FIELDS)]:
            self.rows[step] = self._partial.pop(step)


def read_trace(case_dir: Path, params: dict[str, Any]) -> CollisionTrace:
    """The trace of a finished case from its dataCloud files (deleting them)."""
    collector = TraceCollector(Path(case_dir) / TRACE_DIR, params["dt"])
    collector.ingest()
    if not collector.rows:
        raise HarnessError(f"no dataCloud output in {Path(case_dir) / TRACE_DIR}")
    return assemble_trace(collector.rows, params)


def assemble_trace(rows: dict[int, dict[str, np.ndarray]], params: dict[str, Any]
                   ) -> CollisionTrace:
    """Per-step dataCloud rows (step -> field -> ``x y z value...``) plus the t = 0 state.

    The time of sample k is k·dt (fixed step from t = 0). Parcels are matched from step
    to step by position, so the result does not depend on the cloud's internal order.
    """
    steps = sorted(rows)
    if not steps:
        raise HarnessError("DPMFoam wrote no trace samples")
    wall = params["target"] == "wall"
    n = 1 if wall else 2
    geo = initial_geometry(params)
    idx = ["1"] if wall else ["1", "2"]
    d = [params["d" + i] for i in idx]
    mass = [params["rho" + i] * math.pi / 6 * params["d" + i]**3 for i in idx]
    inertia = np.array([0.1 * m * di**2 for m, di in zip(mass, d, strict=True)])
    K = len(steps) + 1
    x = np.empty((K, n, 3))
    u, f, w, tq = (np.zeros((K, n, 3)) for _ in range(4))
    x[0] = [geo["x1"]] + ([] if wall else [geo["x2"]])
    u[0] = [params["u" + i] for i in idx]
    w[0] = [params["omega" + i] for i in idx]
    for k, step in enumerate(steps, start=1):
        data = rows[step]
        pos = data["U"][:, :3]
        if len(pos) != n:
            raise HarnessError(f"step {step} has {len(pos)} parcels, expected {n} "
                               "(one was lost?)")
        # match to the previous sample's positions (order-independent)
        order = (np.argsort(np.linalg.norm(pos[:, None] - x[k - 1][None], axis=2), axis=0)
                 [0] if n > 1 else np.array([0]))
        if n > 1 and order[0] == order[1]:
            order = np.array([0, 1])
        x[k] = pos[order]
        u[k] = data["U"][order, 3:6]
        f[k] = data["f"][order, 3:6]
        w[k] = data["angularMomentum"][order, 3:6] / inertia[:, None]
        tq[k] = data["torque"][order, 3:6]
    times = np.array([0.0] + [s * params["dt"] for s in steps])
    nan = np.full((K, 3), np.nan)

    def second(a: np.ndarray) -> np.ndarray:
        return nan.copy() if wall else a[:, 1]

    return CollisionTrace(
        t=times, x1=x[:, 0], x2=second(x), u1=u[:, 0], u2=second(u), omega1=w[:, 0],
        omega2=second(w), f1=f[:, 0], f2=second(f), torque1=tq[:, 0], torque2=second(tq),
        d1=params["d1"], d2=params["d2"] if not wall else float("nan"), m1=mass[0],
        m2=mass[1] if not wall else float("nan"),
        wall_x=geo["wall_x"] if wall else float("nan"))


def np_save_trace(path: Path, trace: CollisionTrace) -> None:
    # allow_pickle: numpy's default, named, else mypy matches the ** arrays to it
    np.savez_compressed(path, allow_pickle=True, **trace.to_arrays())


def load_trace(path: Path) -> CollisionTrace:
    with np.load(path) as npz:
        return CollisionTrace.from_arrays({k: npz[k] for k in npz.files})
