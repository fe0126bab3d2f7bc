"""The bed scene on the real DPMFoam: smoke profile end to end, resume, raw-output pruning."""

from __future__ import annotations

import csv
import gzip
import json
import math

import numpy as np
import pytest

from dpmval.cli import main
from dpmval.scenes.bed.reduce import read_series

pytestmark = pytest.mark.solver

# a small bed (200 particles) that runs in seconds: for the mechanics, not the physics
SMALL = ["--set", "width=0.03", "--set", "depth=0.005", "--set", "height=0.1",
         "--set", "cells_width=6", "--set", "cells_depth=1", "--set", "cells_height=20",
         "--set", "n_particles=200", "--set", "bed_height=0.05", "--set", "dt=5e-5",
         "--set", "write_interval=0.001", "--set", "particle_store_interval=0.002",
         "--set", "youngs_modulus=1e7", "--set", "wall_youngs_modulus=1e7",
         "--np", "1", "--no-progress"]


def _summary(path) -> list[dict[str, str]]:
    with open(path, encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


def _raw_times(case) -> list[str]:
    root = case / "processor0" if (case / "processor0").is_dir() else case
    names = []
    for p in root.iterdir():
        try:
            if float(p.name) > 0:
                names.append(p.name)
        except ValueError:
            pass
    return names


def test_resume_continues_from_the_last_reduced_time(tmp_path):
    out = tmp_path / "small"
    assert main(["bed", "--profile", "smoke", "--out", str(out), *SMALL,
                 "--set", "end_time=0.004", "--set", "segment_time=0.002"]) == 0
    case = out / "u2umf" / "case"
    assert _raw_times(case) == ["0.004"]  # everything else reduced and deleted
    first = read_series(case)
    np.testing.assert_allclose(first["time"], [0.001, 0.002, 0.003, 0.004])
    # the same call again: a cache hit that leaves the finished case as it is
    assert main(["bed", "--profile", "smoke", "--out", str(out), *SMALL,
                 "--set", "end_time=0.004", "--set", "segment_time=0.002"]) == 0
    assert json.loads((out / "u2umf" / "result.json").read_text(encoding="utf-8"))["cached"] is True
    assert _raw_times(case) == ["0.004"] and len(read_series(case)["time"]) == 4
    assert main(["bed", "--profile", "smoke", "--out", str(out), *SMALL,
                 "--set", "end_time=0.007", "--set", "segment_time=0.002", "--resume"]) == 0
    # segments 0-2-4 ms, then resumed 4-6-7 ms; finished segments' logs are gzipped
    logs = sorted((case / "reduced" / "logs").glob("*.gz"))
    assert len(logs) == 3
    resumed = gzip.decompress(logs[2].read_bytes()).decode()
    assert "Time = 0.00405" in resumed and "Time = 0.001\n" not in resumed
    log = (case / "log.DPMFoam").read_text(encoding="utf-8")
    assert "Time = 0.00605" in log and "Time = 0.007" in log
    assert "endTime         0.007;" in (case / "system" / "controlDict").read_text(encoding="utf-8")
    series = read_series(case)
    np.testing.assert_allclose(series["time"], np.arange(1, 8) * 0.001)
    np.testing.assert_array_equal(series["mean_height_m"][:4], first["mean_height_m"])
    assert _raw_times(case) == ["0.007"]
    p = np.genfromtxt(out / "u2umf" / "pressure.csv", delimiter=",", names=True)
    assert np.all(np.diff(p["time"]) > 0) and p["time"][-1] == pytest.approx(0.007)
    snaps = sorted(x.name for x in (case / "reduced" / "snap").glob("*.npz"))
    assert len(snaps) == 7
    with np.load(case / "reduced" / "snap" / "0.002.npz") as z:
        assert z["xyz"].dtype == np.float32 and z["xyz"].shape == (200, 3)
    with np.load(case / "reduced" / "snap" / "0.003.npz") as z:
        assert "xyz" not in z.files  # particles only every particle_store_interval
    # --collect-only rewrites the outputs from the reduced store without running
    (out / "bed_summary.csv").unlink()
    assert main(["bed", "--profile", "smoke", "--out", str(out), *SMALL,
                 "--set", "end_time=0.007", "--set", "segment_time=0.002",
                 "--collect-only"]) == 0
    row = _summary(out / "bed_summary.csv")[0]
    assert float(row["simulated_s"]) == pytest.approx(0.007) and row["paper_setup"] == "no"
    assert float(row["wall_s"]) > 0


def test_smoke_profile_end_to_end(tmp_path):
    out = tmp_path / "smoke"
    assert main(["bed", "--profile", "smoke", "--out", str(out), "--no-progress"]) == 0
    rows = _summary(out / "bed_summary.csv")
    assert len(rows) == 1
    row = rows[0]
    assert row["paper_setup"] == "exact" and float(row["u_over_umf"]) == 2.0
    assert float(row["paper_DPMFoam_mean_bed_height_m"]) == 0.116
    for col in ("mean_bed_height_m", "rms_bed_height_m", "E_tot_J",
                "E_pot_pct", "E_gran_pct", "E_conv_pct", "E_rot_pct", "wall_s",
                "simulated_s", "pressure_drop_mean_Pa"):
        assert math.isfinite(float(row[col])), col
    # 5 samples over 0.01 s resolve nothing below 2 / T = 200 Hz: no frequency, not a guess
    assert math.isnan(float(row["expansion_frequency_Hz"]))
    assert int(row["particles_lost"]) == 0 and int(row["n_particles"]) == 24750
    assert abs(float(row["mass_error_rel"])) < 1e-9
    assert float(row["simulated_s"]) == pytest.approx(0.01)
    assert 0.07 < float(row["mean_bed_height_m"]) < 0.08  # the bed barely moved in 0.01 s
    assert float(row["E_pot_pct"]) > 95
    run = out / "u2umf"
    for name in ("series.csv", "pressure.csv", "maps.npz", "result.json", "bed_height.png",
                 "energies.png", "solid_fraction_snapshots.png", "solid_fraction_mean.png",
                 "particle_velocity_mean.png", "pressure_drop.png"):
        assert (run / name).is_file(), name
    series = np.genfromtxt(run / "series.csv", delimiter=",", names=True)
    assert len(series) == 5 and np.all(series["n_particles"] == 24750)
    assert _raw_times(run / "case") == ["0.01"]
    result = json.loads((run / "result.json").read_text(encoding="utf-8"))
    # a second call is a cache hit and rewrites the same summary
    assert main(["bed", "--profile", "smoke", "--out", str(out), "--no-progress"]) == 0
    again = _summary(out / "bed_summary.csv")[0]
    assert again["mean_bed_height_m"] == row["mean_bed_height_m"]
    assert json.loads((run / "result.json").read_text(encoding="utf-8"))["cached"] is True
    assert result["cached"] is False
    assert _raw_times(run / "case") == ["0.01"]  # the hit left the finished case alone


def test_two_ranks_with_field_average_conserve_the_solid_volume(tmp_path):
    out = tmp_path / "fa"
    args = [a if a != "1" else "2" for a in SMALL]  # --np 2
    assert main(["bed", "--profile", "smoke", "--out", str(out), *args,
                 "--set", "end_time=0.003", "--set", "field_average=true",
                 "--set", "average_start=0"]) == 0
    with np.load(out / "u2umf" / "maps.npz") as z:
        solver, particles = z["solid_fraction_mean_solver"], z["solid_fraction_mean"]
        gas = z["gas_velocity_mean_solver"]
    assert gas.shape == (20, 6, 3) and np.all(np.isfinite(gas))
    assert gas[:, :, 2].mean() > 0  # the gas goes up
    assert solver.shape == particles.shape == (20, 6)
    # depth-averaged maps: sum * (column volume) is the particle volume, both ways
    column = 0.005 * 0.03 / 6 * 0.1 / 20
    vp = 200 * math.pi / 6 * 0.0025 ** 3
    assert particles.sum() * column == pytest.approx(vp, rel=1e-6)
    assert solver.sum() * column == pytest.approx(vp, rel=1e-3)
    case = out / "u2umf" / "case"
    assert sorted(p.name for p in case.glob("processor*")) == ["processor0", "processor1"]
    assert _raw_times(case) == ["0.003"]


def test_a_run_stops_once_its_stationary_window_holds_stop_window_s(tmp_path):
    """``stop_window_s``: the run ends at the first segment's end at which its window by
    the one rule is stationary and that long, says so in its result, and a resumed run
    asking for more goes on from there (the stop then forgotten). A fixed bed, whose
    ⟨h_p⟩ cannot move: stationary as soon as MSER-5 has its 40 samples (0.04 s)."""
    from dpmval.scenes.bed.collect import read_stopped, run_window

    out = tmp_path / "fixed"
    args = ["bed", "--profile", "smoke", "--out", str(out), *SMALL, "--set", "fixed_bed=true",
            "--set", "end_time=0.2", "--set", "segment_time=0.01"]
    assert main([*args, "--set", "stop_window_s=0.03"]) == 0
    case = out / "u2umf" / "case"
    series = read_series(case)
    assert series["time"][-1] == pytest.approx(0.04)  # not 0.2: the first segment end that fits
    rule = run_window(case)
    assert rule.verdict == "stationary" and rule.length >= 0.03 and rule.n >= 40
    stopped = read_stopped(case)
    assert stopped["at_s"] == pytest.approx(0.04) and "holds 0.04 s" in stopped["reason"]
    result = json.loads((out / "u2umf" / "result.json").read_text(encoding="utf-8"))
    assert result["simulated_s"] == pytest.approx(0.04)
    assert result["stopped_early"].startswith("its stationary window 0.00–0.04 s")
    from dpmval.live.state import live_state

    live = live_state(case).data  # the live page: finished, and why
    assert live["status"] == "finished" and live["status_reason"].startswith("stopped at t")
    assert live["expected_end_s"] == pytest.approx(0.04) and live["eta_s"] == 0.0
    # resumed asking for a longer window: it goes on, to the next segment end that fits
    assert main([*args, "--set", "stop_window_s=0.055", "--resume"]) == 0
    assert read_series(case)["time"][-1] == pytest.approx(0.06)
    assert read_stopped(case)["stop_window_s"] == 0.055
    # and without a stop it runs to end_time... asked shorter here: 0.07 s
    assert main([*args[:-4], "--set", "end_time=0.07", "--set", "segment_time=0.01",
                 "--resume"]) == 0
    assert read_series(case)["time"][-1] == pytest.approx(0.07) and read_stopped(case) is None
