"""Fast numpy readers for OpenFOAM bulk data (v1912 layouts), ascii and binary.

PyFoam parses dictionaries well but cannot decode binary lists or v1912's lagrangian
``positions`` records, and is slow on large ascii lists, so bulk data goes through these
readers: lagrangian cloud fields (``positions`` ``(x y z celli)`` records, barycentric
``coordinates``, scalar/vector/label fields, inline short lists ``2((1 0 0) (-1 0 0))``
and uniform lists ``2{0}``) and volume fields (internalField and patch values, uniform and
nonuniform). Small dictionaries go through :func:`read_dict` (PyFoam).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

_HEADER_RE = re.compile(rb"FoamFile\s*\{(.*?)\}", re.DOTALL)
_ENTRY_RE = re.compile(rb"^\s*(\w+)\s+(.*?);\s*$", re.MULTILINE)
_COMMENT_RE = re.compile(rb"//[^\n]*|/\*.*?\*/", re.DOTALL)
_COUNT_RE = re.compile(rb"(\d+)")

# number of scalar components per element, by OpenFOAM primitive type
_NCOMP = {"scalar": 1, "vector": 3, "sphericalTensor": 1, "symmTensor": 6, "tensor": 9,
          "label": 1}


@dataclass(frozen=True)
class Header:
    """The ``FoamFile`` header: format, class, and byte sizes from ``arch``."""

    format: str
    cls: str
    obj: str
    label_bytes: int = 4
    scalar_bytes: int = 8
    entries: dict[str, str] = field(default_factory=dict)

    @property
    def binary(self) -> bool:
        return self.format == "binary"

    def dtype(self, prim: str) -> np.dtype:
        if prim == "label":
            return np.dtype(f"<i{self.label_bytes}")
        return np.dtype(f"<f{self.scalar_bytes}")


def _parse_header(data: bytes) -> tuple[Header, int]:
    match = _HEADER_RE.search(data)
    if not match:
        raise ValueError("no FoamFile header")
    entries = {k.decode(): v.decode().strip().strip('"')
               for k, v in _ENTRY_RE.findall(match.group(1))}
    label_bytes, scalar_bytes = 4, 8
    arch = entries.get("arch", "")
    m = re.search(r"label=(\d+)", arch)
    if m:
        label_bytes = int(m.group(1)) // 8
    m = re.search(r"scalar=(\d+)", arch)
    if m:
        scalar_bytes = int(m.group(1)) // 8
    header = Header(format=entries.get("format", "ascii"), cls=entries.get("class", ""),
                    obj=entries.get("object", ""), label_bytes=label_bytes,
                    scalar_bytes=scalar_bytes, entries=entries)
    return header, match.end()


def read_header(path: Path | str) -> Header:
    with open(path, "rb") as fh:
        head = fh.read(4096)
    return _parse_header(head)[0]


def _skip_ws_comments(data: bytes, pos: int) -> int:
    n = len(data)
    while pos < n:
        c = data[pos:pos + 1]
        if c in b" \t\r\n":
            pos += 1
        elif data.startswith(b"//", pos):
            end = data.find(b"\n", pos)
            pos = n if end < 0 else end + 1
        elif data.startswith(b"/*", pos):
            end = data.find(b"*/", pos)
            pos = n if end < 0 else end + 2
        else:
            break
    return pos


def _ascii_numbers(text: bytes, dtype: np.dtype) -> np.ndarray:
    cleaned = text.translate(None, b"()")
    arr = np.array(cleaned.split(), dtype=np.float64)
    return arr.astype(dtype) if dtype.kind == "i" else arr


def _read_count(data: bytes, pos: int, error: str) -> tuple[int, int]:
    """The list size at ``pos`` (after blanks and comments) and where its body starts;
    ``ValueError(error)`` when there is none."""
    pos = _skip_ws_comments(data, pos)
    m = _COUNT_RE.match(data, pos)
    if not m:
        raise ValueError(error)
    return int(m.group(1)), _skip_ws_comments(data, m.end())


def _read_list(data: bytes, pos: int, header: Header, prim: str) -> tuple[np.ndarray, int]:
    """Parse an OpenFOAM list at ``pos`` (ascii, binary, inline, or ``N{v}``)."""
    ncomp = _NCOMP[prim]
    dtype = header.dtype(prim)
    count, pos = _read_count(data, pos, f"expected a list size at byte {pos}")
    shape = (count,) if ncomp == 1 else (count, ncomp)
    if data[pos:pos + 1] == b"{":  # uniform list N{value}
        end = data.index(b"}", pos)
        value = _ascii_numbers(data[pos + 1:end], dtype)
        return np.broadcast_to(value, shape).copy(), end + 1
    if count == 0:
        if data[pos:pos + 1] == b"(":
            end = data.index(b")", pos)
            return np.zeros(shape, dtype), end + 1
        return np.zeros(shape, dtype), pos
    if data[pos:pos + 1] != b"(":
        raise ValueError(f"expected '(' at byte {pos}, found {data[pos:pos + 20]!r}")
    if header.binary:
        nbytes = count * ncomp * dtype.itemsize
        start = pos + 1
        arr = np.frombuffer(data, dtype=dtype, count=count * ncomp, offset=start)
        end = start + nbytes
        if data[end:end + 1] != b")":
            raise ValueError("binary list not closed by ')'")
        return arr.reshape(shape).copy(), end + 1
    # ascii: find the matching close paren (elements may be parenthesised vectors)
    depth, i, n = 0, pos, len(data)
    while i < n:
        c = data[i]
        if c == 40:  # (
            depth += 1
        elif c == 41:  # )
            depth -= 1
            if depth == 0:
                break
        i += 1
    values = _ascii_numbers(data[pos + 1:i], dtype)
    if values.size != count * ncomp:
        raise ValueError(f"list of {count} x {ncomp} has {values.size} numbers")
    return values.reshape(shape), i + 1


def _prim_from_class(cls: str) -> str:
    m = re.match(r"(?:IOField<)?(\w+?)(?:Field|>)", cls)
    name = m.group(1) if m else cls
    if name not in _NCOMP:
        raise ValueError(f"unsupported field class '{cls}'")
    return name


# -- lagrangian ------------------------------------------------------------------------

def _read_records(path: Path | str, n_float: int, n_label: int, what: str
                  ) -> tuple[np.ndarray, np.ndarray]:
    """A lagrangian list of ``(floats... labels...)`` records, ascii or binary: (N, n_float)
    float64 and (N, n_label) int64 (``positions`` and ``coordinates`` share this layout)."""
    data = Path(path).read_bytes()
    header, pos = _parse_header(data)
    count, pos = _read_count(data, pos, f"{path}: expected the particle count")
    if data[pos:pos + 1] != b"(":
        raise ValueError(f"{path}: expected '(' after the particle count")
    pos += 1
    if count == 0:
        return np.zeros((0, n_float)), np.zeros((0, n_label), dtype=np.int64)
    if header.binary:
        sb, lb = header.scalar_bytes, header.label_bytes
        pos = _skip_ws_comments(data, pos)
        rec = np.dtype([("o", "S1"), ("f", f"<f{sb}", (n_float,)),
                        ("i", f"<i{lb}", (n_label,)), ("c", "S1"), ("nl", "S1")])
        arr = np.frombuffer(data, dtype=rec, count=count, offset=pos)
        if not (np.all(arr["o"] == b"(") and np.all(arr["c"] == b")")):
            raise ValueError(f"{path}: unexpected binary {what} layout")
        return arr["f"].astype(np.float64), arr["i"].astype(np.int64)
    # ascii: "(x y z) celli" per line (v1912), or "(x y z celli)" (older layouts)
    end = data.rindex(b")")
    nums = _ascii_numbers(data[pos:end], np.dtype(np.float64))
    width = n_float + n_label
    if nums.size != width * count:
        raise ValueError(f"{path}: {count} particles but {nums.size} numbers")
    nums = nums.reshape(count, width)
    return nums[:, :n_float].copy(), nums[:, n_float:].astype(np.int64)


def read_positions(path: Path | str) -> tuple[np.ndarray, np.ndarray]:
    """Read a v1912 ``positions`` file: returns (xyz (N,3) float64, celli (N,) int)."""
    xyz, celli = _read_records(path, 3, 1, "positions")
    return xyz, celli[:, 0].copy()


def read_coordinates(path: Path | str) -> tuple[np.ndarray, np.ndarray]:
    """Read barycentric ``coordinates``: (N,4) coordinates and (N,3) celli/tetFacei/tetPti."""
    return _read_records(path, 4, 3, "coordinates")


def read_cloud_field(path: Path | str) -> np.ndarray:
    """Read a lagrangian IOField (scalar, vector, label, tensor...), ascii or binary."""
    data = Path(path).read_bytes()
    header, pos = _parse_header(data)
    prim = _prim_from_class(header.cls)
    arr, _ = _read_list(data, pos, header, prim)
    return arr


def read_cloud(time_dir: Path | str, cloud: str = "kinematicCloud",
               fields: tuple[str, ...] = ("U", "d", "angularMomentum")) -> dict[str, np.ndarray]:
    """Read ``positions`` (as ``xyz`` and ``celli``) plus the named fields of one time."""
    base = Path(time_dir) / "lagrangian" / cloud
    xyz, celli = read_positions(base / "positions")
    out: dict[str, np.ndarray] = {"xyz": xyz, "celli": celli}
    for name in fields:
        out[name] = read_cloud_field(base / name)
    return out


# -- volume fields ---------------------------------------------------------------------

@dataclass
class VolField:
    """A volume field: internal values plus each patch's type and (optional) value."""

    name: str
    internal: np.ndarray | float | tuple
    patches: dict[str, dict[str, object]]


