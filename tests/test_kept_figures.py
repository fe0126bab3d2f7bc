"""Figures kept by content hash (dpmval.plotting.kept_figures): drawn once per content of
what they plot, the code that draws them and matplotlib's set-up; handed back only from
bytes that verify. Real matplotlib PNGs; the cache is each test's own (conftest)."""

from __future__ import annotations

import io
import logging
import subprocess
import sys
from pathlib import Path

import matplotlib
import numpy as np
import pytest

from dpmval.cache import ResultCache
from dpmval.plotting import figure_key, kept_figures, pyplot
from dpmval.suites.collisions import draw_figures, figure_spec

CODE = [Path(__file__)]


@pytest.fixture(autouse=True)
def _font_list():
    """matplotlib imported, so its font list exists (a fresh machine's first drawing
    writes it, and keys are only made once it does: figure_key), whichever test runs
    first."""
    pyplot()


class Drawer:
    """A real drawing of one line, counting how often it is drawn."""

    def __init__(self) -> None:
        self.calls = 0

    def __call__(self, spec, arrays):
        self.calls += 1
        plt = pyplot()
        fig, ax = plt.subplots(figsize=(2, 2))
        ax.plot(arrays[0], label=spec["label"])
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=50)
        plt.close(fig)
        return {"line.png": buf.getvalue()}


