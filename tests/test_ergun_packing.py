"""The random packing the paper-bed Ergun points start from (refdem's random pour), its
cache key, and the pure pieces of the paper-bed balance: the wall-column flow split and
the fluidized window's momentum correction. Worked values, no solver (~30 s)."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from dpmval.manifest import CorruptData, write_manifest
from dpmval.metrics import ergun as em
from dpmval.refdem import packing as rp
from dpmval.refdem import packing_store as ps
from dpmval.suites import ergun_points as es

D = 2.5e-3
# a small slice of the paper's bed: its 15 mm (6 d) depth, 20 mm wide, ~30 mm deep bed
BOX = ((-0.0075, -0.01, 0.0), (0.0075, 0.01, 0.2))
AREA = 0.015 * 0.02


@pytest.fixture(scope="module")
def pours():
    """The same 600 spheres (paper material, mu = 0.1) settled from the quick profile's
    random start and from refdem's stock jittered lattice."""
    kw = dict(n=600, d=D, rho=2526.0, box_min=BOX[0], box_max=BOX[1], E=1e8, mu=0.1,
              wall_mu=0.09)
    rand = rp.settle_packing(**kw, **es.PROFILES["quick"].settle)
    latt = rp.settle_packing(**kw)
    return rand, latt


def test_random_loose_start_is_random_and_overlap_free():
    x = rp.random_loose(3000, D, BOX[0], BOX[1], 0.25, rng=np.random.default_rng(1))
    d_min = min(np.linalg.norm(x[i] - np.delete(x, i, 0), axis=1).min() for i in range(0, 3000, 97))
    assert d_min >= D
    lo, hi = np.array(BOX[0]) + D / 2, np.array(BOX[1]) - D / 2
    assert np.all(x[:, :2] >= lo[:2]) and np.all(x[:, :2] <= hi[:2]) and x[:, 2].min() >= D / 2
    # filled uniformly to the height holding it at 0.25: every fifth of it holds ~a fifth
    top = 3000 * em.sphere_volume(D) / (AREA * 0.25)
    counts = np.histogram(x[:, 2], bins=5, range=(0, top))[0]
    assert counts.min() > 0.15 * 3000 and counts.max() < 0.25 * 3000
    with pytest.raises(Exception, match="start_fraction"):
        rp.random_loose(10, D, BOX[0], BOX[1], 0.5)


def test_random_pour_has_no_lattice_and_a_random_packings_solid_fraction(pours):
    """Bond order Q6 (fcc 0.575, bcc 0.511, random -> 0): the stock lattice start keeps its
    crystal through the compaction, the random pour does not. Its contact numbers spread
    like a frictional random packing's (rattlers with < 3 contacts, mean ~5); its bulk
    solid fraction lies in the random-packing range (random loose 0.55 .. random close
    0.64; this slice, 8 d x 6 d between walls, is at the loose end: wall layers)."""
    rand, latt = pours
    q_rand, q_latt = em.bond_order(rand, D), em.bond_order(latt, D)
    print(f"\nQ6: random pour {q_rand:.3f}, lattice start {q_latt:.3f}")
    assert q_latt > 0.4 and q_rand < 0.2
    z = em.coordination(rand, D)
    s = em.packing_summary(rand, D, AREA, 0.15)
    print(f"random pour: {s}")
    assert 4.0 < z.mean() < 6.5 and z.std() > 1.0 and np.mean(z < 3) > 0.02
    assert 0.54 < s["solid_fraction_bulk"] < 0.64
    assert s["q6"] == pytest.approx(q_rand)


def test_bond_order_of_an_fcc_crystal():
    g = np.arange(5)
    base = np.array([[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]])
    x = (np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 1, 3) + base).reshape(-1, 3)
    x = x * math.sqrt(2) * D  # nearest neighbours 1 d apart
    assert em.bond_order(x, D) == pytest.approx(0.5745, abs=2e-3)
    assert em.coordination(x, D).max() == 12


def _py_tree(src: Path, dst: Path) -> Path:
    """A copy of the package's .py files (nothing else: the data folders are large)."""
    shutil.copytree(src, dst, ignore=lambda d, names: [
        n for n in names if n == "__pycache__" or not (n.endswith(".py") or Path(d, n).is_dir())])
    return dst


