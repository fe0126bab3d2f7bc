"""A pour of ~1000 particles into a closed box with the tutorial's materials, no fluid.

Unlike :func:`settle_packing` this uses the real OpenFOAM physics from start to end
(tutorial contact coefficients, dt = 2e-5 s, collisionResolutionSteps = 12), so the same
initial lattice run in DPMFoam with ``coupled false`` should give the same settled bed
height and packing fraction (within 1 %) and an overlaid KE decay curve.
"""

from __future__ import annotations

import time

import numpy as np
import pandas as pd

from dpmval.refdem.contact import pair_material, wall_material
from dpmval.refdem.integrate import DemSystem, Material
from dpmval.refdem.packing import bed_height, box_planes, lattice, packing_fraction

POUR_BOX_MIN = (-0.01, -0.01, 0.0)
POUR_BOX_MAX = (0.01, 0.01, 0.08)
D, RHO = 0.0025, 2526.0
#: the Goldschmidt tutorial's contact coefficients (kinematicCloudProperties); the DPMFoam
#: pour scene (dpmval.scenes.pour) renders its case from the same numbers
TUTORIAL = {"youngs_modulus": 1e8, "poisson_ratio": 0.35, "pair_alpha": 0.02, "b": 1.5,
            "mu": 0.1, "wall_youngs_modulus": 1e8, "wall_poisson_ratio": 0.23,
            "wall_alpha": 0.01, "wall_mu": 0.09, "collision_resolution_steps": 12}


def tutorial_material(crs: float | None = None) -> Material:
    """The Goldschmidt tutorial's pair and wall coefficients."""
    t = TUTORIAL
    crs = float(t["collision_resolution_steps"] if crs is None else crs)
    return Material(
        np.array(pair_material(t["youngs_modulus"], t["poisson_ratio"], t["pair_alpha"],
                               t["b"], t["mu"], 0.0, crs)),
        np.array(wall_material(t["youngs_modulus"], t["poisson_ratio"],
                               t["wall_youngs_modulus"], t["wall_poisson_ratio"],
                               t["wall_alpha"], t["b"], t["wall_mu"], 0.0, crs)))


def pour_initial(n: int = 1000, seed: int = 0) -> np.ndarray:
    """The pour's initial lattice (pitch 1.2 d, jittered), from 5 mm above the floor."""
    x = lattice(n, D, POUR_BOX_MIN, POUR_BOX_MAX, spacing=1.2, jitter=0.05,
                rng=np.random.default_rng(seed))
    x[:, 2] += 0.005
    if x[:, 2].max() > POUR_BOX_MAX[2] - D:
        raise ValueError("pour: too many particles for the box")
    return x


def pour(n: int = 1000, end_time: float = 0.4, dt: float = 2e-5, seed: int = 0,
         x0: np.ndarray | None = None) -> dict:
    """Run the pour; returns height, solid fraction, KE curve (DataFrame) and timing
    (wall ``seconds`` and ``cpu_seconds``: the machine is shared, wall time over-counts).

    ``x0`` replaces the initial lattice (e.g. perturbed by 1e-13 m to sample how far
    round-off alone moves the settled bed: the pour is chaotic after first contact).
    """
    x0 = pour_initial(n, seed) if x0 is None else np.asarray(x0, float)
    n = len(x0)
    sysm = DemSystem(x=x0, v=np.zeros((n, 3)), omega=np.zeros((n, 3)), d=np.full(n, D),
                     rho=np.full(n, RHO), material=tutorial_material(),
                     planes=box_planes(POUR_BOX_MIN, POUR_BOX_MAX), gravity=(0.0, 0.0, -9.81))
    steps = int(round(end_time / dt))
    t0 = time.perf_counter()
    c0 = time.process_time()
    ke, nsub = sysm.step(dt, steps)
    sec = time.perf_counter() - t0
    cpu = time.process_time() - c0
    t = (np.arange(steps) + 1) * dt
    curve = pd.DataFrame({"t_s": t, "ke_trans_J": ke[:, 0], "ke_rot_J": ke[:, 1],
                          "subcycles": nsub})
    return {"height": bed_height(sysm.x, D), "z_mean": float(sysm.x[:, 2].mean()),
            "phi": packing_fraction(sysm.x, D, POUR_BOX_MIN, POUR_BOX_MAX),
            "curve": curve, "x": sysm.x.copy(), "seconds": sec, "cpu_seconds": cpu,
            "substeps": sysm.substeps}
