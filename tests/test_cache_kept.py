"""`dpmval cache info|prune` and the kept-file caches beside the results: blockMesh's
meshes (dpmval.foam.mesh_cache) and rendered case files (dpmval.scenes.rendered).

Both grow with every new case, so prune trims them by the rules it applies to results
(last use, least recently used first, corrupt), each entry renamed away before it is
deleted: a lookup racing with a prune gets a miss and rebuilds, never a part of an
entry. Entries are made by the real caches (a rendered collision case, the real
blockMesh on its one-cell box: ~50 ms a run).
"""

from __future__ import annotations

import os
import shutil
import time
from pathlib import Path

import pytest

from dpmval import cache as cache_mod
from dpmval import kept
from dpmval.cache import GONE, KEPT, MANIFEST, ResultCache
from dpmval.cli import main
from dpmval.foam import mesh_cache
from dpmval.scenes import rendered, templating
from dpmval.scenes.collision.scene import CollisionScene

pytestmark = pytest.mark.solver

DAY = 86400.0


def _render(tmp_path: Path, name: str, **overrides) -> Path:
    scene = CollisionScene()
    return scene.render(scene.resolve(overrides), tmp_path / name)


def _kept(kind: str) -> set[Path]:
    """The entry folders of one kept-file cache, as they are on disk now."""
    return {e.path for e in ResultCache().kept_entries(kind)}


def _mesh(case: Path) -> dict[str, bytes]:
    root = case / "constant" / "polyMesh"
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in root.rglob("*")
            if p.is_file()}


def _files(case: Path) -> dict[str, bytes]:
    return {p.relative_to(case).as_posix(): p.read_bytes() for p in case.rglob("*")
            if p.is_file() and not p.name.startswith("log.")
            and "polyMesh" not in p.parts}


def _age(entry: Path, days: float) -> None:
    """Last used ``days`` ago (the manifest's mtime, which every hit renews)."""
    t = time.time() - days * DAY
    os.utime(entry / MANIFEST, (t, t))


def _jinja_calls(monkeypatch) -> list:
    """Records each Jinja environment made: a render that was not written from kept files."""
    made: list = []
    real = templating.make_environment
    monkeypatch.setattr(templating, "make_environment",
                        lambda *a: made.append(a) or real(*a))
    return made


def test_the_kept_caches_are_where_info_and_prune_look():
    root = ResultCache().root
    assert set(KEPT) == {"meshes", "rendered", "figures"}
    assert mesh_cache.mesh_root() == root / "meshes"
    key = "ab" * 32
    assert rendered.entry_path(key) == root / "rendered" / "ab" / key
    assert kept.entry_path("figures", key) == root / "figures" / "ab" / key
    # the manifest's names are below files/
    assert KEPT["rendered"].files == KEPT["figures"].files == "files"


def test_info_counts_meshes_and_rendered_as_their_own_kinds(tmp_path, capsys):
    case = _render(tmp_path, "a")
    mesh_cache.block_mesh(case)
    root = ResultCache().root
    [mesh] = _kept("meshes")
    [rend] = _kept("rendered")
    info = ResultCache().info()
    assert info["kept"]["meshes"]["entries"] == 1
    assert info["kept"]["meshes"]["bytes"] == sum(
        p.stat().st_size for p in mesh.rglob("*") if p.is_file()) > 0
    assert info["kept"]["rendered"]["entries"] == 1
    assert info["kept"]["rendered"]["bytes"] == sum(
        p.stat().st_size for p in rend.rglob("*") if p.is_file()) > 0
    assert "meshes" not in info["other"] and "rendered" not in info["other"]
    assert main(["cache", "info"]) == 0
    out = capsys.readouterr().out
    assert "\nmeshes      1 (" in out and "blockMesh's meshes" in out
    assert "\nrendered    1 (" in out and "rendered case files" in out
    assert "meshes/" not in out and "rendered/" not in out  # not under "other"
    assert str(root) in out


