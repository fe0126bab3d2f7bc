"""Above Umf on the paper's bed: Δp against the bed weight over a window of a bed run.

The Ergun sweep's own full-model points are too short on the 24 750-particle bed (its
first second is a plug lifting and collapsing: docs/bed.md), so the fluidized half of
Fig. 12 comes from the bed runs themselves (``dpmval bed``: the quick profile's 0.04 s,
the long 2.0 Umf reference run). :func:`case_window` reads a bed case's reduced store
(read-only: the pressure probes under ``postProcessing`` and the particles' vertical
momentum from ``reduced/``, :func:`dpmval.scenes.bed.state.momentum_series`: a live case
or a saved reference-run state alike) and hands them to :func:`dpmval.metrics.ergun.window_balance`.

A window that starts before the run's own ``average_start`` (the time it declares its
start-up over) or before :data:`STARTUP_S` is marked ``startup``: its Δp/weight
describes the bed lifting off, not the fluidized state the 3 % check is about.
"""

from __future__ import annotations

import json
import logging
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from dpmval.errors import ParameterError
from dpmval.metrics import ergun as em
from dpmval.scenes.bed.collect import STARTUP_S  # a window starting earlier is start-up
from dpmval.scenes.bed.reduce import read_pressure_blocks
from dpmval.scenes.bed.state import momentum_series
from dpmval.scenes.bed.verify import require_store

log = logging.getLogger(__name__)



@dataclass(frozen=True)
class CaseWindow:
    case: str
    u_m_s: float
    u_over_umf: float
    n_particles: int
    simulated_s: float
    average_start_s: float
    startup: bool            # the window starts before the run's average_start
    balance: em.WindowBalance

    def row(self) -> dict[str, Any]:
        """One flat row for ``fluidized.csv`` and the report."""
        b = asdict(self.balance)
        return {"case": self.case, "u_m_s": self.u_m_s, "u_over_umf": self.u_over_umf,
                "n_particles": self.n_particles, "simulated_s": self.simulated_s,
                "average_start_s": self.average_start_s, "startup": self.startup, **b}


def case_parameters(case: Path) -> dict[str, Any]:
    path = case / "case.json"
    if not path.is_file():
        raise ParameterError("case", str(case), "a bed case folder holding case.json")
    meta = json.loads(path.read_text(encoding="utf-8"))
    if meta.get("scene") != "bed":
        raise ParameterError("case", str(case), f"a bed case (this is {meta.get('scene')!r})")
    return meta["parameters"]


def case_window(case: Path | str, start: float | None = None, end: float | None = None,
                n_batches: int = 10) -> CaseWindow:
    """Δp mean ± SEM, momentum-change correction and Δp/weight of a bed case over
    [start, end] (default: from the run's ``average_start`` if it got there, else its
    second half, to the last snapshot: the momentum change is known there)."""
    case = Path(case)
    p = case_parameters(case)
    require_store(case)  # a saved state's folded store verifies before it is read
    pr = read_pressure_blocks(case)  # time means, however the probe rows are spaced
    if not pr or len(pr["time"]) < 2 * n_batches:
        raise ParameterError("case", str(case), "pressure probes under postProcessing "
                             "(pressureDrop, pressureTop)")
    t = pr["time"]
    dp = (p["gas_density"] * (pr["p_bottom"] - pr["p_top"])
          - em.gas_head(p["gas_density"], p["height"], p["gravity"]))
    area = p["width"] * p["depth"]
    d = p["particle_diameter"]
    tm, pz = momentum_series(case, p)
    # the window ends at the last snapshot, so the momentum change covers it exactly
    t_end = float(min(t[-1], tm[-1])) if len(tm) >= 2 else float(t[-1])
    avg = float(p.get("average_start") or 0.0)
    if start is None:
        start = avg if avg < t_end else 0.5 * t_end
        if len(tm) >= 2:  # from the first snapshot: the momentum change is known there
            start = max(start, float(tm[0]))
    end = t_end if end is None else min(end, t_end)
    if not start < end:
        raise ParameterError("window", f"{start}..{end}",
                             f"a window inside the run's 0..{t_end:g} s")
    n = int(p["n_particles"])
    weight = em.bed_weight_dp_from_particles(n, d, area, p["particle_density"],
                                             p["gas_density"], p["gravity"], buoyancy=False)
    # window_balance takes arrays (it np.asarray's them) though it is annotated Sequence
    bal = em.window_balance(t, dp, tm, pz,  # type: ignore[arg-type]
                            area, weight, start, end, n_batches)
    u = p.get("inlet_velocity") or p["u_over_umf"] * p["umf"]
    return CaseWindow(case=str(case), u_m_s=float(u), u_over_umf=float(u) / p["umf"],
                      n_particles=n, simulated_s=t_end, average_start_s=avg,
                      startup=bool(bal.start < max(avg, STARTUP_S)), balance=bal)


def windows(paths: list[Path], start: float | None = None, end: float | None = None
            ) -> list[CaseWindow]:
    """:func:`case_window` of each path: a bed case (holds case.json; an error if it has
    no probes), or a ``dpmval bed`` output folder, whose ``*/case`` without probes (a
    run that failed early) are skipped with a warning, as is a folder not there yet."""
    out = []
    for path in map(Path, paths):
        if (path / "case.json").is_file():
            out.append(case_window(path, start, end))
            continue
        if path.is_file():
            raise ParameterError("fluidized", str(path), "a bed case or a bed output folder")
        if not path.is_dir():  # validate's bed step may not have run (--only ergun)
            log.warning("ergun: no bed runs under %s", path)
            continue
        for case in sorted(c.parent for c in path.glob("*/case/case.json")):
            try:
                out.append(case_window(case, start, end))
            except (ParameterError, ValueError) as exc:
                log.warning("ergun: %s skipped (%s)", case, exc)
    return out
