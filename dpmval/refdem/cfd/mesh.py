"""The bed's blockMesh box: one hex block, uniform cells, six patches.

Cell fields are arrays ``[iz, iy, ix]`` (C order), so the flat index ``ix + nx (iy + ny iz)``
is blockMesh's cell label (x fastest). A face field of direction ``d`` (0 = x, 1 = y,
2 = z) holds every face normal to ``d``, the two boundary layers included: shape
``(nz, ny, nx + 1)`` for x, ``(nz, ny + 1, nx)`` for y, ``(nz + 1, ny, nx)`` for z, with the
sign convention "along +d" for oriented quantities (fluxes, normal gradients). OpenFOAM
orients an internal face from its owner (the lower label) to its neighbour, i.e. along
+d here too, and a boundary face outwards: at a low boundary (index 0) OpenFOAM's value
is minus the value stored here.

Patches (case_templates/bed/system/blockMeshDict.j2): x low/high ``frontAndBack``
(symmetry), y low/high ``walls`` (wall), z low ``bottom`` (wall, the gas inlet), z high
``top`` (wall, the outlet).

blockMesh writes every quad face with its first point at the face's low-low corner and
its third at the high-high corner (checked against a blockMesh run in the tests), and
v1912's tet decomposition (polyMeshTetDecomposition::findFaceBasePts, base point =
the first point whose fan gives positive tets: point 0 on a box) splits it along that
diagonal: cellPoint interpolation (:mod:`.interp`) depends on which diagonal it is.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: patch of each (direction, side): side 0 is the low boundary
PATCHES = {(0, 0): "frontAndBack", (0, 1): "frontAndBack", (1, 0): "walls",
           (1, 1): "walls", (2, 0): "bottom", (2, 1): "top"}


@dataclass(frozen=True)
class BoxMesh:
    """Uniform cells over the box ``lo .. hi`` (x, y, z), ``cells = (nx, ny, nz)``."""

    lo: tuple[float, float, float]
    hi: tuple[float, float, float]
    cells: tuple[int, int, int]

    @property
    def shape(self) -> tuple[int, int, int]:
        """Cell field shape ``(nz, ny, nx)``."""
        nx, ny, nz = self.cells
        return (nz, ny, nx)

    @property
    def n_cells(self) -> int:
        return int(np.prod(self.cells))

    @property
    def spacing(self) -> np.ndarray:
        """Cell size along x, y, z."""
        return (np.asarray(self.hi, float) - np.asarray(self.lo, float)) / np.asarray(
            self.cells, float)

    @property
    def volume(self) -> float:
        """Cell volume."""
        return float(np.prod(self.spacing))

    @property
    def area(self) -> np.ndarray:
        """Face area normal to x, y, z."""
        s = self.spacing
        return np.array([s[1] * s[2], s[0] * s[2], s[0] * s[1]])

    @property
    def length_scale(self) -> float:
        """KinematicCloud's cellLengthScale, cbrt(V) (KinematicCloud.C 338)."""
        return float(np.cbrt(self.volume))

    def axis(self, d: int) -> int:
        """The array axis of direction ``d`` in a cell field."""
        return 2 - d

    def face_shape(self, d: int) -> tuple[int, int, int]:
        s = list(self.shape)
        s[self.axis(d)] += 1
        return (s[0], s[1], s[2])

    def points(self, d: int) -> np.ndarray:
        """Point coordinates along ``d`` (blockMesh: lo + i (hi - lo)/n)."""
        n = self.cells[d]
        return self.lo[d] + (self.hi[d] - self.lo[d]) * np.arange(n + 1) / n

    def centres(self, d: int) -> np.ndarray:
        """Cell centre coordinates along ``d``."""
        p = self.points(d)
        return 0.5 * (p[:-1] + p[1:])

    def cell_of(self, x: np.ndarray) -> np.ndarray:
        """(ix, iy, iz) of the cells holding positions ``x`` (N, 3), clipped to the box."""
        rel = (np.asarray(x, float) - np.asarray(self.lo)) / self.spacing
        return np.clip(np.floor(rel).astype(np.int64), 0, np.asarray(self.cells) - 1)
