"""Where a running bed's solver spends its time, by function, from ``perf`` samples.

``dpmval bench bed-profile --case DIR [--seconds S]`` samples the DPMFoam ranks of a
running case (it starts nothing: point it at a live reference run) with Linux ``perf``
and groups the self time of DPMFoam v1912's functions by what they do. OpenFOAM's own
``profiling`` stops at ``cloud::solve`` (96 % of a bubbling step, issue 27); the groups
below come from reading the collision loop (``PairCollision.C``, ``particleI.H``): since
v1706 a particle stores barycentric coordinates, and ``particle::position()`` rebuilds
the Cartesian point from its tet (``tetIndices::faceTriIs``, the mesh's points and faces)
every time it is called, which ``PairSpringSliderDashpot::evaluatePair`` does for both
particles of every candidate pair of every sub-cycle.

Sampling costs the solver ~1 % at 499 Hz; the figures are shares of CPU samples, not a
timing. Needs Debian's ``linux-perf``.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import tempfile
from pathlib import Path
from typing import Any

from dpmval.errors import HarnessError, ParameterError

# (group, pattern on the demangled symbol); first match wins
GROUPS: tuple[tuple[str, str], ...] = (
    ("position from barycentric coordinates",
     r"particle::position\b|tetIndices::faceTriIs|tetBasePtIs|polyMesh::points\b|"
     r"polyMesh::faces\b|polyMesh::faceOwner|tetIndices::tetIndices|face::centre"),
    ("pair contact model", r"evaluatePair|CollisionRecordList|matchPairRecord"),
    ("pair search loop and list copies",
     r"realRealInteraction|realReferredInteraction|memmove|memcpy|operator new|"
     r"_int_free|cfree|malloc|_int_malloc|PairCollision<.*>::collide"),
    ("wall contacts", r"wallInteraction|nearestPointClassify|WallSpringSliderDashpot|"
                      r"WallInteractionSite|evaluateWall"),
    ("tracking through the mesh", r"trackTo|stationaryTet|movingTet|particle::track|"
                                  r"changeCell|changeTet|hitFace|locate"),
    ("forces and interpolation", r"DragForce|ParticleForce|interpolation|calcVelocity|"
                                 r"KinematicParcel.*calc"),
    ("MPI", r"opal_|ompi_|mca_|pmix|libnbc|btl_|Pstream|UIPstream|UOPstream"),
    ("gas solve", r"Smoother|lduMatrix|fvMatrix|PCG|GAMG|PBiCG|fvc::|fvm::|surfaceInterpolation"),
)


def solver_pids(case: Path) -> list[int]:
    """The DPMFoam ranks running ``case`` (by its ``-case`` argument)."""
    out = subprocess.run(["pgrep", "-f", f"^\\S*DPMFoam -case {case.resolve()}( |$)"],
                         capture_output=True, text=True, encoding="utf-8")
    return [int(p) for p in out.stdout.split()]


def parse_report(text: str) -> list[tuple[float, str]]:
    """``perf report --stdio --no-children --sort symbol`` lines as (percent, symbol)."""
    rows = []
    for line in text.splitlines():
        m = re.match(r"\s*([\d.]+)%\s+\[[.k]\]\s+(.+?)\s*(?:-\s+-\s*)?$", line)
        if m:
            rows.append((float(m.group(1)), m.group(2)))
    return rows


def group_shares(rows: list[tuple[float, str]]) -> dict[str, float]:
    """Percent of samples per :data:`GROUPS` entry (the rest as ``other``)."""
    shares = {g: 0.0 for g, _ in GROUPS} | {"other": 0.0}
    for pct, sym in rows:
        group = next((g for g, pat in GROUPS if re.search(pat, sym)), "other")
        shares[group] += pct
    return shares


def bench_bed_profile(out_dir: Path, cases: list[Path], seconds: float = 20.0) -> dict[str, Any]:
    """Sample each case's running ranks for ``seconds``; the grouped shares and top symbols."""
    perf = shutil.which("perf")
    if perf is None:
        raise HarnessError("bench bed-profile needs Linux perf (Debian: linux-perf)")
    result: dict[str, Any] = {"benchmark": "bed-profile", "seconds": seconds, "cases": {},
                              "lines": []}
    for case in cases:
        pids = solver_pids(Path(case))
        if not pids:
            raise ParameterError("--case", str(case), "a bed case whose DPMFoam is running")
        with tempfile.TemporaryDirectory(dir=out_dir) as tmp:
            data = Path(tmp) / "perf.data"
            rec = subprocess.run([perf, "record", "-F", "499", "-p", ",".join(map(str, pids)),
                                  "-o", str(data), "--", "sleep", str(seconds)],
                                 capture_output=True, text=True, encoding="utf-8")
            if rec.returncode != 0 or not data.is_file():
                raise HarnessError(f"perf record failed: {rec.stderr.strip()[-300:]}")
            rep = subprocess.run([perf, "report", "-i", str(data), "--no-children",
                                  "--sort", "symbol", "--stdio"],
                                 capture_output=True, text=True, encoding="utf-8")
        rows = parse_report(rep.stdout)
        shares = group_shares(rows)
        result["cases"][str(case)] = {"groups": shares, "top": rows[:15]}
        result["lines"] += [f"{case}: {len(pids)} ranks sampled for {seconds:g} s",
                            *(f"  {pct:5.1f} %  {g}" for g, pct in
                              sorted(shares.items(), key=lambda kv: -kv[1])),
                            "  top functions:",
                            *(f"  {pct:5.1f} %  {sym[:110]}" for pct, sym in rows[:8])]
    return result
