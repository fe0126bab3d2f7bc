"""Finding OpenFOAM: the Debian layout, and a clear refusal for an OpenFOAM without DPMFoam."""

from __future__ import annotations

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
        script.write_text("#!/bin/sh\nexit 0\n")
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
