"""The foundation on the real DPMFoam: the tutorial-sized bed, serial and on 2 MPI ranks,
read back; a broken case; a timeout; the result cache."""

from __future__ import annotations

import os
import subprocess
import time

import numpy as np
import pytest

from dpmval.cli import main
from dpmval.errors import SolverError, SolverTimeout
from dpmval.execution import execute
from dpmval.foam.readers import read_case_cloud
from dpmval.foam.runner import run_app, run_solver
from dpmval.scenes import get_scene
from dpmval.scenes.bed.scene import read_positions_text

pytestmark = pytest.mark.solver

FEW_STEPS = {"end_time": 6e-5, "write_interval": 6e-5}  # three 2e-5 s steps


def _sorted_rows(a: np.ndarray) -> np.ndarray:
    key = np.round(a / 1e-6).astype(np.int64)
    return a[np.lexsort(key.T[::-1])]


@pytest.mark.parametrize("np_ranks", [1, 2])
def test_tutorial_bed_runs_and_reads_back(tmp_path, foam, np_ranks):
    scene = get_scene("bed")
    params = scene.resolve({**FEW_STEPS, "np": np_ranks})
    case = scene.render(params, tmp_path / f"bed-np{np_ranks}")
    assert (case / "Allrun").stat().st_mode & 0o111
    run_app(case, "blockMesh", progress=False)
    result = run_solver(case, "DPMFoam", np=np_ranks, progress=False)
    assert result.last_time == pytest.approx(6e-5)
    assert (case / "log.DPMFoam").is_file()
    if np_ranks == 2:
        assert (case / "processor1").is_dir()
    cloud = read_case_cloud(case)
    assert len(cloud["xyz"]) == 24750 and cloud["U"].shape == (24750, 3)
    np.testing.assert_allclose(cloud["d"], 0.0025)
    given = read_positions_text(case / "constant" / "kinematicCloudPositions")
    # three steps of free fall move a particle by ~g t^2/2 = 2e-8 m: same set of points
    np.testing.assert_allclose(_sorted_rows(cloud["xyz"]), _sorted_rows(given), atol=1e-6)


def test_broken_dictionary_raises_with_log_excerpt(tmp_path, foam):
    scene = get_scene("bed")
    case = scene.render(scene.resolve(FEW_STEPS), tmp_path / "broken")
    run_app(case, "blockMesh", progress=False)
    props = case / "constant" / "kinematicCloudProperties"
    text = props.read_text(encoding="utf-8")
    props.write_text(text.replace("pairSpringSliderDashpot;", "noSuchModel;"), encoding="utf-8")
    with pytest.raises(SolverError) as err:
        run_app(case, "DPMFoam", progress=False)
    assert "FOAM FATAL" in err.value.log_excerpt
    assert "noSuchModel" in err.value.log_excerpt
    assert (case / "log.DPMFoam").is_file()


def _processes_in(case) -> list[str]:
    out = subprocess.run(["ps", "-eo", "pid,args"], capture_output=True, text=True).stdout
    return [line for line in out.splitlines() if str(case) in line and "ps -eo" not in line]


@pytest.mark.parametrize("np_ranks", [1, 2])
def test_timeout_kills_the_whole_process_group(tmp_path, foam, np_ranks):
    scene = get_scene("bed")
    case = scene.render(scene.resolve({"end_time": 10.0, "np": np_ranks}),
                        tmp_path / f"slow-np{np_ranks}")
    run_app(case, "blockMesh", progress=False)
    t0 = time.monotonic()
    with pytest.raises(SolverTimeout):
        run_solver(case, "DPMFoam", np=np_ranks, timeout=4, progress=False)
    assert time.monotonic() - t0 < 30
    time.sleep(0.5)
    assert _processes_in(case) == []


