"""The paper's 37 collision cases (Tables 1-2) as COLLISION_SPEC parameter dicts.

Inferred set-up (see /work/shared/paper/README.md): d = 2.5 mm, rho = 2526, nu = 0.35,
both spheres at 1 m/s towards each other, alpha = 0.02; cases 26-37 have the line of
centres at 30 deg to the relative velocity (mu = 0.1, except 36-37 with mu = 0).
"""

from __future__ import annotations

import csv
import os
from pathlib import Path
from typing import Any

PAPER_DIR = Path(os.environ.get("DPMVAL_PAPER_DIR", "/work/shared/paper"))
OBLIQUE_ANGLE_DEG = 30.0


def paper_cases(paper_dir: Path = PAPER_DIR) -> dict[int, dict[str, Any]]:
    """case number -> scene parameters, plus the paper's values under ``"paper"``."""
    out: dict[int, dict[str, Any]] = {}
    for name, oblique in (("table1_normal_collision.csv", False),
                          ("table2_tangential_collision.csv", True)):
        with open(paper_dir / name, newline="") as fh:
            for row in csv.DictReader(fh):
                case = int(row["case"])
                params: dict[str, Any] = {
                    "target": "particle", "d1": 0.0025, "d2": 0.0025,
                    "rho1": 2526.0, "rho2": 2526.0, "poisson_ratio": 0.35,
                    "alpha": 0.02, "u1": (1.0, 0.0, 0.0), "u2": (-1.0, 0.0, 0.0),
                    "dt": float(row["dt_s"]),
                    "cohesion_energy_density": float(row["ced_J_m3"]),
                    "youngs_modulus": float(row["youngs_modulus_Pa"]),
                    "collision_resolution_steps": int(float(
                        row["collision_resolution_steps"])),
                    "impact_angle_deg": OBLIQUE_ANGLE_DEG if oblique else 0.0,
                    "friction": float(row["friction_mu"]) if oblique else 0.1,
                }
                paper = {k: float(v) for k, v in row.items() if k != "case"}
                out[case] = {"params": params, "paper": paper}
    return out
