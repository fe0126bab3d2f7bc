"""Bad parameters are rejected before anything is written or run, naming what is allowed."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from dpmval.cli import main
from dpmval.errors import ParameterError
from dpmval.scenes import get_scene
from dpmval.scenes.bed import restore
from dpmval.scenes.bed import state as bed_state


@pytest.mark.parametrize(
    ("scene", "name", "value", "needle"),
    [
        ("bed", "dt", "0", "> 0"),
        ("bed", "dt", "-1e-5", "> 0"),
        ("bed", "youngs_modulus", "0", "> 0"),
        ("bed", "poisson_ratio", "0.5", "< 0.5"),
        ("bed", "poisson_ratio", "-1", "> -1"),
        ("bed", "interpolation", "linear", "one of 'cellPoint', 'cell'"),
        ("bed", "n_particles", "2.5", "an integer"),
        ("collision", "dt", "0", "> 0"),
        ("collision", "youngs_modulus", "-5", "> 0"),
        ("collision", "poisson_ratio", "0.7", "< 0.5"),
        ("collision", "u1", "(1 0)", "3 finite numbers"),
        ("collision", "target", "cylinder", "one of 'particle', 'wall'"),
    ],
)
def test_out_of_range_values_name_parameter_value_and_range(scene, name, value, needle):
    with pytest.raises(ParameterError) as err:
        get_scene(scene).resolve({name: value})
    message = str(err.value)
    assert f"'{name}'" in message and repr(value) in message and needle in message


def test_unknown_parameter_suggests_the_close_name():
    with pytest.raises(ParameterError) as err:
        get_scene("bed").resolve({"youngs_modulos": "1e7"})
    assert "youngs_modulos" in str(err.value)
    assert "did you mean youngs_modulus" in str(err.value)


def _positions_file(tmp_path, pts):
    path = tmp_path / "pos.txt"
    np.savetxt(path, pts)
    return path


def test_particle_outside_the_domain(tmp_path):
    path = _positions_file(tmp_path, [[0, 0, 0.01], [0, 0.2, 0.01]])  # y beyond W/2
    with pytest.raises(ParameterError) as err:
        get_scene("bed").resolve({"packing": "file", "positions_file": str(path),
                                  "n_particles": 2})
    assert "positions_file" in str(err.value) and "inside the box" in str(err.value)


def test_overlapping_initial_particles(tmp_path):
    path = _positions_file(tmp_path, [[0, 0, 0.01], [0, 0.001, 0.01]])  # 1 mm apart, d 2.5
    with pytest.raises(ParameterError) as err:
        get_scene("bed").resolve({"packing": "file", "positions_file": str(path),
                                  "n_particles": 2})
    assert "overlap" in str(err.value)


def test_more_particles_than_the_box_holds():
    with pytest.raises(ParameterError) as err:
        get_scene("bed").resolve({"n_particles": 10_000_000})
    assert "n_particles" in str(err.value) and "fit" in str(err.value)


def test_cli_rejects_before_writing_anything(tmp_path, capsys):
    out = tmp_path / "runs"
    code = main(["run", "bed", "--set", "dt=0", "--out", str(out)])
    assert code == 2
    assert "parameter 'dt'" in capsys.readouterr().err
    assert not out.exists()


def test_cli_rejects_malformed_assignment(tmp_path, capsys):
    assert main(["run", "bed", "--set", "dt", "--out", str(tmp_path)]) == 2
    assert "name=value" in capsys.readouterr().err


def test_values_are_coerced_from_strings():
    params = get_scene("bed").resolve({"dt": "1e-5", "drag": "off", "np": "2"})
    assert params["dt"] == 1e-5 and params["drag"] is False and params["np"] == 2


def _rebound_mu(case) -> dict[str, float]:
    """The ``mu`` of each patch in the rendered localInteractionCoeffs, as DPMFoam reads it."""
    text = (case / "constant" / "kinematicCloudProperties").read_text(encoding="utf-8")
    block = text[text.index("localInteractionCoeffs"):text.index("heatTransferModel")]
    return {m[0]: float(m[1]) for m in re.findall(
        r"(\w+)\s*\{\s*type rebound;\s*e\s+[^;]+;\s*mu\s+([^;]+);", block)}


def test_front_back_friction_renders_on_the_symmetry_planes_only(tmp_path):
    """The rebound friction of the frontAndBack symmetry planes is its own setting (it is
    not a contact: docs/bed.md); unset, every patch keeps the wall friction as before."""
    scene = get_scene("bed")
    stock = scene.render(scene.resolve({}), tmp_path / "stock")
    assert _rebound_mu(stock) == dict.fromkeys(("top", "bottom", "walls", "frontAndBack"),
                                               0.09)
    free = scene.render(scene.resolve({"front_back_friction": "0"}), tmp_path / "free")
    assert _rebound_mu(free) == {"top": 0.09, "bottom": 0.09, "walls": 0.09,
                                 "frontAndBack": 0.0}
    with pytest.raises(ParameterError, match="front_back_friction"):
        scene.resolve({"front_back_friction": "-0.1"})


def test_a_state_saved_before_front_back_friction_existed_still_resumes(tmp_path):
    """A saved state (or case) whose parameters predate ``front_back_friction`` rendered
    the wall friction there, which is what the setting's default renders: it still
    matches, and a run asking for another value is a miss that names the setting."""
    scene = get_scene("bed")
    params = scene.resolve({"end_time": 2.0})
    saved = {k: v for k, v in params.items() if k != "front_back_friction"}
    state = tmp_path / "states" / "old"
    state.mkdir(parents=True)
    (state / bed_state.STATE_FILE).write_text(json.dumps(
        {"parameters": saved, "restart_time_s": 1.0, "n_ranks": 1}), encoding="utf-8")
    (state / f"{bed_state.RESTART_PREFIX}processor0.tar.xz").write_bytes(b"")
    assert restore.find_state([tmp_path / "states"], params) == (state, [])
    other = scene.resolve({"end_time": 2.0, "front_back_friction": 0})
    assert restore.find_state([tmp_path / "states"], other) == (
        None, ["front_back_friction: None -> 0.0"])
