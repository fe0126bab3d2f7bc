"""Write OpenFOAM input data dpmval generates (the inverse of :mod:`dpmval.foam.readers`)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

CLOUD_CLASS = "Cloud<basicKinematicCollidingParcel>"


def _header(obj: str, cls: str, location: str) -> str:
    return ("FoamFile\n{\n    version     2.0;\n    format      ascii;\n"
            f"    class       {cls};\n    location    \"{location}\";\n"
            f"    object      {obj};\n}}\n\n")


def foam_vector(v) -> str:
    """``(x y z)`` with full precision."""
    return "(" + " ".join(repr(float(c)) for c in v) + ")"


def write_initial_cloud(case_dir: Path, xyz: ArrayLike, celli: ArrayLike, d: ArrayLike,
                        rho: ArrayLike, u: ArrayLike | None = None,
                        omega: ArrayLike | None = None,
                        cloud: str = "kinematicCloud") -> None:
    """Initial parcels of a colliding cloud as ``0/lagrangian/<cloud>`` fields.

    Writing the parcels (rather than injecting them) gives each its own d, rho, U and
    spin, and no injection-step displacement. v1912 reads every field of
    ``KinematicParcel``/``CollidingParcel::readFields`` with MUST_READ, so all are written
    (collision records empty), plus ``0/uniform/lagrangian/<cloud>/cloudProperties`` with
    ``geometry positions`` — without it v1912 expects barycentric ``coordinates`` and
    silently reads 0 parcels. CollidingParcel stores angular momentum I·ω, I = m d²/10.
    """
    xyz = np.asarray(xyz, float)
    celli = np.asarray(celli)
    n = len(xyz)
    d = np.broadcast_to(np.asarray(d, float), (n,))
    rho = np.broadcast_to(np.asarray(rho, float), (n,))
    u = np.zeros((n, 3)) if u is None else np.asarray(u, float).reshape(n, 3)
    omega = np.zeros((n, 3)) if omega is None else np.asarray(omega, float).reshape(n, 3)
    inertia = 0.1 * rho * math.pi / 6 * d**3 * d**2
    location = f"0/lagrangian/{cloud}"
    out = case_dir / "0" / "lagrangian" / cloud
    out.mkdir(parents=True, exist_ok=True)

    def field(name: str, cls: str, values: list[str] | str) -> None:
        # a uniform list as OpenFOAM's "N{value}" shorthand keeps the files small
        body = (f"{n}{{{values}}}\n" if isinstance(values, str) and n > 1
                else f"{n}\n(\n" + "\n".join([values] * n if isinstance(values, str)
                                             else values) + "\n)\n")
        (out / name).write_text(_header(name, cls, location) + body, encoding="utf-8")

    # v1912 ascii "positions": (x y z) celli
    field("positions", CLOUD_CLASS,
          [f"{foam_vector(p)} {int(c)}" for p, c in zip(xyz, celli, strict=True)])
    field("origProcId", "labelField", "0")
    field("origId", "labelField", [str(k) for k in range(n)])
    field("active", "labelField", "1")
    field("typeId", "labelField", "1")
    field("nParticle", "scalarField", "1")
    field("d", "scalarField", [repr(float(v)) for v in d])
    field("dTarget", "scalarField", "0")
    field("U", "vectorField", [foam_vector(v) for v in u])
    field("rho", "scalarField", [repr(float(v)) for v in rho])
    for name in ("age", "tTurb"):
        field(name, "scalarField", "0")
    for name in ("UTurb", "f", "torque"):
        field(name, "vectorField", "(0 0 0)")
    field("angularMomentum", "vectorField",
          [foam_vector(i * w) for i, w in zip(inertia, omega, strict=True)])
    for name in ("collisionRecordsPairAccessed", "collisionRecordsPairOrigProcOfOther",
                 "collisionRecordsPairOrigIdOfOther", "collisionRecordsWallAccessed"):
        field(name, "labelFieldField", ["0()"] * n)
    for name in ("collisionRecordsPairData", "collisionRecordsWallPRel",
                 "collisionRecordsWallData"):
        field(name, "vectorFieldField", ["0()"] * n)
    uniform = case_dir / "0" / "uniform" / "lagrangian" / cloud
    uniform.mkdir(parents=True, exist_ok=True)
    (uniform / "cloudProperties").write_text(
        _header("cloudProperties", "dictionary", f"0/uniform/lagrangian/{cloud}")
        + f"geometry positions;\n\nprocessor0\n{{\n    particleCount {n};\n}}\n", encoding="utf-8")
