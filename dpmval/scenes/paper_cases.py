"""Paper cases 1–37 (Fernandes et al. 2018, Tables 1–2) as data: parameters, reference
values and tolerances, ReFrame style (each case carries what it must reproduce).

The tables give dt, CED, E, CRS (and mu in Table 2); everything else is inferred - see
``collision_inferences.md``: d = 2.5 mm, rho = 2526 kg/m^3, nu = 0.35, alpha = 0.02, both
spheres moving towards each other; Table 2 has the line of centres at 30 degrees to the
relative velocity. The paper states 1 m/s, but its converged impulses and overlaps both
say the spheres met at 0.9932 m/s (impulse ~ v, overlap ~ v^0.8, each 0.68% / 0.55% below
the 1 m/s values at every converged dt, E and CRS), so that is the default speed;
``approach_speed=1.0`` gives the nominal set-up. The paper dir is ``shared/paper``
beside the repository, or ``$DPMVAL_PAPER_DIR``.
"""

from __future__ import annotations

import csv
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

#: the paper's own theoretical impulses (Sect. 4.1): m·Δv head-on, and × cos 30°
PAPER_IMPULSE_THEORY = {1: 4.0758e-5, 2: 3.5298e-5}
#: cases where the paper reports a large impulse error (E = 5e10 with dt = 1e-5)
LARGE_ERROR_CASES = (8, 9, 10)
OBLIQUE_ANGLE_DEG = 30.0
NOMINAL_SPEED = 1.0         # m/s, as the paper states
PAPER_FIT_SPEED = 0.9932    # m/s, what its converged numbers imply (see module docstring)

# tolerances (relative, %) of the checks, as the issue states them
TOL_IMPULSE_THEORY_PCT = 2.0    # numerical impulse vs m·Δv (paper: "within 2%")
TOL_IMPULSE_PAPER_PCT = 1.0     # our impulse vs the paper's impulse
TOL_INTERP_PAPER_PCT = 2.0      # our max interpenetration vs the paper's
MIN_LARGE_ERROR_PCT = 10.0      # cases 8-10 must miss m·Δv by at least this


def paper_dir() -> Path:
    """``$DPMVAL_PAPER_DIR`` or ``shared/paper`` beside the repository."""
    env = os.environ.get("DPMVAL_PAPER_DIR")
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[2].parent / "shared" / "paper"


@dataclass(frozen=True)
class Check:
    """One bound: ``metric`` compared with ``reference`` (a value or another metric)."""

    name: str
    metric: str
    reference: float | str
    tol_pct: float
    kind: str = "within"  # "within": |rel. diff| <= tol; "beyond": |rel. diff| >= tol

    def evaluate(self, result: dict[str, Any]) -> dict[str, Any]:
        value = float(result[self.metric])
        ref = (float(result[self.reference]) if isinstance(self.reference, str)
               else float(self.reference))
        diff = 100.0 * (value - ref) / ref
        ok = abs(diff) <= self.tol_pct if self.kind == "within" else abs(diff) >= self.tol_pct
        return {"check": self.name, "metric": self.metric, "value": value,
                "reference": ref, "diff_pct": diff, "tol_pct": self.tol_pct,
                "kind": self.kind, "passed": bool(ok)}


@dataclass(frozen=True)
class PaperCase:
    """One row of Table 1 or 2 with its scene parameters and reference values."""

    case: int
    table: int
    params: dict[str, Any]
    paper: dict[str, float]  # interp_max_m, e_estimated, t_collision_s, impulse_Ns
    checks: tuple[Check, ...] = field(default=())

    @property
    def kind(self) -> str:
        return "normal" if self.table == 1 else "tangential"

    @property
    def cohesive(self) -> bool:
        return float(self.params["cohesion_energy_density"]) > 0


def _checks(case: int) -> tuple[Check, ...]:
    if case in LARGE_ERROR_CASES:
        return (Check("impulse_large_error", "impulse_Ns", "impulse_theory_Ns",
                      MIN_LARGE_ERROR_PCT, kind="beyond"),)
    return (
        Check("impulse_vs_theory", "impulse_Ns", "impulse_theory_Ns", TOL_IMPULSE_THEORY_PCT),
        Check("impulse_vs_paper", "impulse_Ns", "paper_impulse_Ns", TOL_IMPULSE_PAPER_PCT),
        Check("interp_vs_paper", "interp_max_m", "paper_interp_max_m", TOL_INTERP_PAPER_PCT),
    )


def base_params(approach_speed: float = PAPER_FIT_SPEED) -> dict[str, Any]:
    """The inferred common set-up (see collision_inferences.md)."""
    v = float(approach_speed)
    return {"target": "particle", "d1": 0.0025, "d2": 0.0025, "rho1": 2526.0,
            "rho2": 2526.0, "poisson_ratio": 0.35, "alpha": 0.02, "b": 1.5,
            "u1": (v, 0.0, 0.0), "u2": (-v, 0.0, 0.0), "friction": 0.1}


def load_cases(directory: Path | None = None,
               approach_speed: float = PAPER_FIT_SPEED) -> dict[int, PaperCase]:
    """All 37 cases, keyed by case number; each sphere moves at ``approach_speed``."""
    directory = directory or paper_dir()
    files = {1: "table1_normal_collision.csv", 2: "table2_tangential_collision.csv"}
    cases: dict[int, PaperCase] = {}
    for table, name in files.items():
        path = directory / name
        if not path.is_file():
            from dpmval.errors import HarnessError

            raise HarnessError(f"paper table {path} not found (set DPMVAL_PAPER_DIR)")
        with open(path, newline="") as fh:
            for row in csv.DictReader(fh):
                n = int(row["case"])
                params = base_params(approach_speed)
                params.update(
                    dt=float(row["dt_s"]), cohesion_energy_density=float(row["ced_J_m3"]),
                    youngs_modulus=float(row["youngs_modulus_Pa"]),
                    collision_resolution_steps=int(row["collision_resolution_steps"]))
                if table == 2:
                    params.update(friction=float(row["friction_mu"]),
                                  impact_angle_deg=OBLIQUE_ANGLE_DEG)
                paper = {k: float(row[k]) for k in
                         ("interp_max_m", "e_estimated", "t_collision_s", "impulse_Ns")}
                paper["impulse_theory_Ns"] = PAPER_IMPULSE_THEORY[table]
                cases[n] = PaperCase(case=n, table=table, params=params, paper=paper,
                                     checks=_checks(n))
    return dict(sorted(cases.items()))


def parse_case_list(text: str, known: list[int] | None = None) -> list[int]:
    """``"1-3,8,26-37"`` -> [1, 2, 3, 8, 26, ...]; rejects unknown numbers."""
    from dpmval.errors import ParameterError

    known = known or list(range(1, 38))
    out: list[int] = []
    try:
        for part in text.split(","):
            part = part.strip()
            if not part:
                continue
            lo, sep, hi = part.partition("-")
            rng = range(int(lo), int(hi) + 1) if sep else [int(lo)]
            out.extend(rng)
    except ValueError:
        raise ParameterError("cases", text,
                             "case numbers and ranges, e.g. 1-37 or 1,14,26") from None
    bad = [c for c in out if c not in known]
    if bad or not out:
        raise ParameterError("cases", text, f"case numbers in {min(known)}-{max(known)}")
    return sorted(set(out))