def test_drawn_once_then_kept_and_redrawn_when_anything_drawn_changes(
        tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    pyplot()  # imported from the start: every key below holds the live settings
    draw = Drawer()
    spec, arrays = {"label": "a"}, [np.linspace(0.0, 1.0, 7)]
    first = kept_figures(spec, arrays, draw, CODE)
    assert draw.calls == 1 and first["line.png"].startswith(b"\x89PNG")
    assert kept_figures(spec, [a.copy() for a in arrays], draw, CODE) == first
    assert draw.calls == 1                                  # the kept copy
    nudged = arrays[0].copy()
    nudged[3] = np.nextafter(nudged[3], 2.0)                # one ulp of one sample
    kept_figures(spec, [nudged], draw, CODE)
    assert draw.calls == 2
    kept_figures({"label": "b"}, arrays, draw, CODE)        # the plain data
    assert draw.calls == 3
    kept_figures(spec, arrays, draw, [*CODE, Path(__file__).with_name("conftest.py")])
    assert draw.calls == 4                                  # the drawing code
    # the set-up it is drawn with: a matplotlibrc a fresh process would read (this one
    # imported matplotlib already, so it draws as before, under another key) ...
    before = figure_key(spec, arrays, CODE)
    (tmp_path / "matplotlibrc").write_text("lines.linewidth: 3\n", encoding="utf-8")
    assert figure_key(spec, arrays, CODE) != before
    assert kept_figures(spec, arrays, draw, CODE) == first and draw.calls == 5
    # ... and the live settings of an imported matplotlib
    with matplotlib.rc_context({"lines.linewidth": 3}):
        assert kept_figures(spec, arrays, draw, CODE) != first
    assert draw.calls == 6
    assert kept_figures(spec, arrays, draw, CODE) == first and draw.calls == 6
    assert len(ResultCache().kept_entries("figures")) == 6


def test_an_entry_that_does_not_verify_is_drawn_again(tmp_path, monkeypatch, caplog):
    monkeypatch.chdir(tmp_path)
    draw = Drawer()
    spec, arrays = {"label": "a"}, [np.arange(4.0)]
    first = kept_figures(spec, arrays, draw, CODE)
    (entry,) = [e.path for e in ResultCache().kept_entries("figures")]
    png = entry / "files" / "line.png"
    blob = bytearray(png.read_bytes())
    blob[-20] ^= 0xFF                                        # same size, other bytes
    png.write_bytes(bytes(blob))
    with caplog.at_level(logging.WARNING):
        again = kept_figures(spec, arrays, draw, CODE)
    assert draw.calls == 2 and again == first
    assert "kept-figures entry" in caplog.text and "does not verify" in caplog.text
    assert kept_figures(spec, arrays, draw, CODE) == first and draw.calls == 2  # kept anew


def test_not_plain_data_has_no_key_and_is_always_drawn(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    draw = Drawer()
    spec = {"label": "a", "odd": np.float64(1.0)}           # a numpy scalar: not plain
    assert figure_key(spec, [np.arange(3.0)], CODE) is None
    kept_figures(spec, [np.arange(3.0)], draw, CODE)
    kept_figures(spec, [np.arange(3.0)], draw, CODE)
    assert draw.calls == 2 and not ResultCache().kept_entries("figures")


def test_the_suite_s_figure_spec_is_plain_data_and_draws_what_it_holds():
    """figure_spec's output has a key (plain data: no numpy scalar slipped into a label
    or a limit), and draw_figures needs nothing but it: two panels of Table 1's kind."""
    t = np.linspace(0.0, 1e-5, 9)
    results = [{"table": 1, "case": n, "backend": "openfoam", "hertz_t_contact_s": 1e-5,
                "parameters": {"cohesion_energy_density": 0.0, "youngs_modulus": e,
                               "dt": 1e-6, "collision_resolution_steps": 6}}
               for n, e in ((1, 1e7), (2, 1e8))]
    curves = {(r["case"], "openfoam"): {"t_s": t, "normal_force_N": np.sin(t * 3e5)}
              for r in results}
    spec, arrays = figure_spec(results, curves)
    assert figure_key(spec, arrays, CODE) is not None
    assert [f["name"] for f in spec] == ["fig5a_no_cohesion.png"]
    assert [p["modulus"] for p in spec[0]["panels"]] == [1e7, 1e8]
    pngs = draw_figures(spec, arrays)
    assert list(pngs) == ["fig5a_no_cohesion.png"]
    assert pngs["fig5a_no_cohesion.png"][:4] == b"\x89PNG"


SCRIPT = """
import io, sys
from pathlib import Path
import numpy as np
from dpmval.plotting import kept_figures, pyplot

def draw(spec, arrays):
    with open(sys.argv[1], "a", encoding="utf-8") as fh:
        fh.write("drawn\\n")
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(2, 2))
    ax.plot(arrays[0])
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=50)
    return {"line.png": buf.getvalue()}

png = kept_figures({"label": "a"}, [np.arange(5.0)], draw, [Path(sys.argv[2])])["line.png"]
sys.stdout.write(png.hex())
"""


def test_a_second_process_takes_the_kept_copy_without_importing_matplotlib(tmp_path):
    """As the suite runs: each command a fresh interpreter, matplotlib not imported when
    the key is made. The first process draws; the second gets the same bytes, drawn by
    nobody (and never imports matplotlib: the check is in the script's own output)."""
    script = tmp_path / "draw.py"
    script.write_text(SCRIPT + "\nsys.stderr.write(str('matplotlib' in sys.modules))\n",
                      encoding="utf-8")
    marks = tmp_path / "marks.txt"
    # matplotlib's font list exists before the first key (on a machine where it does not,
    # the first drawing writes it and keeps nothing: figure_key)
    subprocess.run([sys.executable, "-c", "import matplotlib.font_manager"], check=True,
                   cwd=tmp_path)
    out = [subprocess.run([sys.executable, str(script), str(marks), __file__], check=True,
                          capture_output=True, text=True, encoding="utf-8", cwd=tmp_path)
           for _ in range(2)]
    assert out[0].stdout == out[1].stdout and out[0].stdout.startswith("89504e47")
    assert marks.read_text(encoding="utf-8") == "drawn\n"
    assert [o.stderr.strip().rsplit(maxsplit=1)[-1] for o in out] == ["True", "False"]


def test_two_drawings_of_the_same_data_are_two_entries(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    pyplot()
    one, two = Drawer(), Drawer()

    def other(spec, arrays):  # another drawing of the same inputs
        return two(spec, arrays)

    spec, arrays = {"label": "a"}, [np.arange(3.0)]
    first = kept_figures(spec, arrays, one, CODE)
    assert kept_figures(spec, arrays, other, CODE) == first  # same pixels, drawn again
    assert one.calls == 1 and two.calls == 1
    assert len(ResultCache().kept_entries("figures")) == 2


def test_every_matplotlibrc_that_exists_is_in_the_key(tmp_path, monkeypatch):
    """matplotlib takes ./matplotlibrc before $MATPLOTLIBRC: both count, whichever wins."""
    monkeypatch.chdir(tmp_path)
    pyplot()
    spec, arrays = {"label": "a"}, [np.arange(3.0)]
    (tmp_path / "env.rc").write_text("lines.linewidth: 2\n", encoding="utf-8")
    monkeypatch.setenv("MATPLOTLIBRC", str(tmp_path / "env.rc"))
    (tmp_path / "matplotlibrc").write_text("lines.linewidth: 3\n", encoding="utf-8")
    before = figure_key(spec, arrays, CODE)
    (tmp_path / "matplotlibrc").write_text("lines.linewidth: 9\n", encoding="utf-8")
    assert figure_key(spec, arrays, CODE) != before
    middle = figure_key(spec, arrays, CODE)
    (tmp_path / "env.rc").write_text("lines.linewidth: 4\n", encoding="utf-8")
    assert figure_key(spec, arrays, CODE) != middle


def test_no_key_for_object_arrays_and_nothing_kept_for_no_figure(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert figure_key({"a": 1}, [np.array([1.0, None], dtype=object)], CODE) is None
    assert kept_figures([], [], lambda spec, arrays: {}, CODE) == {}
    assert not ResultCache().kept_entries("figures")  # an entry lists at least one file
