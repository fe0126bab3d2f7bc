"""The bed's cost model: pair work from the cell occupancy, perf's report grouped, and the
fit read from a real DPMFoam bed case's own log and reduced store."""

from __future__ import annotations

import gzip
import itertools
import json

import numpy as np
import pytest

from dpmval.bench.bed_cost import fit_case, lines
from dpmval.bench.bed_profile import group_shares, parse_report
from dpmval.cli import main
from dpmval.metrics.collision_cost import contact_time_min, pair_work, sub_cycles_per_second
from dpmval.physics import pair_e_star


def _brute_force(counts, nx, ny, nz, owner_of_y=None):
    """The pair search as PairCollision.C loops it, cell by cell (the reference)."""
    idx = lambda x, y, z: x + nx * (y + ny * z)  # noqa: E731 - blockMesh order
    rank = (lambda y: 0) if owner_of_y is None else (lambda y: owner_of_y[y])
    n_ranks = 1 if owner_of_y is None else max(owner_of_y) + 1
    pairs = np.zeros(n_ranks)
    for z, y, x in itertools.product(range(nz), range(ny), range(nx)):
        i = idx(x, y, z)
        pairs[rank(y)] += counts[i] * (counts[i] - 1) / 2
        for dz, dy, dx in itertools.product((-1, 0, 1), repeat=3):
            X, Y, Z = x + dx, y + dy, z + dz
            if 0 <= X < nx and 0 <= Y < ny and 0 <= Z < nz and idx(X, Y, Z) > i:
                pc = counts[i] * counts[idx(X, Y, Z)]
                pairs[rank(y)] += pc
                if rank(Y) != rank(y):  # evaluated on both sides (real vs referred)
                    pairs[rank(Y)] += pc
    return pairs


def test_pair_work_matches_the_solvers_loop():
    rng = np.random.default_rng(7)
    nx, ny, nz = 2, 6, 5
    counts = rng.integers(0, 6, nx * ny * nz)
    one = pair_work(counts, (nx, ny, nz))
    assert len(one) == 1 and one[0].particles == counts.sum()
    assert one[0].pairs == pytest.approx(_brute_force(counts, nx, ny, nz)[0])
    owner = [0, 0, 0, 1, 1, 1]
    two = pair_work(counts, (nx, ny, nz), np.array(owner))
    np.testing.assert_allclose([w.pairs for w in two], _brute_force(counts, nx, ny, nz, owner))
    assert sum(w.particles for w in two) == counts.sum()


def test_sub_cycle_rule_is_dpmfoams():
    """The reference runs' settings (E 1e7, nu 0.35, d 2.5 mm, CRS 6) at a 2.2 m/s fastest
    particle: tau ~2.2e-5 s, so dt 5e-5 takes 3 sub-cycles (as every step of the 1.5 Umf
    run's log says) and wastes a third of them against the 1/tau floor."""
    tau = contact_time_min(radius_eff=0.0025 / 4, density=2526.0,
                           e_star=pair_e_star(1e7, 0.35), speed_max=2.2,
                           resolution_steps=6)
    assert 2.0e-5 < tau < 2.4e-5
    assert np.ceil(5e-5 / tau) == 3
    assert sub_cycles_per_second(5e-5, tau) == pytest.approx(60000)
    assert sub_cycles_per_second(4 * tau, tau) == pytest.approx(1 / tau)


PERF = """\
# Samples: 928  of event 'cpu-clock:pppH'
    24.68%  [.] Foam::particle::position                                  -      -
    21.23%  [.] Foam::tetIndices::faceTriIs                               -      -
    11.85%  [.] Foam::PairSpringSliderDashpot<Foam::CollidingCloud<X> >::evaluatePair   -  -
     1.94%  [.] opal_progress                                             -      -
     1.40%  [.] Foam::particle::trackToStationaryTri                      -      -
     0.32%  [.] Foam::GaussSeidelSmoother::smooth                         -      -
     0.30%  [k] irqentry_exit_to_user_mode                                -      -
"""


def test_perf_report_grouped_by_what_the_functions_do():
    rows = parse_report(PERF)
    assert rows[0] == (24.68, "Foam::particle::position")
    shares = group_shares(rows)
    assert shares["position from barycentric coordinates"] == pytest.approx(45.91)
    assert shares["pair contact model"] == pytest.approx(11.85)
    assert shares["MPI"] == pytest.approx(1.94)
    assert shares["tracking through the mesh"] == pytest.approx(1.40)
    assert shares["gas solve"] == pytest.approx(0.32)
    assert shares["other"] == pytest.approx(0.30)


SMALL = ["--set", "width=0.03", "--set", "depth=0.005", "--set", "height=0.1",
         "--set", "cells_width=6", "--set", "cells_depth=1", "--set", "cells_height=20",
         "--set", "n_particles=200", "--set", "bed_height=0.05", "--set", "dt=5e-5",
         "--set", "write_interval=0.001", "--set", "particle_store_interval=0.001",
         "--set", "youngs_modulus=1e7", "--set", "wall_youngs_modulus=1e7",
         "--np", "1", "--no-progress"]


@pytest.mark.solver
def test_bed_cost_reads_a_real_cases_log_and_occupancy(tmp_path, capsys):
    out = tmp_path / "small"
    assert main(["bed", "--profile", "smoke", "--out", str(out), *SMALL,
                 "--set", "end_time=0.006", "--set", "segment_time=0.003"]) == 0
    case = out / "u2umf" / "case"
    fit = fit_case(case)
    # both segments' logs (the first gzipped in reduced/logs) and every snapshot but the
    # last (no steps after it)
    assert [round(p["time"], 6) for p in fit["points"]] == [0.001, 0.002, 0.003, 0.004, 0.005]
    logs = [gzip.open(p, "rt").read() for p in (case / "reduced" / "logs").glob("*.gz")]
    logs.append((case / "log.DPMFoam").read_text(encoding="utf-8"))
    log_sub = {float(line.split()[0]) for text in logs for line in text.splitlines()
               if "move-collide" in line}  # a step of one sub-cycle prints no line
    assert {p["subcycles"] for p in fit["points"]} <= log_sub | {1.0}
    # the pairs come from the snapshot's counts, i.e. the particles the solver holds
    snap = np.load(case / "reduced" / "snap" / "0.003.npz")
    params = json.loads((case / "case.json").read_text(encoding="utf-8"))["parameters"]
    assert snap["count"].sum() == params["n_particles"]
    p3 = next(p for p in fit["points"] if round(p["time"], 6) == 0.003)
    assert p3["pairs"] == pytest.approx(_brute_force(snap["count"], 1, 6, 20)[0])
    assert p3["sub_cpu_s"] > 0 and fit["pair_cost_s"] > 0
    text = "\n".join(lines(fit))
    assert "5 snapshot intervals of 0.001 s" in text and "ns per pair evaluation" in text
    # the command line prints the same lines
    assert main(["bench", "bed-cost", "--case", str(case), "--out", str(tmp_path / "b")]) == 0
    assert "ns per pair evaluation" in capsys.readouterr().out
