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


# The files whose fixtures or runs take minutes, longest first (the serial CI run's
# durations, Dec 2026: the Ergun sweep 427 s, the smoke bed 391 s, ...). `make test`'s two
# workers get whole files in collection order (--dist loadfile), so these start first
# and the short files fill in beside them, instead of two long ones starting last.
LONGEST_FIRST = ("test_ergun_solver.py", "test_bed_solver.py", "test_faults.py",
                 "test_slurm.py",
                 "test_refdem_solver.py", "test_report.py", "test_watch.py",
                 "test_reference_bed.py", "test_ergun_packing.py", "test_bed_state.py",
                 "test_tune.py", "test_standalone.py")


def pytest_collection_modifyitems(items):
    rank = {name: i for i, name in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))  # stable: a file's order kept