def test_packing_key_covers_every_module_the_settle_imports(monkeypatch, tmp_path):
    """settle_packing's damping comes from dpmval.physics (restitution -> alpha) and its
    integrator compiles physics' sub-cycle rule: a change to any module the settle
    imports, transitively, must change the packing's key, as a change to refdem's own
    source does; a module it does not import must not; and a new import is covered
    without a list to keep up to date."""
    from dpmval.refdem import sources

    kw = {"n": 10, "d": D}
    k0 = ps.packing_key(kw)
    assert ps.packing_key({**kw, "start": "random"}) != k0
    names = {p.relative_to(sources.PACKAGE_ROOT).as_posix() for p in ps.settle_sources()}
    # what the settle runs through, found from the imports; not the collision backend
    assert {"refdem/packing.py", "refdem/integrate.py", "refdem/contact.py", "refdem/cells.py",
            "physics/__init__.py", "physics/contact.py"} <= names
    assert not names & {"execution/refdem.py", "refdem/pour.py", "refdem/verify.py",
                        "scenes/collision/params.py", "scenes/collision/scene.py",
                        "refdem/packing_store.py", "cache.py"}  # storing is not settling
    copy = _py_tree(sources.PACKAGE_ROOT, tmp_path / "dpmval")
    monkeypatch.setattr(sources, "PACKAGE_ROOT", copy)
    assert ps.packing_key(kw) == k0  # the same sources give the same key

    def edited(rel: str, text: bytes = b"\n# changed\n") -> str:
        path = copy / rel
        old = path.read_bytes()
        path.write_bytes(old + text)
        try:
            return ps.packing_key(kw)
        finally:
            path.write_bytes(old)

    for rel in ("physics/contact.py", "refdem/cells.py", "refdem/packing.py"):
        assert edited(rel) != k0, rel
    assert edited("refdem/pour.py") == k0  # not imported by the settle
    # a new dependency (here: outdir.py) is covered as soon as it is imported
    (copy / "refdem" / "integrate.py").write_bytes(
        (copy / "refdem" / "integrate.py").read_bytes() + b"\nfrom dpmval import outdir\n")
    k1 = ps.packing_key(kw)
    assert k1 != k0 and edited("outdir.py") != k1


