"""Every pass/fail rule of the report, and every tolerance it holds results to.

The tolerances are defined once, in the block below: the paper's (``dpmval/paper``,
``tolerances.csv`` says where each comes from), the oblique suite's own, or a physics
bound with its reason next to it. The renderers import them from here to colour a cell
or print a band, so a tolerance changed here changes the check, its table and its figure
together.

A rule reads the plain data :mod:`dpmval.report.load` produced and returns
:class:`~dpmval.report.model.Check` rows; it never reads a file and never raises for bad
results: missing ones give ``missing``, a malformed section one failed check.
"""

from __future__ import annotations

import logging
import math
from typing import Any

import numpy as np
import pandas as pd

from dpmval import paper
from dpmval.metrics.bed import MIN_WINDOW_S
from dpmval.metrics.ergun import check_range, window_verdict
from dpmval.report.baseline import check_key
from dpmval.report.fmt import (
    case_range,
    is_num,
    pct,
    run_name,
    short_form,
    sig,
    to_float,
    when,
)
from dpmval.report.model import Check, Results, SectionData, col
from dpmval.report.oblique_checks import oblique_checks
from dpmval.report.reference_checks import reference_checks
from dpmval.scenes.bed.outputs import TABLE4, TABLE5
from dpmval.scenes.bed.regression import judge
from dpmval.scenes.bed.scene import BedScene

log = logging.getLogger(__name__)

# ---------------------------------------------------------------------------- tolerances

# collisions (paper Sect. 4.1, Tables 1-2)
TOL_IMPULSE_THEORY_PCT = paper.tolerance("impulse_vs_theory_pct")
TOL_IMPULSE_PAPER_PCT = paper.tolerance("impulse_vs_paper_pct")
TOL_INTERP_PAPER_PCT = paper.tolerance("interp_vs_paper_pct")
TOL_REFDEM_REL = paper.tolerance("refdem_vs_dpmfoam_rel")
IMPULSE_EXEMPT = paper.setup_cases("large_error_cases")  # impulse inaccurate: high E, large dt
# Ergun (Fig. 12): below ERGUN_BELOW_UMF against Eq. 41, above BED_WEIGHT_ABOVE_UMF
# against the bed weight (Eq. 40); in between (around fluidisation) shown, not checked
TOL_ERGUN_PCT = paper.tolerance("ergun_pct")
ERGUN_BELOW_UMF = paper.tolerance("ergun_below_umf")
TOL_BED_WEIGHT_PCT = paper.tolerance("bed_weight_pct")
BED_WEIGHT_ABOVE_UMF = paper.tolerance("bed_weight_above_umf")
# the reference bed runs (Tables 4-5 at each velocity): the rule and its tolerances are
# dpmval.metrics.tables45's (tolerances.csv), the checks dpmval.report.reference_checks'
# the expansion frequency needs >= 2 periods above the spectrum's main lobe (2 / T):
# a shorter averaging window leaves it undefined (NaN), which is not a failure
FREQ_WINDOW_S = 2.0
# the quick bed against the reference run, at every shared time: within NOISE_K times the
# round-off ensemble's spread reached by then (its members' RMS deviation, running max; a
# member's difference from the reference is another realisation's: for a normal spread
# 3 RMS leaves 0.3 % per time), and never tighter than NOISE_FLOOR of the quantity's range
# (1 000 x the stored 9 significant digits; it matters only before every member has
# parted, where a run with another setting fails the settings comparison anyway).
# Measured in docs/bed.md: each member left out sits at 0.31-0.58 of the bound.
NOISE_K = 3.0
NOISE_FLOOR = 1e-6
# the quick bed: the box is closed, so only round-off may change the particles' summed
# mass (float sums of 24 750 masses, ~1e-12 relative)
TOL_MASS_REL = 1e-9
# the terms Δp·A = W + dP/dt leaves out - the gas's weight (0.24 % of W), its inertia and
# wall shear (< 0.05 %) - and the standard error of a 10 ms mean of the per-step Δp
# (±1 N step-to-step scatter over 500 steps: ~1 % of W) sum to < 2 %. Not among them, and
# measured as the failure (docs/bed.md): the rebound friction on the symmetry front/back
# planes, which DPMFoam applies outside every force it reports, and with it off a pressure
# drop 12-15 % of W below the drag the particles hand the gas (DPMFoam's gas momentum
# passes the cloud's force through 1/A-weighted face fluxes: not conservative)
TOL_BALANCE_PCT = 2.0
# oblique impacts: TOL_OBLIQUE_PCT, TOL_OBLIQUE_ROUND_OFF in report/oblique_checks.py


