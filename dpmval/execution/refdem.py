"""The impact scene run on the reference DEM: ``backend="refdem"`` (and ``refdem-kept``).

The execution layer's adapter between the collision scene's parameters
(:mod:`dpmval.scenes.collision.params`) and the reference DEM's core
(:mod:`dpmval.refdem`, which knows no scene). Importing it registers
:func:`run_collision` as the scene's trace backend
(:mod:`dpmval.scenes.collision.backends`); the scene sits below and cannot import it.

Positions come from :func:`~dpmval.scenes.collision.params.initial_geometry` and the run
length from :func:`~dpmval.scenes.collision.params.n_steps`, the functions the DPMFoam
scene renders its case from, so both backends start from the same state and sample the
same steps. The trace is sampled like DPMFoam's written fields, at the end of every fluid
step after all sub-cycles, with index 0 the initial state (f = torque = 0, as for a
freshly injected parcel).

Backends: ``refdem`` is OpenFOAM's contact model as it is; ``refdem-kept`` the same with
the one A/B change of :mod:`dpmval.refdem.contact` (the tangential spring kept at the
Coulomb limit instead of reset to zero when the contact slides).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from dpmval.metrics.trace import CollisionTrace
from dpmval.refdem.contact import pair_material, wall_material
from dpmval.refdem.integrate import DemSystem, Material
from dpmval.refdem.sources import PACKAGE_ROOT, module_sources, sources_digest
from dpmval.scenes.collision.backends import register
from dpmval.scenes.collision.paper_cases import PAPER_FIT_SPEED, load_cases
from dpmval.scenes.collision.params import (
    COLLISION_SPEC,
    check_collision_params,
    initial_geometry,
    n_steps,
    pair_alpha,
    wall_alpha,
)

#: backend name -> keep the tangential history at the Coulomb limit
BACKENDS = {"refdem": False, "refdem-kept": True}


def result_sources() -> list[Path]:
    """The code a refdem result is computed with: this adapter, every module of
    :mod:`dpmval.refdem` (the collision backend and the pour scene share it) and, from
    their imports, transitively, every dpmval module they use (:mod:`dpmval.physics`,
    the scene's geometry, ...)."""
    core = [f"dpmval.refdem.{p.stem}" for p in sorted((PACKAGE_ROOT / "refdem").glob("*.py"))
            if p.stem != "__init__"]
    return module_sources(__name__, "dpmval.refdem", *core)


def source_digest() -> str:
    """SHA-256 of :func:`result_sources`: part of every cache key of a refdem result, so
    a change to the contact model, the integrator or the geometry invalidates what it
    computed."""
    return sources_digest(result_sources())


def resolve(params: dict[str, Any]) -> dict[str, Any]:
    """Fill defaults and check, accepting an already resolved dict as well."""
    full = COLLISION_SPEC.resolve(params)
    check_collision_params(full)
    return full


def materials(p: dict[str, Any], keep_history: bool = False) -> Material:
    """OpenFOAM's pair and wall coefficients for the scene parameters (``keep_history``:
    the A/B switch of :mod:`dpmval.refdem.contact`, not an OpenFOAM option)."""
    crs = float(p["collision_resolution_steps"])
    wcrs = p["wall_collision_resolution_steps"]
    wcrs = crs if wcrs is None else float(wcrs)
    pair = pair_material(p["youngs_modulus"], p["poisson_ratio"], pair_alpha(p), p["b"],
                         p["friction"], p["cohesion_energy_density"], crs, keep_history)
    wall = wall_material(p["youngs_modulus"], p["poisson_ratio"], p["wall_youngs_modulus"],
                         p["wall_poisson_ratio"], wall_alpha(p), p["b"], p["wall_friction"],
                         p["wall_cohesion_energy_density"], wcrs, keep_history)
    return Material(np.array(pair), np.array(wall))


def build_system(params: dict[str, Any], keep_history: bool = False
                 ) -> tuple[DemSystem, dict[str, Any]]:
    """The DemSystem of the impact scene at t = 0, and the scene geometry."""
    p = resolve(params)
    geo = initial_geometry(p)
    mat = materials(p, keep_history)
    if p["target"] == "wall":
        wall_x = float(geo["wall_x"])
        sysm = DemSystem(x=np.array([geo["x1"]], float), v=np.array([p["u1"]], float),
                         omega=np.array([p["omega1"]], float), d=np.array([p["d1"]]),
                         rho=np.array([p["rho1"]]), material=mat,
                         planes=np.array([[-1.0, 0.0, 0.0, -wall_x]]))
    else:
        sysm = DemSystem(x=np.array([geo["x1"], geo["x2"]], float),
                         v=np.array([p["u1"], p["u2"]], float),
                         omega=np.array([p["omega1"], p["omega2"]], float),
                         d=np.array([p["d1"], p["d2"]]),
                         rho=np.array([p["rho1"], p["rho2"]]), material=mat)
    return sysm, geo


def run_collision(params: dict[str, Any], backend: str = "refdem") -> CollisionTrace:
    """Run the two-body impact described by COLLISION_SPEC parameters on refdem."""
    p = resolve(params)
    sysm, geo = build_system(p, keep_history=BACKENDS[backend])
    dt = p["dt"]
    k = n_steps(p) + 1
    n = sysm.n
    rec = {name: np.zeros((k, n, 3)) for name in ("x", "u", "omega", "f", "torque")}

    def sample(i: int) -> None:
        rec["x"][i] = sysm.x
        rec["u"][i] = sysm.v
        rec["omega"][i] = sysm.omega_now
        rec["f"][i] = sysm.f
        rec["torque"][i] = sysm.tq

    sample(0)
    for i in range(1, k):
        sysm.step(dt, 1)
        sample(i)
    t = np.arange(k) * dt
    nan = np.full((k, 3), np.nan)

    def second(name: str) -> np.ndarray:
        return rec[name][:, 1].copy() if n == 2 else nan.copy()

    return CollisionTrace(
        t=t, x1=rec["x"][:, 0].copy(), x2=second("x"), u1=rec["u"][:, 0].copy(),
        u2=second("u"), omega1=rec["omega"][:, 0].copy(), omega2=second("omega"),
        f1=rec["f"][:, 0].copy(), f2=second("f"), torque1=rec["torque"][:, 0].copy(),
        torque2=second("torque"), d1=float(sysm.d[0]),
        d2=float(sysm.d[1]) if n == 2 else float("nan"),
        m1=float(sysm.m[0]), m2=float(sysm.m[1]) if n == 2 else float("nan"),
        wall_x=float(geo["wall_x"]) if n == 1 else float("nan"))


def paper_cases(approach_speed: float = PAPER_FIT_SPEED) -> dict[int, dict[str, Any]]:
    """The paper's 37 cases as plain dicts for refdem, from the collision suite's one
    loader (:func:`dpmval.scenes.collision.paper_cases.load_cases`): case number ->
    ``{"params": scene parameters, "paper": the paper's values}``."""
    return {n: {"params": dict(c.params), "paper": dict(c.paper)}
            for n, c in load_cases(approach_speed).items()}


register(run_collision, *BACKENDS)
