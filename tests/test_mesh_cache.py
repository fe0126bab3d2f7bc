"""The kept blockMesh output (dpmval.foam.mesh_cache): a copy is blockMesh's own bytes,
only verified bytes are copied, and a case whose mesh reads more than it shows is meshed.

Runs the real blockMesh (a one-cell box: ~50 ms a run).
"""

from __future__ import annotations

import subprocess

import pytest

from dpmval.foam import mesh_cache
from dpmval.scenes.collision.scene import CollisionScene

pytestmark = pytest.mark.solver


def _render(tmp_path, name, **overrides):
    scene = CollisionScene()
    return scene.render(scene.resolve(overrides), tmp_path / name)


def _mesh(case):
    root = case / "constant" / "polyMesh"
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in root.rglob("*")
            if p.is_file()}


def test_a_second_case_of_one_geometry_gets_blockmeshs_bytes(tmp_path, foam):
    # another contact resolution: another case (its cloud's properties), the same box
    a = _render(tmp_path, "a")
    b = _render(tmp_path, "b", collision_resolution_steps=100)
    assert mesh_cache.mesh_key(a, foam) == mesh_cache.mesh_key(b, foam)
    assert mesh_cache.block_mesh(a) is False  # made by blockMesh, then kept
    assert mesh_cache.block_mesh(b) is True   # copied
    assert _mesh(b) == _mesh(a) and set(_mesh(b)) >= {"points", "faces", "owner", "boundary"}
    log = (b / "log.blockMesh").read_text(encoding="utf-8")
    assert log.startswith("dpmval: constant/polyMesh copied from the mesh cache")
    assert "End" in log  # blockMesh's own log follows
    # the case stays runnable by hand: its own blockMesh writes the same mesh
    subprocess.run(["blockMesh", "-case", str(b)], env=foam.env, check=True,
                   capture_output=True)
    assert _mesh(b) == _mesh(a)


def test_a_damaged_entry_is_dropped_and_the_case_meshed(tmp_path, foam, caplog):
    a, b = _render(tmp_path, "a"), _render(tmp_path, "b")
    mesh_cache.block_mesh(a)
    key = mesh_cache.mesh_key(b, foam)
    entry = mesh_cache.mesh_root() / key[:2] / key
    points = entry / "polyMesh" / "points"
    points.write_bytes(points.read_bytes().replace(b"0.00", b"0.01", 1))  # same size
    assert mesh_cache.block_mesh(b) is False
    assert "does not verify" in caplog.text and "polyMesh/points" in caplog.text
    assert _mesh(b) == _mesh(a)
    assert not (b / "log.blockMesh").read_text(encoding="utf-8").startswith("dpmval:")
    assert mesh_cache.block_mesh(_render(tmp_path, "c")) is True  # kept afresh


def test_what_the_key_holds(tmp_path, foam):
    a = _render(tmp_path, "a")
    key = mesh_cache.mesh_key(a, foam)
    control = a / "system" / "controlDict"
    text = control.read_text(encoding="utf-8")
    control.write_text(text.replace("writePrecision  17", "writePrecision  12"), encoding="utf-8")
    assert mesh_cache.mesh_key(a, foam) not in (key, None)  # how the mesh is written
    control.write_text(text, encoding="utf-8")
    block = a / "system" / "blockMeshDict"
    block.write_text(block.read_text(encoding="utf-8").replace("(1 1 1) simple", "(2 1 1) simple"),
                     encoding="utf-8")
    assert mesh_cache.mesh_key(a, foam) not in (key, None)
    block.write_text('#include "geometry"\n' + block.read_text(encoding="utf-8"),
                     encoding="utf-8")  # reads another file
    assert mesh_cache.mesh_key(a, foam) is None
    b = _render(tmp_path, "b")
    (b / "constant" / "polyMesh").mkdir(parents=True)  # a mesh folder of its own
    assert mesh_cache.mesh_key(b, foam) is None