def ergun_range(u_over_umf: pd.Series) -> np.ndarray:
    """Which check a velocity is held to: 'ergun', 'weight' or '' (not checked)."""
    return check_range(u_over_umf.to_numpy(dtype=float), ERGUN_BELOW_UMF,
                       BED_WEIGHT_ABOVE_UMF)


# ---------------------------------------------------------------------------- all of them

def evaluate(res: Results) -> list[Check]:
    """Every check, in the summary table's order; a rule that raises is one failed check."""
    checks: list[Check] = []
    for name, fn in (("collisions", collision_checks), ("bed", bed_checks),
                     ("ergun", ergun_checks)):
        sec = res.sections[name]
        try:
            new = fn(sec)
        except Exception as exc:  # noqa: BLE001
            log.exception("checks of %s failed", name)
            new = [Check(name, f"{name} checks", "–", "fail",
                         detail=f"evaluating the checks raised {type(exc).__name__}: {exc}",
                         anchor=name)]
        for c in new:
            c.stale = sec.freshness.stale and c.status in ("pass", "fail")
            c.computed = when(sec.freshness.written_at) if c.status in (
                "pass", "fail", "n/a") else ""
        checks.extend(new)
    checks.extend(reference_checks(res.references))
    try:
        checks.extend(quick_bed_checks(res.quick_bed))
    except Exception as exc:  # noqa: BLE001 - a broken check must not break the report
        log.exception("quick bed checks failed")
        checks.append(_quick_bed_failed(exc))
    checks.extend(oblique_checks(res.oblique, res.sections["collisions"]))
    seen: dict[str, int] = {}
    for c in checks:  # a short value for the summary; a key unique in the report
        c.short = c.short or short_form(c.measured)
        key = check_key(c)
        seen[key] = seen.get(key, 0) + 1
        c.key = key if seen[key] == 1 else f"{key}-{seen[key]}"
    return checks


def summary(checks: list[Check]) -> tuple[dict[str, int], str]:
    """Counts per status (and possibly stale) and the overall verdict."""
    counts = {s: sum(1 for c in checks if c.status == s) for s in ("pass", "fail", "missing",
                                                                     "n/a")}
    counts["stale"] = sum(1 for c in checks if getattr(c, "stale", False))
    overall = ("fail" if counts["fail"] else "incomplete" if counts["missing"] or
               counts["stale"] else "pass")
    return counts, overall


# ---------------------------------------------------------------------------- collisions

