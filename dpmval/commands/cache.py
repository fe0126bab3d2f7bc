"""``dpmval cache info|prune|ship-packing``: where the result cache is, what it holds,
trim it; copy a settled packing into the package so a bare clone reuses it.

The cache is ``$DPMVAL_CACHE``, else ``$XDG_CACHE_HOME/dpmval``, else ``~/.cache/dpmval``
(see :mod:`dpmval.cache`). Pruning only ever costs reruns: every entry can be recomputed.
Beside the results it holds kept blockMesh meshes (``meshes/``), rendered case files
(``rendered/``) and drawn figures (``figures/``); ``info`` counts them and ``prune``
trims them by the same rules, since they too grow with every new case and cost only a
re-mesh, a re-render or a redraw when gone.
"""

from __future__ import annotations

import argparse
import re
import time

from dpmval.cache import KEPT, ResultCache
from dpmval.commands.common import size_text
from dpmval.errors import ParameterError

_UNITS = {"": 1, "k": 1e3, "m": 1e6, "g": 1e9, "t": 1e12}


def parse_size(text: str) -> int:
    """``500M``, ``2G``, ``1.5g``, ``800000`` (bytes; decimal units, B optional)."""
    match = re.fullmatch(r"\s*([0-9]*\.?[0-9]+)\s*([kKmMgGtT]?)[bB]?\s*", text)
    if not match:
        raise ParameterError("max-size", text, "a size such as 500M, 2G or 800000 (bytes)")
    return int(float(match.group(1)) * _UNITS[match.group(2).lower()])


def add_args(p: argparse.ArgumentParser) -> None:
    csub = p.add_subparsers(dest="cache_command", metavar="ACTION", required=True)
    csub.add_parser("info", help="where the cache is and what it holds")
    prune = csub.add_parser("prune", help="remove entries: results, kept meshes, "
                                          "rendered files and figures (they are recomputed when "
                                          "needed); needs at least one option")
    prune.add_argument("--older-than", type=float, default=None, metavar="DAYS",
                       help="entries not used for more than DAYS days")
    prune.add_argument("--max-size", type=parse_size, default=None, metavar="SIZE",
                       help="least recently used entries, of every kind together, until "
                            "the rest fit SIZE (e.g. 500M, 2G)")
    prune.add_argument("--corrupt", action="store_true",
                       help="verify every entry against its manifest; remove the corrupt "
                            "ones and everything quarantined")
    prune.add_argument("--dry-run", action="store_true", help="say what would go; keep it")
    ship = csub.add_parser("ship-packing", help="copy a settled packing (by its key, as "
                           "the run's record names it) into dpmval/packings")
    ship.add_argument("key", help="the packing's key (64 hex digits)")


def run(args: argparse.Namespace) -> int:
    return {"info": run_info, "prune": run_prune,
            "ship-packing": run_ship}[args.cache_command](args)


def run_ship(args: argparse.Namespace) -> int:
    if not re.fullmatch(r"[0-9a-f]{64}", args.key):
        raise ParameterError("key", args.key, "a packing key: 64 hex digits")
    from dpmval.refdem.packing_store import ship_packing  # heavy: numba, ship-packing only

    path = ship_packing(args.key)
    print(f"shipped {path} ({size_text(path.stat().st_size)})")
    return 0


def run_info(args: argparse.Namespace) -> int:
    cache = ResultCache()
    info = cache.info()

    def when(t: float | None) -> str:
        return time.strftime("%Y-%m-%d %H:%M", time.localtime(t)) if t else "-"

    print(f"cache       {info['root']}{'' if cache.root.exists() else ' (not created yet)'}")
    print(f"entries     {info['entries']} ({size_text(info['entries_bytes'])}); "
          f"used {when(info['oldest_use'])} .. {when(info['newest_use'])}")
    for kind, kept in info["kept"].items():
        print(f"{kind:<12}{kept['entries']} ({size_text(kept['bytes'])}); "
              f"used {when(kept['oldest_use'])} .. {when(kept['newest_use'])}; "
              f"{KEPT[kind].what}")
    print(f"quarantine  {info['quarantined']} corrupt entries "
          f"({size_text(info['quarantined_bytes'])}) in {cache.root / 'quarantine'}")
    print(f"temporary   {info['temporaries']} half-written (running or killed writers)")
    for name, size in info["other"].items():
        print(f"other       {name}/ ({size_text(size)})")
    return 0


def run_prune(args: argparse.Namespace) -> int:
    if args.older_than is None and args.max_size is None and not args.corrupt:
        raise ParameterError("prune", "(no option)",
                             "at least one of --older-than DAYS, --max-size SIZE, --corrupt")
    if args.older_than is not None and args.older_than < 0:
        raise ParameterError("older-than", args.older_than, "a number of days >= 0")
    cache = ResultCache()
    removed = cache.prune(
        older_than_s=None if args.older_than is None else args.older_than * 86400.0,
        max_bytes=args.max_size, corrupt=args.corrupt, dry_run=args.dry_run)
    verb = "would remove" if args.dry_run else "removed"
    for path, size, why in removed:
        print(f"{verb} {path} ({size_text(size)}): {why}")
    print(f"{verb} {len(removed)} ({size_text(sum(s for _, s, _ in removed))}) from {cache.root}")
    return 0
