"""``dpmval export CASE --vtk``: the case as VTK files ParaView opens as a time series."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from dpmval.export.vtk import export_vtk
from dpmval.outdir import check_writable


def add_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("case", type=Path, help="an OpenFOAM case folder (serial or decomposed)")
    p.add_argument("--vtk", action="store_true", required=True, help="write VTK (.vtu/.pvd)")
    p.add_argument("--times", nargs="+", default=None, metavar="T",
                   help="written times to export, 'latest' or 'all' (default: all)")
    p.add_argument("--out", type=Path, default=None,
                   help="output folder (default: CASE/postProcessing/dpmval-vtk)")
    p.add_argument("--ascii", action="store_true", help="ascii VTK instead of binary")


def run(args: argparse.Namespace) -> int:
    if args.out is not None:
        check_writable(args.out)
    info = export_vtk(args.case, args.out, args.times, binary=not args.ascii)
    print(json.dumps(info, indent=2))
    return 0