def collision_checks(data: SectionData) -> list[Check]:
    # Cases 8-10 (E = 5e10 at dt = 1e-5: ~1 step per contact) are exempt from all three
    # per-case checks: the paper itself calls their impulse inaccurate, and an unresolved
    # contact's numbers depend on where the few samples fall, so they need not match it.
    ex = f"; cases {case_range(IMPULSE_EXEMPT)} exempt"
    names = [
        ("Impulse vs theory m·Δv", f"|error| ≤ {TOL_IMPULSE_THEORY_PCT:g} %{ex}"),
        ("Impulse vs paper's DPMFoam", f"|deviation| ≤ {TOL_IMPULSE_PAPER_PCT:g} %{ex}"),
        ("Max interpenetration vs paper", f"|deviation| ≤ {TOL_INTERP_PAPER_PCT:g} %{ex}"),
        ("Reference DEM vs DPMFoam", f"relative difference ≤ {TOL_REFDEM_REL:g}"),
    ]
    if not data.present:
        return [Check("collisions", n, t, "missing", detail=f"run `{data.command}`",
                      anchor="collisions") for n, t in names]
    df = data.frame
    out = []
    sel = df[~df["case"].isin(IMPULSE_EXEMPT)]
    scope = "cases " + case_range(tuple(sorted(int(c) for c in df["case"])))
    for (name, tol_text), key, column, tol, what in (
            (names[0], "impulse_vs_theory", "impulse_error_pct", TOL_IMPULSE_THEORY_PCT,
             "impulse error"),
            (names[1], "impulse_vs_paper", "dev_impulse_pct", TOL_IMPULSE_PAPER_PCT,
             "impulse deviation"),
            (names[2], "interp_vs_paper", "dev_interp_pct", TOL_INTERP_PAPER_PCT,
             "interpenetration deviation")):
        c = _worst_check("collisions", name, tol_text, sel, column, tol, what)
        c.key, c.scope = f"collisions.{key}", scope
        out.append(c)
    agree = data.extra.get("agreement")
    if agree is None or agree.empty:
        out.append(Check("collisions", *names[3], "missing",
                         detail="no reference-DEM rows (backend=refdem) or agreement file "
                         f"in the collision results; run `{data.command}` with the reference "
                         "DEM", anchor="collisions-refdem"))
    else:
        i = agree["max_rel_diff"].astype(float).idxmax()
        worst = float(agree.at[i, "max_rel_diff"])
        case = agree.at[i, "case"]
        status = "pass" if worst <= TOL_REFDEM_REL else "fail"
        n_bad = int((agree["max_rel_diff"].astype(float) > TOL_REFDEM_REL).sum())
        out.append(Check("collisions", *names[3], status, measured=sig(worst, 2),
                         detail=f"worst: case {case} ({agree.at[i, 'quantity']}); "
                         f"{len(agree)} case(s) compared, {n_bad} outside",
                         anchor="collisions-refdem", key="collisions.refdem_vs_dpmfoam",
                         scope="cases " + case_range(tuple(sorted(
                             int(c) for c in agree["case"] if is_num(c)))),
                         value=worst))
    return out


def _worst_check(section: str, name: str, tol_text: str, df: pd.DataFrame, column: str,
                 tol: float, what: str) -> Check:
    vals = col(df, column)
    ok = vals.notna()
    if not ok.any():
        return Check(section, name, tol_text, "n/a", detail=f"no {what} values",
                     anchor=section)
    absval = vals[ok].abs()
    i = absval.idxmax()
    worst = vals.at[i]
    n_bad = int((absval > tol).sum())
    status = "pass" if n_bad == 0 else "fail"
    bad_cases = df.loc[absval[absval > tol].index, "case"].tolist() if "case" in df else []
    detail = f"worst: case {int(df['case'].at[i])}; {int(ok.sum())} case(s) checked"
    if n_bad:
        detail += f", {n_bad} outside (cases {', '.join(str(c) for c in bad_cases[:12])}"
        detail += "…)" if len(bad_cases) > 12 else ")"
    return Check(section, name, tol_text, status, measured=pct(worst), detail=detail,
                 anchor=section, value=float(worst))


# ---------------------------------------------------------------------------- bed

BED_METRICS = TABLE4 + TABLE5


def _window_s(row: pd.Series) -> float | None:
    """Length of a run's averaging window: window columns, else the simulated time."""
    if is_num(row.get("window_start_s")) and is_num(row.get("window_end_s")):
        return float(row["window_end_s"]) - float(row["window_start_s"])
    return float(row["simulated_s"]) if is_num(row.get("simulated_s")) else None