def test_prune_older_than_trims_meshes_and_renderings_and_a_lookup_rebuilds(
        tmp_path, capsys, monkeypatch, caplog):
    results = ResultCache()
    a = _render(tmp_path, "a")
    assert mesh_cache.block_mesh(a) is False  # meshed and kept
    (r_a,) = _kept("rendered")
    b = _render(tmp_path, "b", collision_resolution_steps=100)  # another case, one box
    (r_b,) = _kept("rendered") - {r_a}
    assert mesh_cache.block_mesh(b) is True
    (mesh,) = _kept("meshes")
    old, new = "01" * 32, "02" * 32
    results.put(old, {"i": 1})
    results.put(new, {"i": 2})
    for entry in (mesh, r_a, r_b, results.path(old)):
        _age(entry, 40)
    _age(results.path(new), 10)
    made = _jinja_calls(monkeypatch)
    _render(tmp_path, "b2", collision_resolution_steps=100)  # a hit: b's files used now
    assert not made
    assert main(["cache", "prune", "--older-than", "35", "--dry-run"]) == 0
    assert "would remove 3 " in capsys.readouterr().out
    assert mesh.is_dir() and r_a.is_dir()
    assert main(["cache", "prune", "--older-than", "35"]) == 0
    out = capsys.readouterr().out
    assert f"removed {mesh} (" in out and f"removed {r_a} (" in out and "removed 3 " in out
    assert not mesh.exists() and not r_a.exists() and not results.path(old).exists()
    assert r_b.is_dir() and results.get(new)["i"] == 2  # used within 35 days
    assert results.temporaries() == []  # nothing half-removed left behind
    # a later lookup is a clean miss that rebuilds: no warning, blockMesh's own bytes
    c = _render(tmp_path, "c")
    assert made  # a's rendering was pruned: rendered by Jinja
    assert _files(c) == _files(a) and r_a.is_dir()  # and kept again
    assert mesh_cache.block_mesh(c) is False and mesh.is_dir()
    assert _mesh(c) == _mesh(a)
    assert "does not verify" not in caplog.text
    # a hit marks the mesh used: an old entry that was just copied stays
    _age(mesh, 40)
    assert mesh_cache.block_mesh(_render(tmp_path, "d")) is True
    assert main(["cache", "prune", "--older-than", "35"]) == 0
    assert mesh.is_dir()


def _one_mesh_two_renderings(tmp_path):
    """A kept mesh (of rendering a) and two kept renderings (a, and b of another CRS)."""
    a = _render(tmp_path, "a")
    mesh_cache.block_mesh(a)
    (mesh,) = _kept("meshes")
    (r_a,) = _kept("rendered")
    _render(tmp_path, "b", collision_resolution_steps=100)
    (r_b,) = _kept("rendered") - {r_a}
    return mesh, r_a, r_b


def test_prune_max_size_takes_the_least_recently_used_of_every_kind(tmp_path):
    results = ResultCache()
    mesh, r_a, r_b = _one_mesh_two_renderings(tmp_path)
    key = "03" * 32
    results.put(key, {"i": 3})
    ages = {mesh: 30, results.path(key): 25, r_a: 20, r_b: 5}
    for entry, days in ages.items():
        _age(entry, days)
    size = {e.path: e.bytes for kind in KEPT for e in results.kept_entries(kind)}
    size.update({e.path: e.bytes for e in results.entries()})
    removed = results.prune(max_bytes=size[r_a] + size[r_b])
    assert [p for p, _, _ in removed] == [mesh, results.path(key)]  # oldest first
    assert r_a.is_dir() and r_b.is_dir() and not mesh.exists()
    assert not results.path(key).exists()


def test_prune_corrupt_removes_damaged_kept_entries(tmp_path, capsys):
    mesh, r_a, r_b = _one_mesh_two_renderings(tmp_path)
    points = mesh / "polyMesh" / "points"
    points.write_bytes(points.read_bytes().replace(b"0.00", b"0.01", 1))  # same size
    (r_a / "files" / "system" / "controlDict").unlink()
    assert main(["cache", "prune", "--corrupt", "--dry-run"]) == 0
    assert "would remove 2 " in capsys.readouterr().out and mesh.is_dir()
    assert main(["cache", "prune", "--corrupt"]) == 0
    out = capsys.readouterr().out
    assert f"removed {mesh} (" in out and "corrupt: polyMesh/points: SHA-256 differs" in out
    assert f"removed {r_a} (" in out and "corrupt: system/controlDict" in out
    assert not mesh.exists() and not r_a.exists() and r_b.is_dir()
    assert ResultCache().quarantined() == []  # removed, as their own caches do
    assert mesh_cache.block_mesh(_render(tmp_path, "c")) is False  # meshed afresh