def test_a_stored_packing_is_returned_only_when_it_verifies(monkeypatch, tmp_path):
    """The local cache, then the package's shipped packings: an entry whose positions no
    longer hash to its recorded digest (or that has none) is settled anew, never
    returned; a shipped one is found by a cache that has never seen it."""
    kw = {"n": 4, "d": D}
    key = ps.packing_key(kw)
    calls = []

    def fake_settle(**kwargs):
        calls.append(kwargs)
        return np.array([[0.0, 0.0, 0.5 * D + 1e-3 * i] for i in range(4)])

    monkeypatch.setattr(ps, "settle_packing", fake_settle)
    monkeypatch.setattr(ps, "packing_fraction", lambda *a, **k: 0.6)
    cache = tmp_path / "cache"
    kwargs = dict(kw, box_min=(0, 0, 0), box_max=(1, 1, 1))
    key = ps.packing_key(kwargs)
    x, rec = ps.cached_settle_packing(cache_dir=cache, **kwargs)
    assert not rec["cached"] and len(calls) == 1
    x2, rec2 = ps.cached_settle_packing(cache_dir=cache, **kwargs)
    assert rec2["cached"] and len(calls) == 1 and np.array_equal(x, x2)
    # tampered positions: not returned
    np.save(cache / "packings" / f"{key}.npy", x + 1e-9)
    ps.cached_settle_packing(cache_dir=cache, **kwargs)
    assert len(calls) == 2
    # shipped: a fresh cache finds it; a tampered shipped one is settled anew
    shipped = tmp_path / "shipped"
    monkeypatch.setattr(ps, "shipped_dir", lambda: shipped)
    ps.ship_packing(key, cache_dir=cache, dest=shipped)
    x3, rec3 = ps.cached_settle_packing(cache_dir=tmp_path / "fresh", **kwargs)
    assert rec3["cached"] and rec3["source"] == "shipped" and np.array_equal(x3, x)
    assert len(calls) == 2
    # a shipped packing that does not match its manifest is refused, naming the file,
    # never read and never settled over in silence (the checkout is damaged)
    assert ps.shipped_problems(key, shipped) == []
    good = (shipped / f"{key}.npz").read_bytes()
    np.savez_compressed(shipped / f"{key}.npz", x=x * 2)
    with pytest.raises(CorruptData, match=rf"{key}\.npz: .*(bytes|SHA-256)"):
        ps.cached_settle_packing(cache_dir=tmp_path / "fresh2", **kwargs)
    (shipped / f"{key}.npz").write_bytes(good[: len(good) // 2])
    with pytest.raises(CorruptData, match=rf"{key}\.npz: truncated \({len(good) // 2} bytes"):
        ps.cached_settle_packing(cache_dir=tmp_path / "fresh2", **kwargs)
    (shipped / f"{key}.npz").write_bytes(good)
    ps.manifest_of(key, shipped).unlink()
    with pytest.raises(CorruptData, match=r"manifest\.json: missing"):
        ps.cached_settle_packing(cache_dir=tmp_path / "fresh2", **kwargs)
    assert len(calls) == 2
    # a packing shipped before manifests: sealed once its positions hash to their digest
    assert ps.seal_shipped(key, shipped) and not ps.seal_shipped(key, shipped)
    assert ps.cached_settle_packing(cache_dir=tmp_path / "fresh3", **kwargs)[1]["cached"]
    # positions that do not hash to their digest (under a manifest written for them):
    # settled anew, as a local entry is
    (shipped / f"{key}.npz").unlink()
    np.savez_compressed(shipped / f"{key}.npz", x=x * 2)
    ps.manifest_of(key, shipped).unlink()
    with pytest.raises(CorruptData, match="do not hash to the digest"):
        ps.seal_shipped(key, shipped)
    write_manifest(ps.manifest_of(key, shipped), shipped, [f"{key}.npz", f"{key}.json"])
    ps.cached_settle_packing(cache_dir=tmp_path / "fresh4", **kwargs)
    assert len(calls) == 3


def test_the_ergun_suite_refuses_a_damaged_shipped_packing(tmp_path, monkeypatch, capsys):
    """A checkout whose shipped packing is cut short: `dpmval ergun` stops in one line
    naming the file (exit 3) before anything is settled, rendered or run."""
    from dpmval.cli import main

    shipped = tmp_path / "packings"
    shutil.copytree(ps.shipped_dir(), shipped)
    monkeypatch.setattr(ps, "shipped_dir", lambda: shipped)
    monkeypatch.setattr(ps, "settle_packing",
                        lambda **kw: pytest.fail("settled over a damaged shipped packing"))
    npz = shipped / f"{ps.packing_key(_quick_settle_inputs())}.npz"
    size = npz.stat().st_size
    _cut = size // 2
    npz.write_bytes(npz.read_bytes()[:_cut])
    out = tmp_path / "ergun"
    assert main(["ergun", "--profile", "quick", "--out", str(out)]) == 3
    lines = [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("dpmval: ")]
    assert lines == [f"dpmval: CorruptData: {npz}: truncated ({_cut} bytes, the manifest "
                     f"says {size}); nothing was run; restore the shipped packing (git "
                     f"checkout -- {shipped}) or delete {shipped}/{npz.stem}.* to settle it "
                     "anew (minutes)"]
    assert not list(out.rglob("log.*")) and not list(out.rglob("*.csv"))


def _quick_settle_inputs() -> dict:
    from dpmval.scenes.ergun.scene import settle_call

    prof = es.PROFILES["quick"]
    return settle_call(prof.bed, prof.settle, prof.packing_box)


def test_the_shipped_packings_verify_and_one_is_the_quick_ergun_beds():
    """Every packing in the package hashes to its digest, and the quick Ergun sweep's
    (the paper bed's random pour) is among them: a bare clone does not settle for minutes."""
    from dpmval.scenes.ergun.scene import settle_call

    shipped = sorted(ps.shipped_dir().glob("*.npz"))
    assert shipped
    for path in shipped:
        key = path.stem
        with np.load(path) as z:
            x = z["x"]
        meta = json.loads(path.with_suffix(".json").read_text(encoding="utf-8"))
        assert meta["key"] == key and meta["sha256"] == ps.positions_digest(x)
        assert ps.shipped_problems(key) == []  # its manifest: both files, size and SHA-256
    prof = es.PROFILES["quick"]
    inputs = settle_call(prof.bed, prof.settle, prof.packing_box)
    assert prof.packing_box == "walls"
    assert ps.packing_key(inputs) in {path.stem for path in shipped}


def test_jit_cache_folder_follows_the_compiled_sources(monkeypatch, tmp_path):
    """numba keys its cache by each file's own timestamp, yet compiles physics' sub-cycle
    rule and contact.py's laws into the integrator: refdem's JIT cache folder is named
    after every source the jitted modules run through, so an edit to physics compiles
    afresh (a settle cannot run a stale kernel under a fresh packing key)."""
    from dpmval.refdem import sources
    from dpmval.refdem.jit import jit_cache_dir

    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    d0 = jit_cache_dir()
    copy = _py_tree(sources.PACKAGE_ROOT, tmp_path / "dpmval")
    monkeypatch.setattr(sources, "PACKAGE_ROOT", copy)
    assert jit_cache_dir() == d0
    path = copy / "physics" / "contact.py"
    path.write_bytes(path.read_bytes() + b"\n# changed\n")
    assert jit_cache_dir() != d0
    assert jit_cache_dir().parent == d0.parent


def test_flow_split_wall_columns_against_core():
    # 2 layers x 4 columns x 1 deep: wall columns alpha 0.5 at 0.6 m/s, core 0.4 at 0.4
    alpha = np.array([[[0.5], [0.4], [0.4], [0.5]]] * 2)
    uz = np.array([[[0.6], [0.4], [0.4], [0.6]]] * 2)
    f = em.flow_split(alpha, uz, 0, 2, u_inlet=0.23)
    assert f.wall == pytest.approx(0.30) and f.core == pytest.approx(0.16)
    assert f.wall_over_core == pytest.approx(0.30 / 0.16)
    assert f.layer_mean == pytest.approx(0.23)
    assert (f.alpha_wall, f.alpha_core) == pytest.approx((0.5, 0.4))
    with pytest.raises(ValueError):
        em.flow_split(alpha[:, :2], uz[:, :2], 0, 2, 0.2)


def test_window_balance_removes_the_momentum_change():
    """A bed accelerating upwards: Δp A = W + dP/dt, so the window mean exceeds the
    weight by exactly the momentum change per area and time; batch-means SEM of white
    noise ~ std / sqrt(n)."""
    rng = np.random.default_rng(0)
    area, weight, rate = 2.25e-3, 2230.0, 0.9      # dP/dt [N]: 400 Pa over the area
    t = np.arange(0, 1, 1e-4)
    dp = weight + rate / area + rng.normal(0, 50, len(t))
    tm = np.arange(0, 1.0001, 0.01)
    b = em.window_balance(t, dp, tm, rate * tm, area, weight, 0.5, 0.9)
    assert b.dp_inertia == pytest.approx(400.0, rel=1e-9)
    assert b.dp_corrected == pytest.approx(weight, abs=5)
    assert b.dp_over_weight == pytest.approx((weight + 400) / weight, abs=3e-3)
    assert b.dp_sem == pytest.approx(50 / math.sqrt(b.n), rel=0.6)
    assert math.isnan(b.dp_corrected_sem)  # 0.4 s: shorter than a decided window (3 s)
    nan = em.window_balance(t, dp, tm[:50], rate * tm[:50], area, weight, 0.5, 0.9)
    assert math.isnan(nan.dp_inertia) and math.isnan(nan.dp_corrected)
    with pytest.raises(ValueError):
        em.window_balance(t, dp, tm, tm, area, weight, 0.5, 0.5001)


def test_corrected_sem_removes_the_eruptions_a_raw_sem_sees():
    """A bed whose Δp swings with its momentum (Δp A = W + dP/dt at every instant, a
    1.3 s cycle, ±30 % of W, so a 0.5 s batch holds part of a cycle): the raw batch
    means carry the swings, the corrected ones only the white noise; the verdict follows
    the corrected SEM, and a window shorter than 3 s is not decided."""
    rng = np.random.default_rng(1)
    area, weight, period = 2.25e-3, 2230.0, 1.3
    t = np.arange(0, 5, 1e-3)
    pz = 0.3 * weight * area * period / (2 * math.pi) * np.sin(2 * math.pi * t / period)
    dp = weight + np.gradient(pz, t) / area + rng.normal(0, 20, len(t))
    b = em.window_balance(t, dp, t, pz, area, weight, 0.1, 4.9)
    assert b.sem_over_weight > 0.01
    assert b.corrected_sem_over_weight < 0.2 * b.sem_over_weight
    assert b.dp_corrected_over_weight == pytest.approx(1.0, abs=3e-3)
    assert em.window_verdict(b.dp_corrected_over_weight, b.corrected_sem_over_weight,
                             0.03)[0] == "pass"
    assert em.window_verdict(1.0, 0.05, 0.03)[0] == "n/a"
    assert em.window_verdict(1.05, 0.01, 0.03)[0] == "fail"
    short = em.window_balance(t, dp, t, pz, area, weight, 0.1, 2.0)
    assert math.isnan(short.corrected_sem_over_weight)
    assert em.window_verdict(short.dp_corrected_over_weight,
                             short.corrected_sem_over_weight, 0.03)[0] == "n/a"
    uncovered = em.window_balance(t, dp, t[t < 2.5], pz[t < 2.5], area, weight, 0.1, 4.9)
    assert math.isnan(uncovered.corrected_sem_over_weight)