def bed_checks(data: SectionData) -> list[Check]:
    n1 = ("Bed metrics finite", "every metric of bed_summary.csv is a finite number")
    n2 = ("No particle lost", "particle count at the end = at the start (0 lost)")
    if not data.present:
        return [Check("bed", *n, "missing", detail=f"run `{data.command}`", anchor="bed")
                for n in (n1, n2)]
    df = data.frame
    have = [c for c in BED_METRICS if c in df.columns]
    missing_cols = [c for c in BED_METRICS if c not in df.columns]
    bad, unresolved = [], []
    rows = dict(df.iterrows())  # label -> the row, as df.loc[label] gives it
    for c in have:
        for i, v in df[c].items():
            if is_num(v):
                continue
            where = (f"{c} at u/Umf={sig(df.at[i, 'u_over_umf'], 3)}"
                     if "u_over_umf" in df else c)
            span = _window_s(rows[i])
            if c == "expansion_frequency_Hz" and span is not None and span < FREQ_WINDOW_S:
                unresolved.append(f"{where} ({sig(span, 2)} s window)")
            else:
                bad.append(where)
    status = "fail" if bad else "pass"
    if not have:
        status = "n/a"
    detail = f"{len(have)} metric(s) × {len(df)} run(s)"
    if bad:
        detail += "; not finite: " + ", ".join(bad[:6])
    if unresolved:
        detail += (f"; no frequency resolvable (windows < {FREQ_WINDOW_S:g} s cannot hold "
                   "2 periods of the paper's 1.4-2.6 Hz): " + ", ".join(unresolved[:6]))
    if missing_cols:
        detail += "; columns absent: " + ", ".join(missing_cols)
    scope = bed_scope(df)
    checks = [Check("bed", *n1, status, measured=f"{len(bad)} non-finite", detail=detail,
                    anchor="bed", key="bed.metrics_finite", scope=scope,
                    value=float(len(bad)))]
    lost = None
    how = ""
    if "particles_lost" in df.columns:
        lost = df["particles_lost"]
        how = "particles_lost column"
    elif "n_particles_start" in df.columns and "n_particles_end" in df.columns:
        lost = df["n_particles_start"] - df["n_particles_end"]
        how = "n_particles_start − n_particles_end"
    elif "n_particles_end" in df.columns and "n_particles" in df.columns:
        lost = df["n_particles"] - df["n_particles_end"]
        how = "n_particles − n_particles_end"
    counts = data.extra.get("counts") or []
    if lost is not None and lost.notna().any():
        total = int(lost.fillna(0).clip(lower=0).sum())
        checks.append(Check("bed", *n2, "pass" if total == 0 and lost.notna().all()
                            else "fail", measured=f"{total} lost",
                            detail=f"from {how}, {len(df)} run(s)", anchor="bed",
                            key="bed.no_particle_lost", scope=scope, value=float(total)))
    elif counts:
        total = sum(max(c["first"] - c["min"], 0) for c in counts)
        checks.append(Check("bed", *n2, "pass" if total == 0 else "fail",
                            measured=f"{total} lost",
                            detail=f"particle count over time in {len(counts)} series",
                            anchor="bed", key="bed.no_particle_lost", scope=scope,
                            value=float(total)))
    else:
        checks.append(Check("bed", *n2, "n/a",
                            detail="results carry no particle count at start and end "
                            "(particles_lost or n_particles_start/n_particles_end)",
                            anchor="bed"))
    return checks


def bed_scope(df: pd.DataFrame) -> str:
    """What a bed_summary.csv's checks are measured over: its profiles and velocities."""
    prof = sorted({str(p) for p in df["profile"].dropna()}) if "profile" in df else []
    us = sorted({float(u) for u in col(df, "u_over_umf").dropna()})
    return " ".join(filter(None, ["/".join(prof), ", ".join(f"{u:g}" for u in us)
                                  + " Umf" if us else ""]))


def deviation(value: float, ref: float) -> float:
    """(value - ref) / ref in percent (NaN against 0)."""
    return 100.0 * (value - ref) / ref if ref else math.nan


QUICK_NAMES = (f"Quick bed repeats the reference run's first "
               f"{BedScene.profiles['quick']['end_time']:g} s",
               "Quick bed: particle mass constant", "Quick bed: Δp·A = W + dP/dt")


def _quick_bed_failed(exc: BaseException) -> Check:
    return Check("bed", "quick bed checks", "–", "fail",
                 detail=f"evaluating them raised {type(exc).__name__}: {exc}", anchor="bed")


