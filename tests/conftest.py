"""Shared fixtures. Tests run the real DPMFoam: `make test` installs it; never skipped."""

from __future__ import annotations

from pathlib import Path

import pytest

DATA = Path(__file__).resolve().parent / "data"


@pytest.fixture(scope="session")
def foam():
    from dpmval.foam.env import find_foam

    return find_foam()  # raises FoamNotFound (a test error, not a skip) when missing


@pytest.fixture()
def cache(tmp_path):
    from dpmval.cache import ResultCache

    return ResultCache(tmp_path / "cache")


@pytest.fixture(autouse=True)
def _isolated_cache(tmp_path, monkeypatch):
    """Every test gets its own result cache unless it asks for another."""
    monkeypatch.setenv("DPMVAL_CACHE", str(tmp_path / "default-cache"))
