"""``dpmval export --vtk`` on a real 2-rank bed run, read back with meshio."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET

import meshio
import numpy as np
import pytest

from dpmval.cache import ResultCache
from dpmval.cli import main
from dpmval.execution import execute
from dpmval.export.vtk import hexahedra, read_polymesh
from dpmval.scenes import get_scene

pytestmark = pytest.mark.solver


@pytest.fixture(scope="module")
def bed_case(tmp_path_factory, foam):
    scene = get_scene("bed")
    params = scene.resolve({"n_particles": 200, "end_time": 1e-4, "write_interval": 5e-5,
                            "keep_raw": True, "field_average": True, "np": 2})
    root = tmp_path_factory.mktemp("export")
    case = root / "bed"
    # a private cache: a hit would leave the case rendered but never run
    execute(scene, params, case, np=2, progress=False, cache=ResultCache(root / "cache"),
            force=True)
    return case


def test_hexahedra_are_right_handed(bed_case):
    mesh = read_polymesh(bed_case / "constant" / "polyMesh")
    hexes = hexahedra(mesh)
    p = mesh.points[hexes]
    normal = np.cross(p[:, 1] - p[:, 0], p[:, 3] - p[:, 0])
    assert len(hexes) == 2 * 30 * 90
    assert np.all(np.einsum("ij,ij->i", normal, p[:, 4] - p[:, 0]) > 0)


def test_export_writes_fields_and_particles_readable_by_meshio(bed_case, tmp_path, capsys):
    out = tmp_path / "vtk"
    assert main(["export", str(bed_case), "--vtk", "--out", str(out)]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["cells"] == 2 * 30 * 90 and info["particles"]
    last = meshio.read(out / info["fluid"][-1])
    assert sum(len(b.data) for b in last.cells) == 2 * 30 * 90
    assert last.cells[0].type == "hexahedron"
    for name in ("alpha_solid", "alpha.air", "U.air", "U.airMean", "alpha.airMean"):
        values = np.asarray(last.cell_data[name][0])
        assert np.all(np.isfinite(values)), name
    solid = np.asarray(last.cell_data["alpha_solid"][0])
    assert solid.min() >= 0 and 0 < solid.max() < 1  # the particles are somewhere
    u = np.asarray(last.cell_data["U.air"][0])
    assert u.shape == (2 * 30 * 90, 3)
    parts = meshio.read(out / info["particles"][-1])
    assert parts.points.shape == (200, 3)
    np.testing.assert_allclose(parts.point_data["d"], 0.0025)
    assert np.asarray(parts.point_data["U"]).shape == (200, 3)
    assert np.all(np.isfinite(parts.point_data["U"]))
    # the time-series indexes name every file with its time
    pvd = ET.parse(out / "particles.pvd").getroot()
    files = [d.get("file") for d in pvd.iter("DataSet")]
    assert files == info["particles"]
    series = json.loads((out / "fluid.vtu.series").read_text(encoding="utf-8"))
    assert [f["name"] for f in series["files"]] == info["fluid"]
    times = [f["time"] for f in series["files"]]
    assert times == sorted(times)


def test_export_selected_time_only(bed_case, tmp_path, capsys):
    assert main(["export", str(bed_case), "--vtk", "--times", "latest",
                 "--out", str(tmp_path / "v")]) == 0
    info = json.loads(capsys.readouterr().out)
    assert len(info["times"]) == 1 and len(info["fluid"]) == 1
