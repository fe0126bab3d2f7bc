"""A saved state's reduced store, folded: a few MB however long the run gets.

A 20 s run reduces 2000 snapshots of per-cell sums (and every 0.05 s the particles); a
state keeps what the report and a resumed run read, in the case's own layout
(:func:`write_skeleton`): ``reduced/series.csv`` (every snapshot's scalars, unchanged),
``reduced/snap/<t>.npz`` where every full block of :data:`BLOCK_S` seconds of snapshots
is one file of per-cell means with a ``weight`` (the snapshots it holds) and the block's
first solid-fraction field for the snapshot figures, the pressure probes as
:data:`~dpmval.scenes.bed.reduce.PRESSURE_BLOCK_S` means in the solver's own
``postProcessing`` layout, and the particles' vertical momentum per snapshot (the inertia
term of the Δp balance; the particle arrays themselves are not kept: the restart has
them).
"""

from __future__ import annotations

import csv
import io
import json
import math
import shutil
from pathlib import Path
from typing import Any

import numpy as np

from dpmval.metrics import bed as bm
from dpmval.outdir import appended_text
from dpmval.scenes.bed.budget import BUDGET_FILE
from dpmval.scenes.bed.reduce import (
    PRESSURE_BLOCK_S,
    REDUCED,
    pressure_blocks,
    read_pressure,
    snapshot_files,
    time_name,
)
from dpmval.scenes.bed.state import (
    CHANGES_FILE,
    MOMENTUM_FILE,
    read_momentum,
    snapshot_momentum,
    spent_wall_s,
)

BLOCK_S = 0.1  # snapshots [k BLOCK_S, (k+1) BLOCK_S) fold into one weighted file
PRESSURE_PATCHES = (("pressureDrop", "p_bottom"), ("pressureTop", "p_top"))
PARTICLE_ARRAYS = ("xyz", "U", "omega")  # a snapshot's particles: not kept in a state


def block_of(t: float) -> int:
    return int(math.floor(t / BLOCK_S + 1e-6))


def fold_snapshots(snaps: list[tuple[float, Path]], t_last: float, dest: Path) -> int:
    """Write ``snaps`` (reduced snapshot files, some maybe already folded) into ``dest``.

    Every block before the one holding ``t_last`` becomes one file of weighted means; the
    snapshots of that last block, which the run is still filling, are copied as they are
    (a later save folds them). Returns the number of files written.
    """
    dest.mkdir(parents=True, exist_ok=True)
    by_block: dict[int, list[tuple[float, Path]]] = {}
    for ts, path in snaps:
        if ts <= t_last + 1e-9:
            by_block.setdefault(block_of(ts), []).append((ts, path))
    last_block = block_of(t_last)  # still filling: folded by a later save
    written = 0
    for k, members in sorted(by_block.items()):
        if k >= last_block or (len(members) == 1 and _weight(members[0][1]) > 1):
            for _, path in members:  # an open block, or one already folded: as it is,
                with np.load(path) as z:  # less particle arrays (the restart has them)
                    kept = {k: z[k] for k in z.files if k not in PARTICLE_ARRAYS}
                    if len(kept) == len(z.files):
                        shutil.copyfile(path, dest / path.name)
                    else:
                        np.savez_compressed(dest / path.name, **kept)
                written += 1
            continue
        total = 0.0
        acc: dict[str, np.ndarray] = {}
        first_volume = None
        t_first, t_end = members[0][0], members[-1][0]
        for _, path in members:
            with np.load(path) as z:
                w = float(z["weight"]) if "weight" in z.files else 1.0
                if first_volume is None:
                    first_volume = np.asarray(z["snapshot_volume"] if "snapshot_volume"
                                              in z.files else z["volume"], np.float32)
                for name in ("volume", "count", "velocity"):
                    acc[name] = acc.get(name, 0.0) + w * np.asarray(z[name], float)
                total += w
        assert first_volume is not None  # set by the first of members (never empty)
        # (typed Any: some numpy stubs hold every value of a **dict to savez's
        # allow_pickle: bool as well)
        payload: dict[str, Any] = {name: (arr / total).astype(np.float32)
                                   for name, arr in acc.items()}
        payload.update(time=np.array(t_first), t_last=np.array(t_end),
                       weight=np.array(total), snapshot_volume=first_volume)
        np.savez_compressed(dest / f"{time_name(t_first)}.npz", **payload)
        written += 1
    return written


def _weight(path: Path) -> float:
    with np.load(path) as z:
        return float(z["weight"]) if "weight" in z.files else 1.0


def _write_probe(path: Path, t: np.ndarray, p: np.ndarray, note: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(f"# {note}\n# Time          \tareaAverage(p)\n")
        for ti, pi in zip(t, p, strict=True):
            fh.write(f"{ti:.9g}\t{pi:.9g}\n")


def copy_rows_until(src: Path, dest: Path, t_last: float) -> None:
    """Copy a CSV whose first column is the time: its header and the rows to ``t_last``."""
    with open(dest, "w", encoding="utf-8", newline="") as fout:
        rows = csv.reader(io.StringIO(appended_text(src)))  # whole rows only
        w = csv.writer(fout)
        w.writerow(next(rows))
        for row in rows:
            if row and float(row[0]) <= t_last + 1e-9:
                w.writerow(row)


def write_skeleton(case: Path, out: Path, params: dict[str, Any], t_last: float) -> None:
    """``case``'s reduced store to ``t_last``, folded, into ``out`` (a state's folder)."""
    red = out / REDUCED
    red.mkdir(parents=True)
    # one row per snapshot (the series; the momentum budget, if the run kept one): to t_last
    for name in ("series.csv", BUDGET_FILE):
        if (case / REDUCED / name).is_file():
            copy_rows_until(case / REDUCED / name, red / name, t_last)
    snaps = snapshot_files(case)
    fold_snapshots(snaps, t_last, red / "snap")
    (red / "wall_s.json").write_text(json.dumps({"wall_s": spent_wall_s(case)}), encoding="utf-8")
    if (case / REDUCED / CHANGES_FILE).is_file():
        shutil.copyfile(case / REDUCED / CHANGES_FILE, red / CHANGES_FILE)
    # the particles' vertical momentum per snapshot: kept rows plus the new snapshots
    m_p = float(bm.sphere_mass(params["particle_diameter"], params["particle_density"]))
    mom = dict(read_momentum(case))
    mom.update(snapshot_momentum(snaps, m_p))
    with open(red / MOMENTUM_FILE, "w", encoding="utf-8") as fh:
        fh.write("time,momentum_z_Ns\n")
        for ts in sorted(mom):
            if ts <= t_last + 1e-9:
                fh.write(f"{time_name(ts)},{mom[ts]:.9g}\n")
    pressure = read_pressure(case)
    if pressure:
        sel = pressure["time"] <= t_last + 1e-9
        blocks = pressure_blocks({k: v[sel] for k, v in pressure.items()})
        for name, key in PRESSURE_PATCHES:
            _write_probe(out / "postProcessing" / name / "0" / "surfaceFieldValue.dat",
                         blocks["time"], blocks[key],
                         f"dpmval state: means over {PRESSURE_BLOCK_S:g} s of solver steps")
