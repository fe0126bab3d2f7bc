"""The quick bed against the reference run: deviations at each shared time, and the noise
that bounds them.

The quick profile is the reference run's first 0.04 s at the same settings (its noise
measured over 0.1 s, the quick profile's window until issue 27). A DEM bed is
chaotic: a round-off difference (another machine's maths library, another decomposition's
summation order) is amplified by every collision until two runs of the same set-up are
different realisations of the same bed. Measured on the paper bed: runs on two machines
agree to the last stored digit up to 0.03 s, then ⟨h_p⟩ parts by 1e-5 of its range at
0.04 s and 2e-3 at 0.1 s. So "repeats the reference run" cannot mean one number over the
0.1 s: one run's maximum deviation, used as the tolerance for the next, is exceeded half
the time by a run that is just as correct. What it means is: at every shared time, the
deviation is within what round-off alone produces *at that time*, measured by an ensemble
of members that differ from the reference run in round-off only (another machine, another
decomposition, another rank count) — tight where the runs still agree (where a changed
setting shows at once) and loose only once the chaos has spread them.

The noise at a time is the largest RMS over the members of their deviation from the
reference reached by then (:func:`dpmval.metrics.bed.rms_over_members`,
:func:`~dpmval.metrics.bed.spread_envelope`); it is kept with the reference run
(``regression_noise.csv``, one row per quantity and time, with the members named) and the
check's multiple of it is the report's (:mod:`dpmval.report.checks`).
"""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from dpmval.errors import ParameterError
from dpmval.metrics import bed as bm
from dpmval.scenes.bed.collect import bed_weight_pa
from dpmval.scenes.bed.reduce import PRESSURE_BLOCK_S, read_pressure, read_series
from dpmval.scenes.bed.state import (
    NOISE_FILE,
    case_params,
    mismatches,
    settings_at,
)

# compared on the snapshot times both share: relative to the reference's range over the
# window (a deviation of the bed height in the units of how far it moved); and Δp on the
# 1 ms means the reference store keeps, relative to the bed weight
QUANTITIES = ("mean_height_m", "E_tot_J", "E_kin_J")
PRESSURE = "pressure_drop"
ALL_QUANTITIES = (*QUANTITIES, PRESSURE)
NOISE_COLUMNS = ("quantity", "time_s", "noise", "rms", "members", "measured_by")
# what a member (and the quick bed) may differ from the reference run in: how the work is
# split and when snapshots are written - round-off and sampling, not the dynamics
ROUND_OFF_PARAMS = ("np", "decompose", "write_interval")

Deviations = dict[str, tuple[np.ndarray, np.ndarray]]  # quantity -> (times, signed dev)


def deviations(case: Path, ref: Path, t_max: float, scale_until: float | None = None
               ) -> Deviations:
    """Signed deviation of ``case`` from ``ref`` at each time both share up to ``t_max``:
    ⟨h_p⟩ and the energies relative to the reference's range up to ``scale_until``
    (default ``t_max``), Δp's 1 ms means relative to the bed weight. A quantity with no
    shared time is left out.

    A case shorter than the window a noise was measured over (the quick bed's 0.04 s
    against the noise's 0.1 s) is scaled by that window's range, the noise's own units:
    the range over its own shorter window (the plug has barely begun to lift) would
    inflate its deviations against the same noise (⟨h_p⟩: docs/bed.md)."""
    a, b = read_series(case), read_series(ref)
    scale_t = t_max if scale_until is None else scale_until
    ta, tb = np.round(a["time"], 9), np.round(b["time"], 9)
    common = np.intersect1d(ta[ta <= t_max + 1e-9], tb)
    out: Deviations = {}
    if len(common):
        ia, ib = np.searchsorted(ta, common), np.searchsorted(tb, common)
        for q in QUANTITIES:
            scale = float(np.ptp(b[q][tb <= scale_t + 1e-9])) or 1.0
            out[q] = (common, (a[q][ia] - b[q][ib]) / scale)
    pa, pb = read_pressure(case), read_pressure(ref)
    if pa and pb:
        gas_density = case_params(ref)["gas_density"]
        blocks = []
        for p in (pa, pb):
            sel = p["time"] <= t_max + 1e-9
            dp = bm.pressure_drop(p["p_bottom"][sel], p["p_top"][sel], gas_density)
            tm, (dpm,) = bm.block_means(p["time"][sel], [dp], PRESSURE_BLOCK_S)
            # a block is named by its end time, the same in both whatever their steps
            blocks.append((np.round(np.ceil(tm / PRESSURE_BLOCK_S - 1e-6) * PRESSURE_BLOCK_S,
                                    9), dpm))
        tk, ja, jb = np.intersect1d(blocks[0][0], blocks[1][0], return_indices=True)
        if len(tk):
            out[PRESSURE] = (tk, (blocks[0][1][ja] - blocks[1][1][jb])
                             / bed_weight_pa(case_params(ref)))
    return out