def quick_bed_checks(q: dict[str, Any]) -> list[Check]:
    """The quick bed against the reference run's start (within the round-off
    ensemble's spread at each time), its particle mass (round-off) and its momentum balance."""
    if q.get("error") is not None:
        return [_quick_bed_failed(q["error"])]
    names = QUICK_NAMES
    if q.get("case") is None:
        return [Check("bed", n, "–", "missing", detail="run `dpmval bed --profile quick`",
                      anchor="bed") for n in names]
    out = []
    if q.get("dev") is None:
        out.append(Check("bed", names[0], "round-off noise per time", "missing",
                         detail=f"no reference store or {q['noise_file']} (per-time "
                         f"layout) in {q['ref']}", anchor="bed"))
    else:
        verdict = judge(q["dev"], q["noise"], NOISE_K, NOISE_FLOOR)
        bad = [k for k in q["quantities"] if not (verdict[k]["ratio"] <= 1.0)]
        members = q.get("members") or []
        other = q.get("not_round_off") or []
        worst_ratio = max(v["ratio"] for v in verdict.values())
        out.append(Check(
            "bed", names[0],
            f"|dev(t)| ≤ {NOISE_K:g} × the round-off spread reached by t ({len(members)} "
            f"members' RMS; floor {NOISE_FLOOR:g})",
            "fail" if bad or other else "pass", key="bed.quick.regression", scope="quick",
            value=float(worst_ratio), short=f"{worst_ratio:.2f} of the bound",
            measured="; ".join(
                f"{k} {v['ratio']:.2f} of the bound at {v['time_s']:g} s "
                f"(max |dev| {v.get('max_abs_dev', math.nan):.2g})"
                for k, v in verdict.items()),
            detail=(f"{min(v['n'] for v in verdict.values())}+ shared times up to "
                    f"{q['t_max']:g} s; members: {'; '.join(members) or 'none named'}"
                    + (f"; beyond the bound: {', '.join(bad)}" if bad else "")
                    + (f"; not the reference run's settings ({'; '.join(other)}): a "
                       "deviation is that change, not round-off" if other else "")),
            anchor="bed"))
    bal = q["balances"]
    me = bal["mass_error_rel"]
    out.append(Check("bed", names[1], f"≤ {TOL_MASS_REL:g} relative (round-off)",
                     "pass" if me <= TOL_MASS_REL else "fail", measured=f"{me:.2g}",
                     detail="max over every snapshot", anchor="bed", key="bed.quick.mass",
                     scope="quick", value=float(me)))
    mb = bal.get("momentum")
    if mb is None or not len(mb["time"]):
        out.append(Check("bed", names[2], f"|residual| ≤ {TOL_BALANCE_PCT:g} % of W",
                         "missing", detail="no pressure probes or snapshots", anchor="bed"))
    else:
        r = mb["residual_pct"]
        k = int(np.argmax(np.abs(r)))
        out.append(Check(
            "bed", names[2], f"|residual| ≤ {TOL_BALANCE_PCT:g} % of W per interval",
            "pass" if np.all(np.abs(r) <= TOL_BALANCE_PCT) else "fail",
            key="bed.quick.momentum_balance", scope="quick", value=float(r[k]),
            short=f"worst {r[k]:+.1f} % of W",
            measured=f"worst {r[k]:+.1f} % at {mb['time'][k]:.4f} s; median "
                     f"{np.median(r):+.1f} %",
            detail=(f"{len(r)} intervals between snapshots; Δp·A {mb['dp_area_N'][k]:.3f} N "
                    f"vs W + dP/dt {mb['weight_plus_dPdt_N'][k]:.3f} N there; measured cause "
                    "(docs/bed.md): the rebound friction DPMFoam applies where a particle's "
                    "centre reaches the symmetry front/back planes, outside every collision "
                    "force and coupling term (up to +44 %); with it set to 0 the residual "
                    "turns to -4 … -21 %, and `dpmval coupling` puts that on the gas side: "
                    "the particles close on their drag and contact forces within their SE, "
                    "the pressure drop falls 12-15 % of W below that drag (DPMFoam's "
                    "face-flux coupling is not conservative)"),
            anchor="bed"))
    return out


# ---------------------------------------------------------------------------- ergun