def _parse_field_value(data: bytes, pos: int, header: Header, prim: str):
    """Parse ``uniform X`` or ``nonuniform List<T> ...`` starting at ``pos``."""
    pos = _skip_ws_comments(data, pos)
    if data.startswith(b"uniform", pos):
        end = data.index(b";", pos)
        vals = _ascii_numbers(data[pos + 7:end], np.dtype(np.float64))
        return (float(vals[0]) if vals.size == 1 else tuple(vals.tolist())), end + 1
    if data.startswith(b"nonuniform", pos):
        m = re.compile(rb"nonuniform\s+List<(\w+)>").match(data, pos)
        if not m:
            raise ValueError("malformed nonuniform entry")
        arr, end = _read_list(data, m.end(), header, m.group(1).decode())
        end = data.index(b";", end)
        return arr, end + 1
    raise ValueError(f"unknown field value at byte {pos}: {data[pos:pos + 30]!r}")


_NONUNIFORM_RE = re.compile(rb"nonuniform\s+List<(\w+)>")


def _match_brace(data: bytes, pos: int, header: Header | None = None) -> int:
    """Index of the '}' matching the '{' at ``pos``, jumping over binary list payloads."""
    depth, i, n = 0, pos, len(data)
    while i < n:
        c = data[i]
        if c == 123:
            depth += 1
        elif c == 125:
            depth -= 1
            if depth == 0:
                return i
        elif c == 110 and header is not None and header.binary:  # 'n'onuniform
            m = _NONUNIFORM_RE.match(data, i)
            if m:
                _, i = _read_list(data, m.end(), header, m.group(1).decode())
                continue
        i += 1
    raise ValueError("unbalanced braces")


