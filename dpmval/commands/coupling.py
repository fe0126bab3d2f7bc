"""``dpmval coupling CASE``: a bed case's momentum budget, particle side against gas side."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from dpmval.scenes.bed.coupling import coupling_windows


def add_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("case", type=Path, help="a bed case folder run with --set keep_raw=true "
                   "(or a fixed-bed Ergun case)")
    p.add_argument("--per-window", type=int, default=10, metavar="N",
                   help="written intervals per window (default 10)")


def _num(x: float, fmt: str) -> str:
    return "–" if x is None or (isinstance(x, float) and math.isnan(x)) else format(x, fmt)


def run(args: argparse.Namespace) -> int:
    if args.per_window < 1:
        print(f"dpmval coupling: --per-window must be >= 1, not {args.per_window}")
        return 2
    rows = coupling_windows(args.case, args.per_window)
    if rows and "gas_gap_pct_of_drag" in rows[0]:
        print("fixed bed: time, Δp·A, drag (−ΣUTrans/Δt), 1/A-weighted faces; "
              "gaps in % of the drag")
        for r in rows:
            print(f"  {r['end_s']:.4g} s  Δp·A {r['dp_area_N']:.4f} N  drag {r['drag_N']:.4f} N"
                  f"  faces {r['transmitted_N']:.4f} N  gas gap {r['gas_gap_pct_of_drag']:+.2f} %"
                  f"  face-weighting model {r['model_gap_pct_of_drag']:+.2f} %")
        return 0
    print("window (s)      Δp·A(N)  drag(N)±SE     Σf_z(N)  W+dP/dt(N)  "
          "gas gap  (1/A faces)  particle gap   [% of W, ± the drag's SE]")
    for r in rows:
        print(f"{r['start_s']:.3f}-{r['end_s']:.3f}  {_num(r['dp_area_N'], '7.3f')}  "
              f"{r['drag_N']:7.3f}±{_num(r['drag_se_N'], '.3f')}  {r['collision_fz_N']:+7.3f}  "
              f"{r['weight_plus_dPdt_N']:8.3f}   {_num(r['gas_gap_pct_W'], '+6.1f')}   "
              f"({r['model_gap_pct_W']:+5.1f})     {r['particle_gap_pct_W']:+6.1f}   "
              f"± {_num(r['se_pct_W'], '.1f')}")
    return 0
