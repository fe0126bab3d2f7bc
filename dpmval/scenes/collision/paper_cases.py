"""Paper cases 1–37 (Fernandes et al. 2018, Tables 1–2) as data: parameters, reference
values and tolerances, ReFrame style (each case carries what it must reproduce).

The tables give dt, CED, E, CRS (and mu in Table 2); everything else is inferred - see
``inferences.md`` and ``dpmval/paper/inferred_setup.csv``: d = 2.5 mm,
rho = 2526 kg/m^3, nu = 0.35, alpha = 0.02, both spheres moving towards each other;
Table 2 has the line of centres at 30 degrees to the relative velocity. The paper states
1 m/s, but its converged impulses and overlaps both say the spheres met at 0.9932 m/s
(impulse ~ v, overlap ~ v^0.8, each 0.68% / 0.55% below the 1 m/s values at every
converged dt, E and CRS), so that is the default speed; ``approach_speed=1.0`` gives the
nominal set-up. Every number comes from :mod:`dpmval.paper` (the packaged tables).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from dpmval import paper
from dpmval.errors import ParameterError

#: the paper's own theoretical impulses (Sect. 4.1): m·Δv head-on, and × cos 30°
PAPER_IMPULSE_THEORY = {1: paper.setup("impulse_theory_normal"),
                        2: paper.setup("impulse_theory_tangential")}
#: cases where the paper reports a large impulse error (E = 5e10 with dt = 1e-5)
LARGE_ERROR_CASES = paper.setup_cases("large_error_cases")
OBLIQUE_ANGLE_DEG = paper.setup("oblique_angle_deg")
NOMINAL_SPEED = paper.setup("nominal_speed")      # m/s, as the paper states
PAPER_FIT_SPEED = paper.setup("fit_speed")        # m/s, what its converged numbers imply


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
                      paper.tolerance("large_error_min_pct"), kind="beyond"),)
    return (
        Check("impulse_vs_theory", "impulse_Ns", "impulse_theory_Ns",
              paper.tolerance("impulse_vs_theory_pct")),
        Check("impulse_vs_paper", "impulse_Ns", "paper_impulse_Ns",
              paper.tolerance("impulse_vs_paper_pct")),
        Check("interp_vs_paper", "interp_max_m", "paper_interp_max_m",
              paper.tolerance("interp_vs_paper_pct")),
    )


def base_params(approach_speed: float = PAPER_FIT_SPEED) -> dict[str, Any]:
    """The inferred common set-up (``dpmval/paper/inferred_setup.csv``)."""
    v = float(approach_speed)
    d, rho = paper.setup("particle_diameter"), paper.setup("particle_density")
    return {"target": "particle", "d1": d, "d2": d, "rho1": rho, "rho2": rho,
            "poisson_ratio": paper.setup("poisson_ratio"), "alpha": paper.setup("alpha"),
            "b": paper.setup("hertz_exponent_b"), "u1": (v, 0.0, 0.0), "u2": (-v, 0.0, 0.0),
            "friction": paper.setup("friction_normal_cases")}


def impact_base_params() -> dict[str, Any]:
    """Paper case 1's inferred set-up (head-on, alpha 0.02) without cohesion: the base of
    every single-impact sweep (the collision-grid benchmark, the tuner, the stress maps),
    so a sweep varies only what it names."""
    p = base_params()
    p.update(cohesion_energy_density=0.0)
    return p


def load_cases(approach_speed: float = PAPER_FIT_SPEED) -> dict[int, PaperCase]:
    """All 37 cases, keyed by case number; each sphere moves at ``approach_speed``."""
    cases: dict[int, PaperCase] = {}
    for table in (1, 2):
        for row in paper.table(f"table{table}"):
            n = int(row["case"])
            params = base_params(approach_speed)
            params.update(
                dt=float(row["dt_s"]), cohesion_energy_density=float(row["ced_J_m3"]),
                youngs_modulus=float(row["youngs_modulus_Pa"]),
                collision_resolution_steps=int(row["collision_resolution_steps"]))
            if table == 2:
                params.update(friction=float(row["friction_mu"]),
                              impact_angle_deg=OBLIQUE_ANGLE_DEG)
            ref = {k: float(row[k]) for k in
                   ("interp_max_m", "e_estimated", "t_collision_s", "impulse_Ns")}
            ref["impulse_theory_Ns"] = PAPER_IMPULSE_THEORY[table]
            cases[n] = PaperCase(case=n, table=table, params=params, paper=ref,
                                 checks=_checks(n))
    return dict(sorted(cases.items()))


def parse_case_list(text: str, known: list[int] | None = None) -> list[int]:
    """``"1-3,8,26-37"`` -> [1, 2, 3, 8, 26, ...]; rejects unknown numbers."""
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