def ergun_checks(data: SectionData) -> list[Check]:
    n1 = (f"Δp vs Ergun below {ERGUN_BELOW_UMF:g} Umf", f"|deviation| ≤ {TOL_ERGUN_PCT:g} %")
    n2 = (f"Δp vs bed weight above {BED_WEIGHT_ABOVE_UMF:g} Umf",
          f"|deviation| ≤ {TOL_BED_WEIGHT_PCT:g} %")
    if not data.present:
        return [Check("ergun", *n, "missing", detail=f"run `{data.command}`", anchor="ergun")
                for n in (n1, n2)]
    df = data.frame.copy()
    df["case"] = range(1, len(df) + 1)
    out = []
    profile = (data.extra.get("ergun", {}).get("summary") or {}).get("profile")
    for (name, tol_text), sel, column, tol, key in (
            (n1, df["check"] == "ergun", "dev_ergun_pct", TOL_ERGUN_PCT, "ergun.vs_ergun"),
            (n2, df["check"] == "weight", "dev_weight_pct", TOL_BED_WEIGHT_PCT,
             "ergun.vs_bed_weight")):
        sub = df[sel]
        vals = col(sub, column).dropna()
        if vals.empty:
            out.append(Check("ergun", name, tol_text, "n/a",
                             detail="no velocity in this range", anchor="ergun"))
            continue
        i = vals.abs().idxmax()
        n_bad = int((vals.abs() > tol).sum())
        points = ", ".join(sig(u, 3) for u in col(sub.loc[vals.index], "u_over_umf"))
        out.append(Check("ergun", name, tol_text, "pass" if n_bad == 0 else "fail",
                         measured=pct(vals.at[i]),
                         detail=f"worst at u/Umf = {sig(sub.at[i, 'u_over_umf'], 3)}; "
                         f"{len(vals)} point(s), {n_bad} outside", anchor="ergun", key=key,
                         scope=" ".join(filter(None, [profile, f"U/Umf {points}"])),
                         value=float(vals.at[i])))
    out.extend(fluidized_checks(data))
    return out


def fluidized_checks(sec: SectionData) -> list[Check]:
    """Δp against the bed weight over the paper-bed runs' fluidized windows, judged on the
    momentum-corrected mean (:func:`dpmval.metrics.ergun.window_verdict`). Start-up
    windows, and windows whose SEM exceeds the tolerance, are shown as ``n/a``: the
    first are not the fluidized state the tolerance is about, the second cannot tell."""
    fl = sec.extra.get("ergun", {}).get("fluidized")
    if fl is None or fl.empty:
        return []
    tol_pct = TOL_BED_WEIGHT_PCT
    name = ("Δp vs bed weight, paper-bed runs' fluidized windows",
            f"|deviation| ≤ {tol_pct:g} %")
    startup = fl["startup"].astype(str).str.lower() == "true"
    f = to_float
    desc = "; ".join(
        f"{run_name(r['case'])} {f(r['u_over_umf']):.3g} Umf "
        f"{f(r['start']):.3g}–{f(r['end']):.3g} s: Δp/W {f(r['dp_over_weight']):.3f} "
        f"± {f(r['sem_over_weight']):.3f}, corrected {f(r['dp_corrected_over_weight']):.3f} "
        + (f"± {f(r.get('corrected_sem_over_weight')):.3f}"
           if is_num(r.get("corrected_sem_over_weight"))
           else f"(SEM undecided: window < {MIN_WINDOW_S:g} s)")
        + (" (start-up)" if st else "") for (_, r), st in zip(fl.iterrows(), startup,
                                                               strict=True))
    steady = fl[~startup]
    if steady.empty:
        return [Check("ergun", *name, "n/a", detail="start-up windows only: " + desc,
                      anchor="ergun")]
    # a fluidized.csv written before the corrected SEM existed has no column: n/a
    verdicts = [window_verdict(f(r["dp_corrected_over_weight"]),
                               f(r.get("corrected_sem_over_weight")), tol_pct / 100)
                for _, r in steady.iterrows()]
    judged = [(v, d) for v, d in verdicts if v != "n/a"]
    worst = max((d for _, d in verdicts), key=abs) * 100
    if not judged:
        return [Check("ergun", *name, "n/a", measured=f"{worst:+.1f} %",
                      detail="no window decided yet (under "
                      f"{MIN_WINDOW_S:g} s, or its corrected-mean SEM above the "
                      "tolerance): " + desc, anchor="ergun")]
    bad = sum(v == "fail" for v, _ in judged)
    return [Check("ergun", *name, "pass" if bad == 0 else "fail",
                  measured=f"{worst:+.1f} %", detail=f"{len(judged)} window(s) judged "
                  f"(momentum-corrected mean), {bad} outside: {desc}", anchor="ergun",
                  key="ergun.fluidized_windows", value=float(worst),
                  scope="; ".join(sorted(run_name(c) for c in steady["case"])))]
