"""The quick bed measured against the reference run: its deviations at each shared
time against the round-off noise kept with the reference, its mass and momentum balances.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from dpmval.metrics import bed as bm
from dpmval.report.load.reference import reference_dir
from dpmval.scenes.bed.collect import (
    bed_weight_pa,
)
from dpmval.scenes.bed.reduce import read_pressure, read_series
from dpmval.scenes.bed.regression import (
    ALL_QUANTITIES,
    deviations,
    noise_members,
    not_round_off,
    read_noise,
)
from dpmval.scenes.bed.state import (
    NOISE_FILE,
    case_params,
    momentum_series,
)
from dpmval.scenes.bed.verify import require_store


def quick_case(results: Path) -> Path | None:
    """The quick bed's case under ``results`` (``bed/u2umf/case``), once it reduced."""
    case = results / "bed" / "u2umf" / "case"
    return case if (case / "reduced" / "series.csv").is_file() else None


def balances(case: Path) -> dict[str, Any]:
    """The particle mass against the initial one at every snapshot, and Δp·A against the
    bed weight plus the particles' rate of momentum change between snapshots."""
    params = case_params(case)
    series = read_series(case)
    mass = series["mass_kg"]
    n0 = params["n_particles"]
    m0 = n0 * float(bm.sphere_mass(params["particle_diameter"], params["particle_density"]))
    out: dict[str, Any] = {"mass_error_rel": float(np.max(np.abs(mass / m0 - 1)))
                           if len(mass) else math.nan}
    pressure = read_pressure(case)
    t, pz = momentum_series(case, params)
    if pressure and len(t) >= 2:
        area = params["width"] * params["depth"]
        dp = bm.pressure_drop(pressure["p_bottom"], pressure["p_top"], params["gas_density"])
        out["momentum"] = bm.momentum_balance(t, pz, pressure["time"], dp,
                                              bed_weight_pa(params) * area, area)
    return out


def load_quick_bed(results: Path, ref_root: Path | None = None) -> dict[str, Any]:
    """What the quick bed's checks need: its case, the reference store and the round-off
    noise kept with it, the quick bed's deviations from the reference run at each shared
    time (None without a store or a noise) and its balances."""
    case = quick_case(results)
    ref = reference_dir(ref_root)
    out: dict[str, Any] = {"case": case, "ref": ref, "noise_file": NOISE_FILE,
                           "quantities": ALL_QUANTITIES, "noise": {}, "dev": None,
                           "members": noise_members(ref)}
    if case is None:
        return out
    require_store(ref)
    noise = read_noise(ref)
    if (ref / "reduced" / "series.csv").is_file() and noise:
        t_max = float(read_series(case)["time"][-1])
        # in the noise's units: relative to the range over the window it was measured on
        window = max(float(t[-1]) for t, _ in noise.values())
        out.update(noise=noise, t_max=t_max,
                   dev=deviations(case, ref, t_max, scale_until=max(window, t_max)),
                   not_round_off=not_round_off(case, ref, t_max))
    out["balances"] = balances(case)
    return out