def read_vol_field(path: Path | str) -> VolField:
    """Read a volScalarField/volVectorField: internalField and each patch's type, value
    and (fixedGradient-type patches) gradient."""
    data = Path(path).read_bytes()
    header, body = _parse_header(data)
    prim = "vector" if "Vector" in header.cls else "scalar"
    ipos = data.index(b"internalField", body) + len(b"internalField")
    internal, end = _parse_field_value(data, ipos, header, prim)
    patches: dict[str, dict[str, object]] = {}
    bpos = data.find(b"boundaryField", end)
    if bpos >= 0:
        open_ = data.index(b"{", bpos)
        close = _match_brace(data, open_, header)
        i = open_ + 1
        name_re = re.compile(rb"\s*(\"[^\"]*\"|[\w.:\-()|]+)\s*\{")
        while True:
            i = _skip_ws_comments(data, i)
            if i >= close:
                break
            m = name_re.match(data, i)
            if not m:
                break
            p_open = m.end() - 1
            p_close = _match_brace(data, p_open, header)
            entry: dict[str, object] = {}
            chunk_start = p_open + 1
            tm = re.compile(rb"\btype\s+(\w+)\s*;").search(data, chunk_start, p_close)
            if tm:
                entry["type"] = tm.group(1).decode()
            vm = re.compile(rb"(?<![\w])value\s+").search(data, chunk_start, p_close)
            if vm:
                entry["value"], _ = _parse_field_value(data, vm.end(), header, prim)
            # a fixedGradient-type patch's own gradient (fixedFluxPressure's, which the
            # next step's momentum predictor reads before pEqn sets it again)
            gm = re.compile(rb"(?<![\w])gradient\s+").search(data, chunk_start, p_close)
            if gm:
                entry["gradient"], _ = _parse_field_value(data, gm.end(), header, prim)
            patches[m.group(1).decode().strip('"')] = entry
            i = p_close + 1
    return VolField(name=header.obj, internal=internal, patches=patches)