def test_an_entry_is_renamed_away_before_any_file_of_it_goes(tmp_path, monkeypatch):
    a = _render(tmp_path, "a")
    mesh_cache.block_mesh(a)
    (mesh,) = _kept("meshes")
    (rend,) = _kept("rendered")
    key = "04" * 32
    ResultCache().put(key, {"i": 4})
    entries = {mesh, rend, ResultCache().path(key)}
    deleted = []
    real = shutil.rmtree

    def rmtree(path, *args, **kwargs):
        path = Path(path)
        if path.parent.parent.parent == ResultCache().root or \
                path.parent.parent == ResultCache().root:
            # the entry's own name is free before one file of it is deleted
            assert path.name.startswith(GONE) and path.is_dir()
            assert not any(e.exists() for e in entries if e.name[:12] in path.name)
            deleted.append(path.name)
        return real(path, *args, **kwargs)

    monkeypatch.setattr(cache_mod.shutil, "rmtree", rmtree)
    removed = ResultCache().prune(older_than_s=-1.0)  # every entry
    assert {p for p, _, _ in removed} == entries and len(deleted) == 3
    assert not any(e.exists() for e in entries)
    assert ResultCache().temporaries() == []


def test_a_removal_cut_short_is_no_entry_and_goes_at_the_next_prune(tmp_path):
    a = _render(tmp_path, "a")
    mesh_cache.block_mesh(a)
    (mesh,) = _kept("meshes")
    cut = mesh.with_name(f"{GONE}{mesh.name[:12]}-deadbeef")
    shutil.copytree(mesh, cut)  # a prune killed between its rename and its rmtree
    assert _kept("meshes") == {mesh}
    assert ResultCache().info()["temporaries"] == 1
    removed = ResultCache().prune(older_than_s=1000 * DAY)
    assert removed == [(cut, removed[0][1], "left by a removal cut short")]
    assert not cut.exists() and mesh.is_dir()


def _pruned_after(real):
    """``read_manifest`` that lets a prune take every entry once the manifest is read:
    a reader that lost the race to a prune between its first read and the next."""
    def read(path):
        listed = real(path)
        ResultCache().prune(older_than_s=-1.0)
        return listed
    return read


def test_a_lookup_racing_with_prune_is_a_clean_miss(tmp_path, monkeypatch, caplog):
    """The entry goes after the reader read its manifest, before it read the files: a
    miss (no warning, nothing quarantined), the case made afresh and kept again."""
    a = _render(tmp_path, "a")
    mesh_cache.block_mesh(a)
    (mesh,) = _kept("meshes")
    b = _render(tmp_path, "b")
    monkeypatch.setattr(mesh_cache, "read_manifest", _pruned_after(mesh_cache.read_manifest))
    assert mesh_cache.block_mesh(b) is False  # blockMesh ran
    assert _mesh(b) == _mesh(a) and mesh.is_dir()  # and its mesh was kept afresh

    c = _render(tmp_path, "c")  # that prune took the rendering too: rendered, kept
    (rend,) = _kept("rendered")
    made = _jinja_calls(monkeypatch)
    monkeypatch.setattr(kept, "read_manifest", _pruned_after(kept.read_manifest))
    d = _render(tmp_path, "d")
    assert made and _files(d) == _files(c) and rend.is_dir()  # rendered by Jinja, kept

    results = ResultCache()
    key = "05" * 32
    results.put(key, {"i": 5})
    monkeypatch.setattr(cache_mod, "read_manifest", _pruned_after(cache_mod.read_manifest))
    assert results.get(key) is None
    assert results.quarantined() == [] and not results.path(key).exists()
    assert "does not verify" not in caplog.text and "corrupt" not in caplog.text


def test_an_entry_that_cannot_be_removed_stays_a_miss_and_is_not_listed(
        tmp_path, monkeypatch, caplog):
    """A read-only cache (EACCES, EROFS): remove_entry says so and returns False, the
    command goes on, and prune lists only what it removed."""
    results = ResultCache()
    key = "07" * 32
    results.put(key, {"i": 7})
    _age(results.path(key), 40)

    def refuse(src, dst):
        raise PermissionError(13, "Permission denied", str(src))

    monkeypatch.setattr(cache_mod.os, "rename", refuse)
    assert cache_mod.remove_entry(results.path(key)) is False
    assert "cannot be removed" in caplog.text and results.path(key).is_dir()
    assert results.prune(older_than_s=35 * DAY) == []
    assert results.get(key)["i"] == 7  # still served: it verifies
