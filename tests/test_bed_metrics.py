"""Bed metrics (paper Sect. 4.2) on synthetic data with known answers; no solver."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest

from dpmval.metrics import bed as bm
from dpmval.scenes import get_scene
from dpmval.scenes.bed.reduce import grid_of
from dpmval.scenes.bed.scene import check_packing, initial_positions

GRID = bm.Grid(lo=(-0.0075, -0.075, 0.0), hi=(0.0075, 0.075, 0.45), cells=(2, 30, 90))


def test_sine_modulated_height_gives_its_frequency_and_rms():
    t = np.arange(0, 5, 0.01) + 10.0  # 5 s window sampled every 0.01 s, as the paper
    for f, amp in ((2.1, 0.0084), (2.6, 0.0044), (1.4, 0.02)):
        h = 0.116 + amp * np.sin(2 * np.pi * f * t + 0.3)
        stats = bm.height_statistics(t, h, 10.0)
        assert stats["mean_bed_height_m"] == pytest.approx(0.116, abs=0.04 * amp)  # 10.5 periods
        assert stats["rms_bed_height_m"] == pytest.approx(amp / math.sqrt(2), rel=0.03)
        assert stats["expansion_frequency_Hz"] == pytest.approx(f, abs=0.02)


def test_frequency_picks_the_dominant_of_two_tones_and_ignores_drift():
    t = np.arange(0, 5, 0.01)
    h = 0.1 + 0.01 * np.sin(2 * np.pi * 2.4 * t) + 0.003 * np.sin(2 * np.pi * 7 * t)
    assert bm.dominant_frequency(t, h) == pytest.approx(2.4, abs=0.02)
    assert math.isnan(bm.dominant_frequency(t, np.full_like(t, 0.1)))
    assert math.isnan(bm.dominant_frequency(t[:3], h[:3]))


def test_dominant_frequency_of_a_trend_is_nan_never_negative():
    """0.5 s of a collapsing bed (the long run's 0.5-1.0 s window) has no resolvable
    period: the estimate must say so, not fit a parabola through the lobe's edge."""
    t = np.arange(0.5, 1.0 + 1e-9, 0.01)
    collapse = 0.16 - 0.08 * (t - 0.5) + 0.01 * (t - 0.5) ** 2
    assert math.isnan(bm.dominant_frequency(t, collapse))
    for f in (4.5, 6.0, 10.0):  # above the main lobe (2 / T = 4 Hz): still found
        est = bm.dominant_frequency(t, 0.12 + 0.01 * np.sin(2 * np.pi * f * t))
        assert est == pytest.approx(f, rel=0.03)


def test_window_selects_the_last_seconds():
    t = np.arange(0, 20.001, 0.01)
    h = np.where(t < 15, 0.2, 0.1)
    assert bm.time_average(t, h, 15.0) == pytest.approx(0.1)


def _cloud(n: int = 2000, seed: int = 1) -> np.ndarray:
    rng = np.random.default_rng(seed)
    lo, hi = np.array(GRID.lo), np.array(GRID.hi)
    return lo + rng.random((n, 3)) * (hi - lo) * np.array([1, 1, 0.4])


def test_uniform_velocity_cloud_has_zero_granular_energy():
    xyz = _cloud()
    v = np.tile([0.1, -0.2, 0.5], (len(xyz), 1))
    m = 2.0e-5
    e = bm.energies(xyz, v, np.zeros_like(v), m, 1e-11, 9.81, GRID)
    assert e["E_gran"] == pytest.approx(0.0, abs=1e-15)
    assert e["E_conv"] == pytest.approx(e["E_kin"], rel=1e-12)
    assert e["E_kin"] == pytest.approx(0.5 * m * len(xyz) * 0.30, rel=1e-12)


def test_random_velocities_split_into_convective_and_granular():
    xyz = _cloud(5000)
    rng = np.random.default_rng(2)
    v = rng.normal(0, 0.3, xyz.shape)
    m = np.full(len(xyz), 2.0e-5)
    e = bm.energies(xyz, v, np.zeros_like(v), m, 1e-11, 9.81, GRID)
    assert e["E_conv"] + e["E_gran"] == pytest.approx(e["E_kin"], rel=1e-12)
    assert e["E_gran"] > e["E_conv"] > 0  # few particles per cell, mostly random motion
    # Eq. 37 with Eq. 39 written out cell by cell
    cell = GRID.index(xyz)
    total = 0.0
    for k in np.unique(cell):
        vk = v[cell == k]
        theta = np.sum((vk - vk.mean(0)) ** 2) / len(vk) / 3
        total += len(vk) * 1.5 * 2.0e-5 * theta
    assert e["E_gran"] == pytest.approx(total, rel=1e-10)


def test_potential_energy_of_the_paper_lattice_is_measured_from_the_floor():
    scene = get_scene("bed")
    params = scene.resolve({})
    xyz = initial_positions(params)
    check_packing(xyz, params)
    assert len(xyz) == 24750
    assert xyz[:, 2].max() + params["particle_diameter"] / 2 == pytest.approx(0.150, abs=1e-4)
    solid = len(xyz) * math.pi / 6 * 0.0025 ** 3 / (0.15 * 0.015 * 0.15)
    assert solid == pytest.approx(0.6, abs=0.001)
    m = float(bm.sphere_mass(0.0025, 2526.0))
    e = bm.energies(xyz, np.zeros_like(xyz), np.zeros_like(xyz), m, 0.0, 9.81,
                    grid_of(params))
    assert e["E_pot"] == pytest.approx(m * 9.81 * xyz[:, 2].sum(), rel=1e-12)
    # a uniformly filled 150 mm bed: mean height ~75 mm, E_pot ~ 0.511 * 9.81 * 0.075
    assert len(xyz) * m == pytest.approx(0.5115, abs=0.001)
    assert e["E_pot"] == pytest.approx(0.5115 * 9.81 * 0.075, rel=0.01)
    assert e["E_tot"] == e["E_pot"]


def test_rotational_energy_and_percentages():
    xyz = _cloud(10)
    omega = np.tile([0.0, 0.0, 100.0], (10, 1))
    e = bm.energies(xyz, np.zeros_like(xyz), omega, 2e-5, 1.25e-11, 9.81, GRID)
    assert e["E_rot"] == pytest.approx(10 * 0.5 * 1.25e-11 * 1e4)
    pct = bm.energy_percentages({"E_tot": 2.0, "E_pot": 1.8, "E_gran": 0.05,
                                 "E_conv": 0.14, "E_rot": 0.01})
    assert pct == pytest.approx({"E_pot_pct": 90.0, "E_gran_pct": 2.5, "E_conv_pct": 7.0,
                                 "E_rot_pct": 0.5})


def test_maps_from_cell_sums():
    # one particle at the centre of every cell of a 2 x 3 x 4 grid, moving up at 1 m/s
    grid = bm.Grid(lo=(0, 0, 0), hi=(0.02, 0.03, 0.04), cells=(2, 3, 4))
    c = (np.stack(np.meshgrid(*(np.arange(n) + 0.5 for n in grid.cells), indexing="ij"),
                  -1).reshape(-1, 3)) * 0.01
    v = np.tile([0, 0, 1.0], (len(c), 1))
    sums = bm.cell_sums(c, v, 0.005, grid)
    assert np.all(sums["count"] == 1)
    frac = bm.solid_fraction_plane(sums["volume"], grid)
    assert frac.shape == (4, 3)
    np.testing.assert_allclose(frac, math.pi / 6 * 0.005 ** 3 / 1e-6)
    vel = bm.velocity_plane(sums["velocity"], sums["count"], grid)
    np.testing.assert_allclose(vel[..., 2], 1.0)
    # outside the box: not binned
    assert bm.Grid.index(grid, np.array([[0.05, 0, 0]]))[0] == -1


def test_pressure_drop_and_mass_balance():
    np.testing.assert_allclose(bm.pressure_drop([2000.0], [100.0], 1.2), [2280.0])
    mb = bm.mass_balance(100, np.array([100, 100, 99]), np.array([1.0, 1.0, 0.99]), 1.0)
    assert mb == {"particles_lost": 1, "max_particles_lost": 1,
                  "mass_error_rel": pytest.approx(-0.01)}


def test_another_bed_renders_without_code_changes(tmp_path):
    scene = get_scene("bed")
    params = scene.resolve({"width": 0.08, "depth": 0.01, "height": 0.3, "cells_width": 16,
                            "cells_depth": 2, "cells_height": 60, "n_particles": 3000,
                            "particle_diameter": 0.002, "bed_height": 0.08,
                            "inlet_velocity": 1.1, "np": 2})
    case = scene.render(params, tmp_path / "other")
    text = (case / "0" / "U.air").read_text(encoding="utf-8")
    assert "(0 0 1.1)" in text
    xyz = initial_positions(params)
    check_packing(xyz, params)
    assert xyz[:, 2].max() + 0.001 == pytest.approx(0.08, abs=1e-4)


def test_a_too_short_bed_is_refused():
    from dpmval.errors import ParameterError

    with pytest.raises(ParameterError, match="bed_height"):
        get_scene("bed").resolve({"bed_height": 0.08})


def test_summary_puts_the_paper_values_beside_a_paper_bed_run(tmp_path):
    from dpmval.commands.bed import _velocities
    from dpmval.scenes.bed.outputs import paper_setup, write_run_outputs, write_summary

    assert _velocities(["1.25,1.5", "2"]) == [1.25, 1.5, 2.0]
    scene = get_scene("bed")
    params = scene.resolve({"u_over_umf": 1.5})
    assert paper_setup(params) == "exact"
    assert paper_setup(scene.resolve({"u_over_umf": 1.5}, profile="quick")) == \
        "material-differs"
    assert paper_setup(scene.resolve({"u_over_umf": 1.7})) == "no"
    assert paper_setup(scene.resolve({"width": 0.2, "cells_width": 40, "u_over_umf": 1.5})) == "no"
    t = np.arange(0, 1, 0.01)
    result = {"parameters": params, "np": 2, "wall_s": 50.0, "simulated_s": 1.0,
              "mean_bed_height_m": 0.09, "E_tot_J": 0.5, "particles_lost": 0,
              "window_start_s": 0.0, "window_end_s": 1.0,
              "arrays": {"series_time": t, "series_mean_height_m": 0.09 + 0 * t}}
    row = write_run_outputs(result, tmp_path / "u1.5umf", label="u1.5umf", profile="paper")
    assert row["paper_DPMFoam_mean_bed_height_m"] == 0.094
    assert row["paper_Experiment_expansion_frequency_Hz"] == 1.6
    assert row["paper_DPMFoam_E_pot_pct"] == 96.3
    assert row["wall_s_per_simulated_s"] == 50.0
    path = write_summary([row], tmp_path / "bed_summary.csv")
    header = path.read_text(encoding="utf-8").splitlines()[0].split(",")
    assert header[:13] == ["u_over_umf", "mean_bed_height_m", "rms_bed_height_m",
                           "expansion_frequency_Hz", "E_tot_J", "E_pot_pct", "E_gran_pct",
                           "E_conv_pct", "E_rot_pct", "wall_s", "simulated_s",
                           "n_particles", "np"]
    assert (tmp_path / "u1.5umf" / "series.csv").is_file()
    # another velocity later adds a row; the same label replaces its row
    write_summary([{**row, "label": "u2umf", "u_over_umf": 2.0}], path)
    write_summary([{**row, "mean_bed_height_m": 0.1}], path)
    with open(path, encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    assert [(r["label"], r["mean_bed_height_m"]) for r in rows] == [("u1.5umf", "0.1"),
                                                                     ("u2umf", "0.09")]


def test_segments_end_on_write_times_and_restore_the_end_time(tmp_path):
    from dpmval.scenes.bed.scene import segment_end, set_end_time

    scene = get_scene("bed")
    params = scene.resolve({"end_time": 20.0, "write_interval": 0.01}, profile="paper")
    assert segment_end(params, 0.0) == pytest.approx(0.5)
    assert segment_end(params, 0.37) == pytest.approx(0.87)
    assert segment_end(params, 19.8) == 20.0
    case = scene.render(params, tmp_path / "c")
    before = (case / "system" / "controlDict").read_text(encoding="utf-8")
    set_end_time(case, 0.5)
    assert "endTime         0.5;" in (case / "system" / "controlDict").read_text(encoding="utf-8")
    set_end_time(case, 20.0)
    assert (case / "system" / "controlDict").read_text(encoding="utf-8") == before


def test_settled_packing_calls_refdem_once_and_caches(monkeypatch):
    import dpmval.refdem.packing_store as refpack
    from dpmval.scenes.bed.scene import settled_packing

    params = get_scene("bed").resolve({"n_particles": 500, "bed_height": 0.01,
                                       "packing": "dense"})
    calls = []

    def settle_packing(n, d, rho, box_min, box_max, g=9.81, log=None, **_):
        calls.append((n, d, g))
        return np.column_stack([np.zeros(n), np.zeros(n), np.arange(n) * d + d / 2])

    monkeypatch.setattr(refpack, "settle_packing", settle_packing)
    first = settled_packing({**params, "packing": "settled"})
    again = settled_packing({**params, "packing": "settled"})
    assert calls == [(500, 0.0025, 9.81)]
    np.testing.assert_array_equal(first, again)
    settled_packing({**params, "packing": "settled", "n_particles": 501})
    assert calls[-1] == (501, 0.0025, 9.81)  # other inputs, another entry


def test_pressure_files_are_stitched_across_restarts(tmp_path):
    import os

    from dpmval.scenes.bed.reduce import read_pressure

    def dat(path, times, value, mtime):
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text("# Time  areaAverage(p)\n" + "".join(f"{t:g}\t{value}\n"
                                                             for t in times), encoding="utf-8")
        os.utime(path, (mtime, mtime))

    for name, v in (("pressureDrop", 100.0), ("pressureTop", 0.0)):
        root = tmp_path / "postProcessing" / name
        dat(root / "0" / "surfaceFieldValue.dat", [1, 2, 3, 4, 5], v, 1000)
        dat(root / "3" / "surfaceFieldValue.dat", [4, 5, 6, 7], v + 1, 2000)  # cut at 7
        dat(root / "3" / "surfaceFieldValue_3.dat", [4, 5, 6, 7, 8, 9], v + 2, 3000)
    p = read_pressure(tmp_path)
    np.testing.assert_array_equal(p["time"], [1, 2, 3, 4, 5, 6, 7, 8, 9])
    np.testing.assert_array_equal(p["p_bottom"], [100, 100, 100, 102, 102, 102, 102, 102,
                                                  102])


def test_decomposition_across_the_width_or_as_given():
    from dpmval.errors import ParameterError
    from dpmval.scenes.bed.scene import decomposition

    scene = get_scene("bed")
    assert decomposition(scene.resolve({"np": 16})) == (1, 16, 1)
    assert decomposition(scene.resolve({"np": 60, "decompose": "1 30 2"})) == (1, 30, 2)
    for bad in ({"np": 60}, {"np": 4, "decompose": "1 3 1"},
                {"np": 4, "decompose": "4 1 1"}):
        with pytest.raises(ParameterError):
            scene.resolve(bad)
