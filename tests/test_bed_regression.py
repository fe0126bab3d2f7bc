"""The quick bed's regression against the reference run: per-time deviations, the round-off
ensemble's noise and the check built on them (no solver: the shipped reference store and
copies of it perturbed by hand)."""

from __future__ import annotations

import csv
import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from dpmval.cli import main
from dpmval.errors import ParameterError
from dpmval.metrics import bed as bm
from dpmval.report import checks
from dpmval.report.load.quick_bed import load_quick_bed
from dpmval.report.load.reference import reference_dir
from dpmval.scenes.bed import regression as br
from dpmval.scenes.bed import state as bed_state


@pytest.fixture()
def ref(tmp_path) -> Path:
    """A copy of the shipped reference state (its store and parameters)."""
    dest = tmp_path / "states" / bed_state.REFERENCE_BED
    shutil.copytree(reference_dir(), dest)
    return dest


def _member(ref: Path, dest: Path, shift: float = 0.0, end: float = 0.1,
            after: float = 0.05, **params) -> Path:
    """A quick-bed-like case: the reference store up to ``end``, ⟨h_p⟩ shifted by
    ``shift`` of its range over 0.1 s after ``after``, the reference's first-0.1 s
    settings with ``params`` over them."""
    case = dest / "case"
    (case / "reduced").mkdir(parents=True)
    shutil.copytree(ref / "postProcessing", case / "postProcessing")
    with open(ref / "reduced" / "series.csv", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    rows = [r for r in rows if float(r["time"]) <= 0.1 + 1e-9]
    h = np.array([float(r["mean_height_m"]) for r in rows])
    span = float(np.ptp(h))
    rows = [r for r in rows if float(r["time"]) <= end + 1e-9]
    for r in rows:
        if float(r["time"]) > after:
            r["mean_height_m"] = repr(float(r["mean_height_m"]) + shift * span)
    with open(case / "reduced" / "series.csv", "w", encoding="utf-8", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    p = bed_state.settings_at(ref, 0.1)
    p.update(params)
    (case / "case.json").write_text(json.dumps({"parameters": p}), encoding="utf-8")
    return case


def test_settings_at_undoes_the_switches_made_later():
    """The reference run switched its gas step at 1.59 s: its first 0.1 s ran at 2e-5 s."""
    ref = reference_dir()
    assert bed_state.case_params(ref)["dt"] == pytest.approx(5e-5)
    assert bed_state.settings_at(ref, 0.1)["dt"] == pytest.approx(2e-5)
    assert bed_state.settings_at(ref, 2.0)["dt"] == pytest.approx(5e-5)


def test_the_reference_deviates_from_itself_by_nothing():
    ref = reference_dir()
    dev = br.deviations(ref, ref, 0.1)
    assert set(dev) == set(br.ALL_QUANTITIES)
    assert len(dev["mean_height_m"][0]) >= 5 and len(dev["pressure_drop"][0]) >= 50
    for _, d in dev.values():
        assert np.all(d == 0.0)


def test_envelope_is_the_spread_reached_by_then_and_the_ratio_floors_it():
    rms = np.array([0.0, 0.0, 1e-5, 3e-3, 1e-3, 5e-3])
    assert bm.spread_envelope(rms).tolist() == [0.0, 0.0, 1e-5, 3e-3, 3e-3, 5e-3]
    assert bm.rms_over_members([np.array([3.0, 0.0]), np.array([4.0, 0.0])]).tolist() == \
        pytest.approx([math.sqrt(12.5), 0.0])
    r = bm.noise_ratio(np.array([2e-6, -9e-3]), np.array([0.0, 3e-3]), 3.0, 1e-6)
    assert r.tolist() == pytest.approx([2 / 3, 1.0])


def test_noise_from_members_and_the_check_it_sets(ref, tmp_path):
    """Two members parted from the reference after 0.05 s: their RMS is the noise, a run
    as far off passes, one five times farther (or one from 0.01 s on) fails, a run with
    another Young's modulus fails whatever its deviation, and a member with other
    dynamics is refused when the noise is measured."""
    a = _member(ref, tmp_path / "a", shift=2e-3, np=1)
    b = _member(ref, tmp_path / "b", shift=-1e-3, decompose="1 2 1")
    assert main(["bed-state", "noise", f"{a}=one rank", f"{b}", "--state", str(ref)]) == 0
    noise = br.read_noise(ref)
    t, n = noise["mean_height_m"]
    assert np.all(n[t <= 0.05] == 0.0)
    assert n[t > 0.05] == pytest.approx(math.sqrt((4e-6 + 1e-6) / 2))
    assert br.noise_members(ref) == ["one rank", "2 rank(s), decompose '1 2 1'"]

    def verdict(case: Path) -> checks.Check:
        results = case.parent / "results"
        (results / "bed" / "u2umf").mkdir(parents=True)
        (results / "bed" / "u2umf" / "case").symlink_to(case)
        q = load_quick_bed(results, ref_root=ref.parent)
        return checks.quick_bed_checks(q)[0]

    assert verdict(_member(ref, tmp_path / "c", shift=-3e-3)).status == "pass"
    far = verdict(_member(ref, tmp_path / "d", shift=-1.2e-2))
    assert far.status == "fail" and "mean_height_m" in far.detail
    other = verdict(_member(ref, tmp_path / "e", youngs_modulus=3e7))
    assert other.status == "fail" and "youngs_modulus" in other.detail
    with pytest.raises(ParameterError, match="youngs_modulus"):
        br.measure_noise([_member(ref, tmp_path / "f", youngs_modulus=3e7)], ref, 0.1)


def _quick_verdict(case: Path, ref: Path) -> checks.Check:
    results = case.parent / "results"
    (results / "bed" / "u2umf").mkdir(parents=True)
    (results / "bed" / "u2umf" / "case").symlink_to(case)
    return checks.quick_bed_checks(load_quick_bed(results, ref_root=ref.parent))[0]


def test_a_quick_bed_shorter_than_the_noise_is_judged_in_the_noise_units(ref, tmp_path):
    """The quick bed's 0.04 s against the shipped noise, measured over 0.1 s: its ⟨h_p⟩
    deviation is relative to the range over the 0.1 s (the noise's units), not over its own
    0.04 s (3.9x smaller: the plug has barely lifted), so a run 3e-5 of that range off at
    0.04 s (0.41 of 3 x the noise there) passes and one 1.2e-4 off fails; only the times
    it has are judged."""
    near = _member(ref, tmp_path / "near", shift=3e-5, end=0.04, after=0.035)
    q = _quick_verdict(near, ref)
    assert q.status == "pass", q.measured
    assert "mean_height_m 0.41 of the bound at 0.04 s" in q.measured
    assert "up to 0.04 s" in q.detail
    far = _member(ref, tmp_path / "far", shift=1.2e-4, end=0.04, after=0.035)
    assert _quick_verdict(far, ref).status == "fail"


def test_a_noise_of_the_old_layout_reads_as_none(ref):
    (ref / bed_state.NOISE_FILE).write_text("quantity,noise,measured_by\nE_tot_J,0.1,x\n",
                                            encoding="utf-8")
    assert br.read_noise(ref) == {}


def test_the_shipped_noise_has_every_kind_of_member_over_the_whole_window():
    """The noise kept with the reference run: at least three members (the layouts the
    check judges: 2 ranks across the width, and 1 rank), every quantity on every
    shared time up to 0.1 s, a bound that never shrinks, and a spread that is zero nowhere
    after the first snapshot for Δp's 1 ms means (the 1-rank member departs at once)."""
    ref = reference_dir()
    members = br.noise_members(ref)
    assert len(members) >= 3
    assert any("1 rank" in m for m in members) and any("width" in m for m in members)
    noise = br.read_noise(ref)
    assert set(noise) == set(br.ALL_QUANTITIES)
    for q, (t, n) in noise.items():
        assert t.max() == pytest.approx(0.1) and np.all(np.diff(n) >= 0), q
    t, n = noise["pressure_drop"]
    assert len(t) >= 100 and np.all(n[t > 0.005] > 0)
