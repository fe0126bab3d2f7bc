"""Finding OpenFOAM: the Debian layout, and a clear refusal for an OpenFOAM without DPMFoam."""

from __future__ import annotations

import json

import pytest

from dpmval.errors import FoamNotFound
from dpmval.foam import env as foam_env


@pytest.fixture()
def fresh_lookup():
    foam_env.find_foam.cache_clear()
    yield
    foam_env.find_foam.cache_clear()


def test_debian_installation_is_found(fresh_lookup):
    foam = foam_env.find_foam()
    assert foam.version == "v1912"
    assert foam.solver_path.name == "DPMFoam"
    assert (foam.project_dir / "etc" / "controlDict").is_file()
    assert foam.env["WM_PROJECT_DIR"] == str(foam.project_dir)
    assert foam.cores >= 1


def test_openfoam_org_without_dpmfoam_is_refused_by_name(tmp_path, monkeypatch, fresh_lookup):
    fake = tmp_path / "bin"
    fake.mkdir()
    for app in ("denseParticleFoam", "blockMesh"):
        script = fake / app
        script.write_text("#!/bin/sh\nexit 0\n", encoding="utf-8")
        script.chmod(0o755)
    monkeypatch.setenv("PATH", str(fake))
    with pytest.raises(FoamNotFound) as err:
        foam_env.find_foam()
    assert "denseParticleFoam" in str(err.value) and "DPMFoam" in str(err.value)


def test_missing_openfoam_names_the_install_command(tmp_path, monkeypatch, fresh_lookup):
    monkeypatch.setenv("PATH", str(tmp_path))
    with pytest.raises(FoamNotFound) as err:
        foam_env.find_foam()
    assert "apt-get install -y openfoam" in str(err.value)


def test_wrong_project_dir_is_explained(tmp_path, monkeypatch, fresh_lookup):
    monkeypatch.setenv("WM_PROJECT_DIR", str(tmp_path))
    with pytest.raises(FoamNotFound) as err:
        foam_env.find_foam()
    assert "controlDict" in str(err.value)


def test_the_build_line_is_kept_and_checked_against_the_files(fresh_lookup, monkeypatch):
    """The solver is asked once; its answer is reused only while the solver and every
    library it loads still have the size, time and inode they had (an upgrade asks again)."""
    first = foam_env.find_foam()
    memo = foam_env._build_memo(str(first.solver_path), first.env)
    kept = json.loads(memo.read_text(encoding="utf-8"))
    assert kept["build"] == first.build
    assert str(first.solver_path.resolve()) in kept["stamps"]
    assert any("libOpenFOAM" in p for p in kept["stamps"])
    asked = []
    real = foam_env._ask_build
    monkeypatch.setattr(foam_env, "_ask_build", lambda *a: asked.append(a) or real(*a))
    foam_env.find_foam.cache_clear()
    assert foam_env.find_foam().build == first.build and not asked  # from the memo
    # a library "upgraded" (its recorded stamp no longer matches): asked again
    lib = next(p for p in kept["stamps"] if "libOpenFOAM" in p)
    kept["stamps"][lib][1] += 1
    memo.write_text(json.dumps(kept), encoding="utf-8")
    foam_env.find_foam.cache_clear()
    assert foam_env.find_foam().build == first.build and len(asked) == 1
    stamps = json.loads(memo.read_text(encoding="utf-8"))["stamps"]
    assert stamps[lib][1] == kept["stamps"][lib][1] - 1
    # a memo that does not parse is asked past, never served
    memo.write_text("{not json", encoding="utf-8")
    foam_env.find_foam.cache_clear()
    assert foam_env.find_foam().build == first.build and len(asked) == 2