def test_cache_hit_when_unchanged_and_miss_after_a_change(tmp_path, foam, cache):
    scene = get_scene("bed")
    params = scene.resolve(FEW_STEPS)
    first = execute(scene, params, tmp_path / "c", cache=cache, progress=False)
    assert first["cached"] is False and first["n_particles_end"] == 24750
    t0 = time.monotonic()
    second = execute(scene, params, tmp_path / "c", cache=cache, progress=False)
    assert second["cached"] is True and second["key"] == first["key"]
    assert time.monotonic() - t0 < first["wall_s"]
    np.testing.assert_array_equal(second["arrays"]["mean_height"],
                                  first["arrays"]["mean_height"])
    changed = scene.resolve({**FEW_STEPS, "friction": 0.2})
    third = execute(scene, changed, tmp_path / "c", cache=cache, progress=False)
    assert third["cached"] is False and third["key"] != first["key"]


def test_failed_run_leaves_no_cache_entry(tmp_path, foam, cache, monkeypatch):
    scene = get_scene("bed")
    params = scene.resolve(FEW_STEPS)
    real_render = scene.render

    def render_broken(p, case_dir):
        case = real_render(p, case_dir)
        g = case / "constant" / "g"
        g.write_text(g.read_text(encoding="utf-8").replace("value", "valu"), encoding="utf-8")
        return case

    monkeypatch.setattr(scene, "render", render_broken)
    with pytest.raises(SolverError):
        execute(scene, params, tmp_path / "f", cache=cache, progress=False)
    assert not cache.root.exists() or not any(cache.root.rglob("result.json"))


def test_cli_doctor_and_render_only(tmp_path, capsys, foam):
    assert main(["doctor"]) == 0
    assert "v1912" in capsys.readouterr().out
    assert main(["run", "bed", "--profile", "smoke", "--render-only",
                 "--out", str(tmp_path)]) == 0
    case = tmp_path / "bed-smoke"
    assert (case / "case.json").is_file() and (case / "system" / "decomposeParDict").is_file()
    decompose = (case / "system" / "decomposeParDict").read_text(encoding="utf-8")
    assert "numberOfSubdomains 2;" in decompose


def test_allrun_runs_the_rendered_case_by_hand(tmp_path, foam):
    scene = get_scene("bed")
    case = scene.render(scene.resolve({"end_time": 2e-5, "write_interval": 2e-5}),
                        tmp_path / "byhand")
    env = dict(os.environ, WM_PROJECT_DIR=str(foam.project_dir))
    subprocess.run([str(case / "Allrun")], check=True, env=env, timeout=300)
    assert len(read_case_cloud(case)["xyz"]) == 24750


def test_restart_continues_from_the_latest_time(tmp_path, foam):
    scene = get_scene("bed")
    params = scene.resolve({"end_time": 4e-5, "write_interval": 2e-5})
    case = scene.render(params, tmp_path / "restart")
    run_app(case, "blockMesh", progress=False)
    run_solver(case, "DPMFoam", progress=False)
    control = case / "system" / "controlDict"
    control.write_text(control.read_text(encoding="utf-8").replace("endTime         4e-05;",
                                                   "endTime         8e-05;"), encoding="utf-8")
    result = run_solver(case, "DPMFoam", progress=False, resume=True)
    log_text = (case / "log.DPMFoam").read_text(encoding="utf-8")
    assert "Create mesh for time = 4e-05" in log_text
    assert log_text.count("\nTime = ") == 2 and result.last_time == pytest.approx(8e-5)


def test_restart_of_a_decomposed_case_keeps_processor_folders(tmp_path, foam):
    scene = get_scene("bed")
    params = scene.resolve({"end_time": 4e-5, "write_interval": 2e-5, "np": 2})
    case = scene.render(params, tmp_path / "restart-mpi")
    run_app(case, "blockMesh", progress=False)
    run_solver(case, "DPMFoam", np=2, progress=False)
    control = case / "system" / "controlDict"
    control.write_text(control.read_text(encoding="utf-8").replace("endTime         4e-05;",
                                                   "endTime         6e-05;"), encoding="utf-8")
    result = run_solver(case, "DPMFoam", np=2, progress=False, resume=True)
    assert result.last_time == pytest.approx(6e-5)
    assert (case / "processor0" / "2e-05").is_dir()  # not wiped by a fresh decomposePar
    assert len(read_case_cloud(case, 6e-5)["xyz"]) == 24750