# -- function objects, dictionaries ----------------------------------------------------

def read_internal(path: Path | str) -> np.ndarray:
    """The cell values of a volume field (``internalField``) or of a ``DimensionedField``
    (``value``: what a cloud writes as ``kinematicCloud:UTrans`` and ``:UCoeff``), ascii
    or binary, as an array (n,) or (n, 3); a uniform value is returned as given."""
    data = Path(path).read_bytes()
    header, body = _parse_header(data)
    prim = "vector" if "Vector" in header.cls else "scalar"
    m = re.compile(rb"^\s*(internalField|value)\s", re.M).search(data, body)
    if not m:
        raise ValueError(f"{path}: neither internalField nor value")
    value, _ = _parse_field_value(data, m.end(), header, prim)
    return np.asarray(value, float)


def read_label_list(path: Path | str) -> np.ndarray:
    """A ``labelList`` file (``cellProcAddressing``: each processor cell's global index)."""
    data = Path(path).read_bytes()
    header, pos = _parse_header(data)
    arr, _ = _read_list(data, pos, header, "label")
    return arr.astype(np.int64)


def read_postprocessing(path: Path | str):
    """Read a function-object ``.dat`` table (``# Time  col ...`` header) into pandas."""
    import pandas as pd  # heavy (~0.6 s): only for callers that want the table

    path = Path(path)
    columns: list[str] | None = None
    rows: list[list[float]] = []
    with open(path, encoding="utf-8") as fh:
        for line in fh:
            if line.startswith("#"):
                words = line[1:].replace("\t", " ").split()
                if words and words[0].lower() == "time":
                    columns = words
                continue
            clean = line.replace("(", " ").replace(")", " ").split()
            if clean:
                try:
                    rows.append([float(w) for w in clean])
                except ValueError:
                    continue
    width = max((len(r) for r in rows), default=0)
    if columns is None or len(columns) != width:
        names = columns or ["Time"]
        columns = names[:1] + [f"c{i}" for i in range(1, width)] if width else names
    frame = pd.DataFrame(rows, columns=columns[:width] if width else columns)
    return frame


def read_dict(path: Path | str) -> dict:
    """Parse an OpenFOAM dictionary with PyFoam (returns plain nested dict-like data)."""
    from PyFoam.RunDictionary.ParsedParameterFile import ParsedParameterFile  # heavy, rare

    return ParsedParameterFile(str(path), noHeader=False).content


def _time_names(root: Path) -> dict[float, Path]:
    out: dict[float, Path] = {}
    for child in root.iterdir():
        if child.is_dir():
            try:
                out[float(child.name)] = child
            except ValueError:
                pass
    return out


def cloud_times(case: Path | str, cloud: str = "kinematicCloud") -> list[float]:
    """Times that hold a written cloud, serial or decomposed (processor0 decides)."""
    case = Path(case)
    root = case / "processor0" if (case / "processor0").is_dir() else case
    return sorted(t for t, p in _time_names(root).items()
                  if (p / "lagrangian" / cloud / "positions").is_file())


def read_case_cloud(case: Path | str, time: float | None = None,
                    cloud: str = "kinematicCloud",
                    fields: tuple[str, ...] = ("U", "d", "angularMomentum")
                    ) -> dict[str, np.ndarray]:
    """Read one time's cloud from a serial or decomposed case (processors concatenated).

    ``time=None`` takes the latest written time. Decomposed data is read from the
    processor folders directly, so no ``reconstructPar`` is needed.
    """
    case = Path(case)
    times = cloud_times(case, cloud)
    if not times:
        raise FileNotFoundError(f"{case}: no written cloud '{cloud}'")
    if time is None:
        time = times[-1]
    procs = sorted(case.glob("processor[0-9]*"), key=lambda p: int(p.name[9:]))
    roots = procs if procs else [case]
    parts: list[dict[str, np.ndarray]] = []
    for root in roots:
        match = min(_time_names(root).items(), key=lambda kv: abs(kv[0] - time))
        if not (match[1] / "lagrangian" / cloud / "positions").is_file():
            continue  # a processor may hold no particles at all
        parts.append(read_cloud(match[1], cloud, fields))
    if not parts:
        raise FileNotFoundError(f"{case}: no cloud at time {time}")
    merged = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    merged["time"] = np.array(time)
    return merged
