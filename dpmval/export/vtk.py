"""Export a case to VTK for ParaView: gas fields on the mesh, particles as point clouds.

The mesh comes from the case's own ``polyMesh`` (points/faces/owner/neighbour, ascii or
binary, ``faceList`` or ``faceCompactList``), not from blockMesh parameters, so any
hexahedral mesh exports; a decomposed case is read processor by processor (no
``reconstructPar``). Per time it writes ``fluid_<i>.vtu`` (cell data: ``alpha_solid`` =
1 - alpha.air, ``alpha.air``, ``U.air`` and the time averages ``U.airMean``,
``alpha.airMean``, ``alpha_solidMean`` when present) and ``particles_<i>.vtu`` (vertex
cells with point data ``U`` and ``d``), plus ``fluid.pvd`` / ``particles.pvd`` and
``*.vtu.series`` indexes so ParaView opens the time series.
"""

from __future__ import annotations

import json
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import quoteattr

import meshio
import numpy as np

from dpmval.errors import HarnessError
from dpmval.foam.readers import (
    _parse_header,
    _read_list,
    _skip_ws_comments,
    read_case_cloud,
    read_vol_field,
)

FIELDS = ("alpha.air", "U.air", "alpha.airMean", "U.airMean")
CLOUD = "kinematicCloud"


@dataclass
class PolyMesh:
    points: np.ndarray  # (nPoints, 3)
    face_offsets: np.ndarray  # (nFaces + 1,)
    face_points: np.ndarray  # concatenated point labels
    owner: np.ndarray
    neighbour: np.ndarray  # (nInternalFaces,)
    n_cells: int


def _read_file_list(path: Path, prim: str) -> np.ndarray:
    data = path.read_bytes()
    header, pos = _parse_header(data)
    arr, _ = _read_list(data, pos, header, prim)
    return arr


