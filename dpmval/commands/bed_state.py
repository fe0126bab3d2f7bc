"""``dpmval bed-state``: save a long bed run's committable state, show, verify or seal them.

``save CASE --to DIR`` writes the restart folders (with collision records) and the folded
reduced store (see :mod:`dpmval.scenes.bed.save`), with its manifest, and swaps it in for
the state in DIR only once it verifies; ``dpmval bed --resume`` on a machine without the
case restores it from there. ``show`` lists the states ``--resume`` finds. ``verify``
checks every saved state and shipped packing against its manifest (a line each; exit 3 if
any does not verify). ``seal DIR`` writes the manifest of a state (or the packings of a
folder) saved without one, once it is checked to restore. ``noise MEMBER...`` measures the
round-off noise the quick bed's regression is held to, from quick beds that differ from
the reference run in round-off only, and keeps it with the state (see
:mod:`dpmval.scenes.bed.regression`).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from dpmval.errors import ParameterError
from dpmval.manifest import MANIFEST, CorruptData
from dpmval.scenes.bed.reduce import read_series
from dpmval.scenes.bed.regression import ROUND_OFF_PARAMS, measure_noise, write_noise
from dpmval.scenes.bed.save import reseal, save_state, seal_state
from dpmval.scenes.bed.state import (
    NOISE_FILE,
    REFERENCE_BED,
    STATE_FILE,
    case_params,
    describe,
    is_state,
    read_state,
    reference_root,
    state_dirs,
    state_roots,
)
from dpmval.scenes.bed.verify import restorable_problems, state_problems


def add_args(p: argparse.ArgumentParser) -> None:
    verbs = p.add_subparsers(dest="verb", metavar="VERB", required=True)
    s = verbs.add_parser("save", help="write CASE's restart and folded reduced store")
    s.add_argument("case", type=Path, help="a bed case folder (…/<label>/case)")
    s.add_argument("--to", type=Path, default=None,
                   help="state folder (default: the package's reference_runs/<label>)")
    s.add_argument("--approximate", action="store_true",
                   help="leave the collision records out (for measuring what they change)")
    s.add_argument("--note", default="", help="a line kept in the state's session log")
    s.set_defaults(fault_note="the previous state is as it was (a save swaps the new one "
                   "in only once it verifies)")
    w = verbs.add_parser("show", help="the saved states --resume would find")
    w.add_argument("dirs", nargs="*", type=Path, help="state folders (default: all found)")
    v = verbs.add_parser("verify", help="check every saved state and shipped packing "
                         "against its manifest (a line each; exit 3 if one does not verify)")
    v.add_argument("dir", nargs="?", type=Path, default=None,
                   help="one state folder, a folder of states or of packings (default: "
                   "the states --resume finds and the shipped packings)")
    v.add_argument("--deep", action="store_true",
                   help="also read every restart archive to its end and load every "
                   "snapshot (what a restore needs beyond the checksums)")
    e = verbs.add_parser("seal", help="write the manifest of a state (or of the packings "
                         "in a folder) saved without one, once it is checked to restore")
    e.add_argument("dir", type=Path, help="a state folder or a folder of packings")
    e.add_argument("--force", action="store_true",
                   help="rewrite a manifest that does not verify (after a deliberate edit)")
    n = verbs.add_parser("noise", help="measure the quick bed's round-off noise from member "
                         "runs and keep it with the state")
    n.add_argument("members", nargs="+", metavar="CASE[=LABEL]",
                   help="quick bed cases (…/u2umf/case) differing from the reference run "
                   f"only in {', '.join(ROUND_OFF_PARAMS)} or the machine; LABEL says how "
                   "(default: their ranks and decomposition)")
    n.add_argument("--state", type=Path, default=None,
                   help=f"the state folder (default: the package's {REFERENCE_BED})")


def run(args: argparse.Namespace) -> int:
    return {"save": run_save, "show": run_show, "noise": run_noise, "verify": run_verify,
            "seal": run_seal}[args.verb](args)


def run_save(args: argparse.Namespace) -> int:
    case = args.case
    if not (case / "case.json").is_file() or not (case / "reduced" / "series.csv").is_file():
        raise ParameterError("case", str(case), "a bed case folder with case.json and a "
                             "reduced store (reduced/series.csv)")
    dest = args.to or reference_root() / f"bed-{case.resolve().parent.name}"
    save_state(case, dest, exact=not args.approximate, note=args.note)
    print(describe(dest) + "; verifies")
    return 0


def run_show(args: argparse.Namespace) -> int:
    dirs = args.dirs or state_dirs(state_roots())
    for d in dirs:
        if not is_state(d):
            raise ParameterError("dirs", str(d), "a saved state folder (with state.json)")
        print(describe(d))
    if not dirs:
        print("no saved bed states")
    return 0


def _member(spec: str) -> tuple[Path, str]:
    path, _, label = spec.partition("=")
    case = Path(path)
    if not (case / "case.json").is_file() or not (case / "reduced" / "series.csv").is_file():
        raise ParameterError("members", spec, "a bed case folder with case.json and a "
                             "reduced store (reduced/series.csv)")
    if not label:
        p = case_params(case)
        label = f"{p['np']} rank(s), decompose '{p.get('decompose') or 'width'}'"
    return case, label


def run_noise(args: argparse.Namespace) -> int:
    state = args.state or reference_root() / REFERENCE_BED
    if not (state / STATE_FILE).is_file():
        raise ParameterError("--state", str(state), f"a saved state folder (with {STATE_FILE})")
    members = [_member(m) for m in args.members]
    t_max = min(float(read_series(c)["time"][-1]) for c, _ in members)
    noise = measure_noise([c for c, _ in members], state, t_max)
    how = f"dpmval bed-state noise, 0-{t_max:g} s"
    path = write_noise(state, noise, [lab for _, lab in members], how)
    if (state / MANIFEST).is_file():  # the state verifies with its new file
        reseal(state, [NOISE_FILE])
    for q, (t, v) in noise.items():
        print(f"{q}: {len(t)} times, RMS deviation up to {v.max():.3g} (at {t[v.argmax()]:g} s)")
    print(f"wrote {path}")
    return 0


def _targets(folder: Path | None) -> tuple[list[Path], list[tuple[Path, str]]]:
    """The states and (folder, key) packings ``verify``/``seal`` work on."""
    from dpmval.refdem import packing_store as ps  # numba (~0.5 s): verify/seal only
    shipped_dir, shipped_keys = ps.shipped_dir, ps.shipped_keys
    if folder is None:
        root = shipped_dir()
        return state_dirs(state_roots()), [(root, k) for k in shipped_keys(root)]
    if is_state(folder):
        return [folder], []
    states = state_dirs([folder])
    packings = [(folder, k) for k in shipped_keys(folder)]
    if not states and not packings:
        raise ParameterError("dir", str(folder), "a saved state folder (with state.json), "
                             "or a folder of states or of shipped packings (<key>.npz)")
    return states, packings


def run_verify(args: argparse.Namespace) -> int:
    from dpmval.refdem.packing_store import require_shipped  # numba: verify only

    states, packings = _targets(args.dir)
    bad = 0
    for d in states:
        found = state_problems(d) + (restorable_problems(d) if args.deep else [])
        if found:
            bad += 1
            name, what = found[0]
            more = f" (and {len(found) - 1} more)" if len(found) > 1 else ""
            print(f"FAILED  {d / name}: {what}{more}")
        else:
            n = sum(1 for p in d.rglob("*") if p.is_file()) - 1
            print(f"ok      {d}: {n} files verify (t = "
                  f"{read_state(d)['restart_time_s']:g} s{', restores' if args.deep else ''})")
    for root, key in packings:
        try:
            require_shipped(key, root)
            print(f"ok      {root / key}.npz: packing verifies")
        except CorruptData as exc:
            bad += 1
            print(f"FAILED  {exc.path}: {exc.what}")
    total = len(states) + len(packings)
    if not total:
        print("no saved bed states or shipped packings")
    if bad:
        print(f"dpmval: {bad} of {total} saved states and packings do not verify",
              file=sys.stderr)
        return 3
    return 0


def run_seal(args: argparse.Namespace) -> int:
    from dpmval.refdem.packing_store import seal_shipped  # numba: seal only

    states, packings = _targets(args.dir)
    for d in states:
        listed = seal_state(d, force=args.force)
        print(f"sealed  {d}: {len(listed)} files" if listed else
              f"ok      {d}: already sealed, verifies")
    for root, key in packings:
        print(f"sealed  {root / key}.npz" if seal_shipped(key, root) else
              f"ok      {root / key}.npz: already sealed, verifies")
    return 0
