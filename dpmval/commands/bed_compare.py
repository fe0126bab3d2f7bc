"""``dpmval bed-compare A B``: two bed runs, every Tables 4-5 column within 2 combined SE.

For a code-to-code check (DPMFoam against refdem on the same case) or a setting's effect
(DPMFoam at two stiffnesses): each run over its own stationary window. Exit 1 when a
column differs by more than its bound, 0 otherwise (n/a included: the table says why);
reads only (:func:`dpmval.scenes.bed.compare.compare_beds`).
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

from dpmval.errors import CheckFailed
from dpmval.metrics.two_runs import TOL_CODES_SE
from dpmval.outdir import check_parent_writable, write_atomic
from dpmval.scenes.bed.compare import compare_beds


def add_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("a", type=Path, metavar="A", help="a bed case folder or saved state")
    p.add_argument("b", type=Path, metavar="B", help="the other run")
    p.add_argument("--json", type=Path, default=None, metavar="FILE",
                   help="also write the comparison as JSON")


def _g(v: float, digits: int = 4) -> str:
    return f"{v:.{digits}g}" if math.isfinite(v) else "–"


def _side(name: str, r: dict[str, Any]) -> str:
    kind = "saved state" if r["saved_state"] else "case"
    return (f"{name}: {r['dir']} ({r['code']} {kind}, {r['params'].get('u_over_umf')} Umf, "
            f"to {r['t_last']:.2f} s): {r['window_status']}")


def _balance(r: dict[str, Any]) -> str:
    v = r["stats"].get("pressure_drop_vs_weight_pct")
    return f"{v:+.2f} %" if isinstance(v, float) and math.isfinite(v) else "–"


def render(res: dict[str, Any]) -> str:
    """The comparison as the table the command prints."""
    lines = [_side("A", res["a"]), _side("B", res["b"])]
    diff = res["differs_in"]
    lines.append("differs in: " + (", ".join(f"{k} {v[0]!r} -> {v[1]!r}"
                                             for k, v in diff.items()) or "no dynamics setting"))
    head = (f"{'column':<24} {'A ± SE':>20} {'B ± SE':>20} {'A − B':>10} "
            f"{f'{TOL_CODES_SE:g}·SE comb.':>11}  verdict")
    lines += [head, "-" * len(head)]
    for c in res["columns"]:
        bound = TOL_CODES_SE * c["combined_se"]
        label = f"{c['label']} [{c['unit']}]"
        lines.append(f"{label:<24} {_g(c['a']) + ' ± ' + _g(c['a_se'], 2):>20} "
                     f"{_g(c['b']) + ' ± ' + _g(c['b_se'], 2):>20} {_g(c['diff'], 3):>10} "
                     f"{_g(bound, 2):>11}  {c['status']} ({c['detail']})")
    lines.append(f"momentum balance (Δp less the bed's momentum change, vs its weight): "
                 f"A {_balance(res['a'])}, B {_balance(res['b'])}")
    lines.append(f"overall: {res['status']}")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    if args.json is not None:
        check_parent_writable(args.json)
    res = compare_beds(args.a, args.b)
    print(render(res))
    if args.json is not None:
        out = {k: v for k, v in res.items() if k not in ("a", "b")}
        for side in ("a", "b"):
            out[side] = {k: v for k, v in res[side].items() if k != "params"}
        write_atomic(args.json, json.dumps(out, indent=2, default=str) + "\n")
    if res["status"] == "fail":
        bad = [c["label"] for c in res["columns"] if c["status"] == "fail"]
        raise CheckFailed(f"A and B differ beyond {TOL_CODES_SE:g} combined SE in "
                          + ", ".join(bad))
    return 0
