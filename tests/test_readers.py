"""Readers on golden ascii files (hand-written) and on real binary DPMFoam output."""

from __future__ import annotations

import numpy as np

from dpmval.foam import readers
from dpmval.foam.logs import parse_log_lines

from .conftest import DATA


def test_ascii_positions_records():
    xyz, cell = readers.read_positions(DATA / "positions_ascii")
    assert xyz.shape == (3, 3)
    np.testing.assert_allclose(xyz[1], [-0.0015, 0.25, 1e-5])
    assert cell.tolist() == [0, 17, 4]


def test_inline_short_vector_list():
    u = readers.read_cloud_field(DATA / "U_inline")
    np.testing.assert_array_equal(u, [[1, 0, 0], [-1, 0, 0]])


def test_uniform_list():
    ids = readers.read_cloud_field(DATA / "origId_uniform")
    assert ids.dtype.kind == "i" and ids.tolist() == [1, 1, 1, 1]


def test_multiline_scalar_list():
    d = readers.read_cloud_field(DATA / "d_multiline")
    assert d.shape == (12,) and d[-1] == 0.003 and d[0] == 0.0025


def test_vol_field_nonuniform_and_patches():
    field = readers.read_vol_field(DATA / "p_ascii")
    np.testing.assert_allclose(field.internal, [1.5, 2.5, -0.03])
    assert field.patches["top"] == {"type": "fixedValue", "value": 0.0}
    np.testing.assert_allclose(field.patches["bottom"]["value"], [4, 5])
    assert field.patches["frontAndBack"] == {"type": "symmetry"}


def test_log_parser_steps():
    lines = """Courant Number mean: 0.01 max: 0.2
Time = 2e-05

Solving 3-D cloud kinematicCloud
    3 move-collide subCycles
Cloud: kinematicCloud
    Current number of parcels       = 24750
    Current mass in system          = 0.511478
    Linear momentum                 = (-1e-4 2e-5 -8e-5)
   |Linear momentum|                = 0.000173916
    Linear kinetic energy           = 1.45541e-06
    Rotational kinetic energy       = 0
GAMG:  Solving for p, Initial residual = 0.7, Final residual = 0.002, No Iterations 2
time step continuity errors : sum local = 6.6e-05, global = -9.4e-09, cumulative = 2.2e-05
ExecutionTime = 2.09 s  ClockTime = 2 s

Courant Number mean: 0.02 max: 0.3
Time = 4e-05
ExecutionTime = 2.5 s  ClockTime = 3 s
""".splitlines()
    rows = list(parse_log_lines(lines))
    assert [r["time"] for r in rows] == [2e-5, 4e-5]
    assert rows[0]["courant_max"] == 0.2 and rows[1]["courant_max"] == 0.3
    assert rows[0]["subcycles"] == 3 and rows[0]["n_parcels"] == 24750
    assert rows[0]["momentum_y"] == 2e-5 and rows[0]["p_iters"] == 2
    assert rows[1]["execution_s"] == 2.5