def _read_faces(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Faces as (offsets, labels): ``faceCompactList`` (binary/ascii) or ascii ``faceList``."""
    data = path.read_bytes()
    header, pos = _parse_header(data)
    if header.cls == "faceCompactList":
        offsets, pos = _read_list(data, pos, header, "label")
        labels, _ = _read_list(data, pos, header, "label")
        return offsets.astype(np.int64), labels.astype(np.int64)
    if header.binary:
        raise HarnessError(f"{path}: binary '{header.cls}' faces are not supported "
                           "(OpenFOAM writes binary faces as faceCompactList)")
    pos = _skip_ws_comments(data, pos)
    m = re.compile(rb"(\d+)\s*\(").match(data, pos)
    if not m:
        raise HarnessError(f"{path}: cannot parse the face list")
    faces = re.findall(rb"(\d+)\s*\(([^()]*)\)", data[m.end():])
    sizes = np.array([int(n) for n, _ in faces], dtype=np.int64)
    labels = np.array(b" ".join(body for _, body in faces).split(), dtype=np.int64)
    if len(faces) != int(m.group(1)) or labels.size != sizes.sum():
        raise HarnessError(f"{path}: face list size mismatch")
    return np.concatenate([[0], np.cumsum(sizes)]), labels


def read_polymesh(mesh_dir: Path | str) -> PolyMesh:
    """Read ``constant/polyMesh`` (or a processor's) into arrays."""
    mesh_dir = Path(mesh_dir)
    points = _read_file_list(mesh_dir / "points", "vector").astype(np.float64)
    offsets, labels = _read_faces(mesh_dir / "faces")
    owner = _read_file_list(mesh_dir / "owner", "label").astype(np.int64)
    neighbour = _read_file_list(mesh_dir / "neighbour", "label").astype(np.int64)
    n_cells = int(max(owner.max(initial=-1), neighbour.max(initial=-1)) + 1)
    return PolyMesh(points, offsets, labels, owner, neighbour, n_cells)


def hexahedra(mesh: PolyMesh) -> np.ndarray:
    """VTK-ordered hexahedra (nCells, 8); raises for a cell that is not a hexahedron.

    The bottom is a cell face turned to point into the cell; each top vertex is the one
    joined to the bottom vertex below it by an edge of the cell.
    """
    n_faces = len(mesh.face_offsets) - 1
    sizes = np.diff(mesh.face_offsets)
    cell_faces: list[list[int]] = [[] for _ in range(mesh.n_cells)]
    for f, c in enumerate(mesh.owner):
        cell_faces[c].append(f)
    for f, c in enumerate(mesh.neighbour):
        cell_faces[c].append(~f)  # neighbour side: face points into the cell
    out = np.empty((mesh.n_cells, 8), dtype=np.int64)
    fp, fo = mesh.face_points, mesh.face_offsets
    for c, faces in enumerate(cell_faces):
        if len(faces) != 6 or any(sizes[f if f >= 0 else ~f] != 4 for f in faces):
            raise HarnessError(f"cell {c} is not a hexahedron ({len(faces)} faces); only "
                               "hexahedral meshes are exported")
        f0 = faces[0]
        base = fp[fo[f0]:fo[f0] + 4]
        bottom = base[::-1] if f0 >= 0 else base  # owner faces point out of the cell
        edges: dict[int, set[int]] = {}
        for f in faces:
            k = f if f >= 0 else ~f
            verts = fp[fo[k]:fo[k] + 4]
            for a, b in zip(verts, np.roll(verts, -1), strict=True):
                edges.setdefault(int(a), set()).add(int(b))
                edges.setdefault(int(b), set()).add(int(a))
        bset = {int(v) for v in bottom}
        top = []
        for v in bottom:
            up = edges[int(v)] - bset
            if len(up) != 1:
                raise HarnessError(f"cell {c} is not a hexahedron")
            top.append(up.pop())
        out[c, :4] = bottom
        out[c, 4:] = top
    assert n_faces == len(mesh.owner)
    return out


def _mesh_roots(case: Path) -> list[Path]:
    procs = sorted(case.glob("processor[0-9]*"), key=lambda p: int(p.name[9:]))
    return procs if procs else [case]


def _time_dirs(root: Path) -> dict[float, Path]:
    out = {}
    for child in root.iterdir():
        try:
            t = float(child.name)
        except ValueError:
            continue
        if child.is_dir():
            out[t] = child
    return out


def export_times(case: Path | str) -> list[float]:
    """Times with a gas field or a cloud (processor0 decides for a decomposed case)."""
    root = _mesh_roots(Path(case))[0]
    return sorted(t for t, d in _time_dirs(root).items()
                  if any((d / f).is_file() for f in FIELDS)
                  or (d / "lagrangian" / CLOUD / "positions").is_file())


def _cell_values(value, n: int) -> np.ndarray:
    if isinstance(value, np.ndarray):
        return value.astype(np.float64)
    arr = np.asarray(value, dtype=np.float64)
    return np.broadcast_to(arr, (n, *arr.shape)).copy()


def _pick(times: Sequence[float], wanted: Sequence[str] | None) -> list[float]:
    if not wanted or list(wanted) == ["all"]:
        return list(times)
    chosen = []
    for w in wanted:
        if w == "latest":
            chosen.append(times[-1])
            continue
        t = float(w)
        match = [x for x in times if abs(x - t) <= 1e-9 * max(abs(t), 1.0)]
        if not match:
            raise HarnessError(f"no written time {w}; the case has {list(times)}")
        chosen.append(match[0])
    return sorted(set(chosen))


def _write_pvd(path: Path, entries: list[tuple[float, str]]) -> None:
    lines = ['<?xml version="1.0"?>',
             '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">',
             "  <Collection>"]
    lines += [f'    <DataSet timestep="{t:.12g}" group="" part="0" file={quoteattr(name)}/>'
              for t, name in entries]
    lines += ["  </Collection>", "</VTKFile>", ""]
    path.write_text("\n".join(lines), encoding="utf-8")


def _write_series(path: Path, entries: list[tuple[float, str]]) -> None:
    path.write_text(json.dumps({"file-series-version": "1.0",
                                "files": [{"name": n, "time": t} for t, n in entries]},
                               indent=1) + "\n", encoding="utf-8")


def export_vtk(case: Path | str, out: Path | str | None = None,
               times: Sequence[str] | None = None, binary: bool = True) -> dict[str, object]:
    """Write the VTK files for ``times`` (default all); returns what was written."""
    case = Path(case).resolve()
    out = Path(out) if out else case / "postProcessing" / "dpmval-vtk"
    out.mkdir(parents=True, exist_ok=True)
    roots = _mesh_roots(case)
    meshes = []
    for root in roots:
        mesh_dir = root / "constant" / "polyMesh"
        if not (mesh_dir / "faces").is_file():
            raise HarnessError(f"{mesh_dir}: no mesh (run blockMesh first)")
        mesh = read_polymesh(mesh_dir)
        meshes.append((root, mesh, hexahedra(mesh)))
    offs = np.cumsum([0] + [len(m.points) for _, m, _ in meshes])
    points = np.concatenate([m.points for _, m, _ in meshes])
    hexes = np.concatenate([h + o for (_, _, h), o in zip(meshes, offs[:-1], strict=True)])
    all_times = export_times(case)
    if not all_times:
        raise HarnessError(f"{case}: no written time with gas fields or particles")
    chosen = _pick(all_times, times)
    fluid_idx: list[tuple[float, str]] = []
    part_idx: list[tuple[float, str]] = []
    for i, t in enumerate(chosen):
        data: dict[str, list[np.ndarray]] = {}
        present = None
        for root, mesh, _ in meshes:
            tdir = min(_time_dirs(root).items(), key=lambda kv: abs(kv[0] - t))[1]
            names = [f for f in FIELDS if (tdir / f).is_file()]
            present = names if present is None else [f for f in present if f in names]
            for f in FIELDS:
                if (tdir / f).is_file():
                    data.setdefault(f, []).append(
                        _cell_values(read_vol_field(tdir / f).internal, mesh.n_cells))
        cell_data = {f: [np.concatenate(data[f])] for f in (present or [])}
        if "alpha.air" in cell_data:
            cell_data["alpha_solid"] = [1.0 - cell_data["alpha.air"][0]]
        if "alpha.airMean" in cell_data:
            cell_data["alpha_solidMean"] = [1.0 - cell_data["alpha.airMean"][0]]
        if cell_data:
            name = f"fluid_{i:05d}.vtu"
            meshio.Mesh(points, [("hexahedron", hexes)], cell_data=cell_data).write(
                out / name, binary=binary)
            fluid_idx.append((t, name))
        try:
            cloud = read_case_cloud(case, t, fields=("U", "d"))
        except FileNotFoundError:
            cloud = None
        if cloud is not None and abs(float(cloud["time"]) - t) <= 1e-12 + 1e-9 * abs(t):
            xyz = np.asarray(cloud["xyz"], dtype=np.float64)
            name = f"particles_{i:05d}.vtu"
            verts = np.arange(len(xyz), dtype=np.int64).reshape(-1, 1)
            meshio.Mesh(xyz, [("vertex", verts)],
                        point_data={"U": np.asarray(cloud["U"], np.float64),
                                    "d": np.asarray(cloud["d"], np.float64)}).write(
                out / name, binary=binary)
            part_idx.append((t, name))
    for stem, idx in (("fluid", fluid_idx), ("particles", part_idx)):
        if idx:
            _write_pvd(out / f"{stem}.pvd", idx)
            _write_series(out / f"{stem}.vtu.series", idx)
    return {"out": str(out), "times": chosen, "cells": int(len(hexes)),
            "fluid": [n for _, n in fluid_idx], "particles": [n for _, n in part_idx]}
