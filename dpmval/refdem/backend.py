"""``run_collision(params) -> CollisionTrace``: the refdem backend of the impact scene.

The collision scene calls this for ``backend="refdem"``; the trace is sampled like
DPMFoam's written fields, at the end of every fluid step after all sub-cycles, with
index 0 the initial state (f = torque = 0, as for a freshly injected parcel).

Backends: ``refdem`` is OpenFOAM's contact model as it is; ``refdem-kept`` the same with
the one A/B change of :mod:`dpmval.refdem.contact` (the tangential spring kept at the
Coulomb limit instead of reset to zero when the contact slides).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from dpmval.metrics.trace import CollisionTrace
from dpmval.refdem.scene import build_system, n_steps, resolve

#: backend name -> keep the tangential history at the Coulomb limit
BACKENDS = {"refdem": False, "refdem-kept": True}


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