def not_round_off(case: Path, ref: Path, t_max: float) -> list[str]:
    """The dynamics settings ``case`` differs in from the reference run's first ``t_max``
    beyond round-off (``name: ref -> case``; [] for a member or a faithful quick bed)."""
    return mismatches(settings_at(ref, t_max), case_params(case), allow=ROUND_OFF_PARAMS)


def measure_noise(members: Sequence[Path], ref: Path, t_max: float
                  ) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The RMS deviation of the members from ``ref`` per quantity, on the times every
    member shares with it. A member with other dynamics than the reference's is refused:
    its deviation would be a changed setting's, not round-off's."""
    if not members:
        raise ParameterError("members", "", "at least one case of the reference's set-up")
    for m in members:
        other = not_round_off(m, ref, t_max)
        if other:
            raise ParameterError("members", str(m), "the reference run's settings but for "
                                 f"{', '.join(ROUND_OFF_PARAMS)} (differs: {'; '.join(other)})")
    devs = [deviations(m, ref, t_max) for m in members]
    out = {}
    for q in ALL_QUANTITIES:
        if not all(q in d for d in devs):
            continue
        times = devs[0][q][0]
        for d in devs[1:]:
            times = np.intersect1d(times, d[q][0])
        rows = [d[q][1][np.searchsorted(d[q][0], times)] for d in devs]
        out[q] = (times, bm.rms_over_members(rows))
    return out


def write_noise(ref: Path, noise: dict[str, tuple[np.ndarray, np.ndarray]],
                members: Sequence[str], how: str) -> Path:
    """Keep a measured noise with the reference run (``members``: what each member is):
    per time the members' RMS deviation and the bound's noise, its running maximum."""
    path = ref / NOISE_FILE
    tmp = path.with_suffix(".tmp")
    with open(tmp, "w", encoding="utf-8", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(NOISE_COLUMNS)
        for q, (t, rms) in noise.items():
            for ti, ni, ri in zip(t, bm.spread_envelope(rms), rms, strict=True):
                w.writerow([q, f"{ti:.6g}", f"{ni:.6g}", f"{ri:.6g}", "; ".join(members),
                            how])
    tmp.replace(path)
    return path


def read_noise(ref: Path) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The noise kept with a reference run: quantity -> (times, the members' spread reached
    by then); {} without one (or with a file of the old one-number-per-quantity layout,
    which has no times)."""
    path = ref / NOISE_FILE
    if not path.is_file():
        return {}
    rows: dict[str, list[tuple[float, float]]] = {}
    with open(path, encoding="utf-8") as fh:
        reader = csv.DictReader(fh)
        if "time_s" not in (reader.fieldnames or ()):
            return {}
        for r in reader:
            rows.setdefault(r["quantity"], []).append((float(r["time_s"]), float(r["noise"])))
    return {q: (np.array([t for t, _ in v]), np.array([n for _, n in v]))
            for q, v in rows.items()}


def noise_members(ref: Path) -> list[str]:
    """The members a kept noise was measured from (their descriptions)."""
    path = ref / NOISE_FILE
    if not path.is_file():
        return []
    with open(path, encoding="utf-8") as fh:
        first = next(csv.DictReader(fh), None)
    return [m for m in (first or {}).get("members", "").split("; ") if m]


def judge(dev: Deviations, noise: dict[str, tuple[np.ndarray, np.ndarray]], k: float,
          floor: float) -> dict[str, dict[str, Any]]:
    """Per quantity, the worst ratio |dev| / (k · max(noise, floor)) over the times the
    deviation and the noise share (<= 1 passes), where it is, and how many times."""
    out: dict[str, dict[str, Any]] = {}
    for q in ALL_QUANTITIES:
        if q not in dev or q not in noise:
            out[q] = {"ratio": math.nan, "time_s": math.nan, "dev": math.nan, "n": 0}
            continue
        (td, d), (tn, n) = dev[q], noise[q]
        shared, i, j = np.intersect1d(np.round(td, 9), np.round(tn, 9), return_indices=True)
        if not len(shared):
            out[q] = {"ratio": math.nan, "time_s": math.nan, "dev": math.nan, "n": 0}
            continue
        ratio = bm.noise_ratio(d[i], n[j], k, floor)
        w = int(np.argmax(ratio))
        out[q] = {"ratio": float(ratio[w]), "time_s": float(shared[w]), "dev": float(d[i][w]),
                  "noise": float(n[j][w]), "n": len(shared),
                  "max_abs_dev": float(np.max(np.abs(d[i])))}
    return out
