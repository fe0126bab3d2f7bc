"""Inline SVG line plots and a PNG map for the live page, without matplotlib.

The page is rebuilt inside the run (the reducer's thread) every few minutes; matplotlib
would cost ~1 s of CPU and ~60 MB per refresh. These few primitives cost milliseconds,
keep the page one self-contained file (a PNG is a ``data:`` URI) and put every drawn
number in the DOM.
"""

from __future__ import annotations

import base64
import html
import math
import struct
import zlib
from dataclasses import dataclass, field

import numpy as np

COLORS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b")
# matplotlib's viridis at 17 even stops (the report's colour map for solid fraction)
VIRIDIS = ("440154", "48186a", "472d7b", "424086", "3b528b", "33638d", "2c728e", "26828e",
           "21918c", "1fa088", "28ae80", "3fbc73", "5ec962", "84d44b", "addc30", "d8e219",
           "fde725")
_VIRIDIS_RGB = np.array([[int(c[i:i + 2], 16) for i in (0, 2, 4)] for c in VIRIDIS], float)


def esc(text: object) -> str:
    return html.escape(str(text), quote=True)


def fmt(v: float | None, digits: int = 4) -> str:
    """A short number for ticks and tables ('–' when not finite)."""
    if v is None or not math.isfinite(v):
        return "–"
    if v == 0:
        return "0"
    a = abs(v)
    if 1e-3 <= a < 1e5:
        return f"{v:.{digits}g}"
    return f"{v:.{max(digits - 2, 1)}e}"


def nice_ticks(lo: float, hi: float, n: int = 5) -> list[float]:
    if not (math.isfinite(lo) and math.isfinite(hi)) or hi <= lo:
        return [lo] if math.isfinite(lo) else []
    raw = (hi - lo) / n
    mag = 10 ** math.floor(math.log10(raw))
    step = min((m * mag for m in (1, 2, 2.5, 5, 10) if m * mag >= raw), default=10 * mag)
    first = math.ceil(lo / step - 1e-9) * step
    return [round(first + k * step, 12) for k in range(int((hi - first) / step + 1e-9) + 1)]


def log_ticks(lo: float, hi: float) -> list[float]:
    return [10.0 ** k for k in range(math.floor(math.log10(lo)), math.ceil(math.log10(hi)) + 1)
            if lo <= 10.0 ** k <= hi]


def thin(x: np.ndarray, y: np.ndarray, bins: int = 1500
         ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per-bin x, mean, min and max of a long trace (spikes stay visible in the band)."""
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    if len(x) <= bins:
        return x, y, y, y
    edges = np.linspace(0, len(x), bins + 1).astype(int)
    starts = edges[:-1]
    counts = np.diff(edges)
    xm = np.add.reduceat(x, starts) / counts
    ym = np.add.reduceat(y, starts) / counts
    return xm, ym, np.minimum.reduceat(y, starts), np.maximum.reduceat(y, starts)


@dataclass
class Plot:
    """One panel: lines, bands, horizontal lines, shaded x spans, short segments."""

    title: str
    xlabel: str
    ylabel: str
    width: int = 620
    height: int = 250
    logy: bool = False
    ylim: tuple[float, float] | None = None
    xlim: tuple[float, float] | None = None
    pid: str = ""
    _items: list[tuple] = field(default_factory=list)

    def line(self, x, y, label: str = "", color: str = COLORS[0], width: float = 1.3,
             dash: str = "") -> Plot:
        self._items.append(("line", np.asarray(x, float), np.asarray(y, float), label, color,
                            width, dash))
        return self

    def band(self, x, lo, hi, color: str = COLORS[0], label: str = "") -> Plot:
        self._items.append(("band", np.asarray(x, float), np.asarray(lo, float),
                            np.asarray(hi, float), color, label))
        return self

    def hline(self, y: float, label: str = "", color: str = "#000", dash: str = "6 4") -> Plot:
        if y is not None and math.isfinite(y):
            self._items.append(("hline", float(y), label, color, dash))
        return self

    def vspan(self, x0: float, x1: float, label: str = "", color: str = "#e6e6e6") -> Plot:
        self._items.append(("vspan", float(x0), float(x1), label, color))
        return self

    def vline(self, x: float, label: str = "", color: str = "#555", dash: str = "3 3") -> Plot:
        if math.isfinite(x):
            self._items.append(("vline", float(x), label, color, dash))
        return self

    def segments(self, x0s, x1s, ys, label: str = "", color: str = "#d62728") -> Plot:
        self._items.append(("seg", list(x0s), list(x1s), list(ys), label, color))
        return self

    # -- layout ------------------------------------------------------------------------
    def _ranges(self) -> tuple[float, float, float, float]:
        xs, ys = [], []
        for it in self._items:
            if it[0] == "line":
                xs.append(it[1])
                ys.append(it[2])
            elif it[0] == "band":
                xs.append(it[1])
                ys += [it[2], it[3]]
            elif it[0] == "hline":
                ys.append(np.array([it[1]]))
            elif it[0] == "seg":
                ys.append(np.array(it[3], float))
        xa = np.concatenate(xs) if xs else np.zeros(0)
        ya = np.concatenate(ys) if ys else np.zeros(0)
        xa, ya = xa[np.isfinite(xa)], ya[np.isfinite(ya)]
        if self.logy:
            ya = ya[ya > 0]
        x0, x1 = (float(xa.min()), float(xa.max())) if len(xa) else (0.0, 1.0)
        if self.xlim is not None:
            x0, x1 = self.xlim
        if x1 <= x0:
            x1 = x0 + 1.0
        if self.ylim is not None:
            y0, y1 = self.ylim
        elif len(ya):
            y0, y1 = float(ya.min()), float(ya.max())
        else:
            y0, y1 = (1e-3, 1.0) if self.logy else (0.0, 1.0)
        if self.logy:
            y0, y1 = 10 ** math.floor(math.log10(y0)), 10 ** math.ceil(math.log10(y1))
            if y1 <= y0:
                y1 = y0 * 10
        else:
            pad = 0.05 * (y1 - y0) if y1 > y0 else max(abs(y0) * 0.05, 1e-12)
            y0, y1 = y0 - pad, y1 + pad
        return x0, x1, y0, y1

    def render(self) -> str:
        left, right, top, bottom = 64, 12, 26, 40
        w, h = self.width, self.height
        pw, ph = w - left - right, h - top - bottom
        x0, x1, y0, y1 = self._ranges()

        def sx(x):
            return left + (np.asarray(x, float) - x0) / (x1 - x0) * pw

        def sy(y):
            y = np.asarray(y, float)
            if self.logy:
                y = np.log10(np.maximum(y, y0 * 1e-3))
                lo, hi = math.log10(y0), math.log10(y1)
            else:
                lo, hi = y0, y1
            return top + ph - (np.clip(y, lo - 0.05 * (hi - lo), hi + 0.05 * (hi - lo))
                               - lo) / (hi - lo) * ph

        drawn: list[tuple[np.ndarray, np.ndarray]] = []  # pixel points, for the legend

        def pts(x, y):
            ok = np.isfinite(x) & np.isfinite(y)
            if self.logy:
                ok &= y > 0
            px, py = sx(x[ok]), sy(y[ok])
            if 1 < len(px) < 400:  # segments cross the legend between vertices too
                k = np.linspace(0, len(px) - 1, 400)
                drawn.append((np.interp(k, np.arange(len(px)), px),
                              np.interp(k, np.arange(len(py)), py)))
            else:
                drawn.append((px, py))
            return " ".join(f"{a:.1f},{b:.1f}" for a, b in zip(px, py, strict=True))

        out = [f'<svg xmlns="http://www.w3.org/2000/svg" class="plot" id="{esc(self.pid)}" '
               f'width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="sans-serif" '
               f'font-size="11">',
               f'<defs><clipPath id="clip-{esc(self.pid)}"><rect x="{left}" y="{top}" '
               f'width="{pw}" height="{ph}"/></clipPath></defs>',
               f'<text x="{left}" y="16" font-size="12" font-weight="bold">'
               f'{esc(self.title)}</text>']
        legend = []
        body = [f'<g clip-path="url(#clip-{esc(self.pid)})">']
        for it in self._items:
            kind = it[0]
            if kind == "vspan":
                a, b = sx(max(it[1], x0)), sx(min(it[2], x1))
                body.append(f'<rect x="{a:.1f}" y="{top}" width="{max(b - a, 0):.1f}" '
                            f'height="{ph}" fill="{it[4]}"/>')
                legend.append((it[3], it[4], "box"))
        for it in self._items:
            kind = it[0]
            if kind == "band":
                x, lo, hi = it[1], it[2], it[3]
                ok = np.isfinite(lo) & np.isfinite(hi)
                upper = pts(x[ok], hi[ok])
                lower = pts(x[ok][::-1], lo[ok][::-1])
                body.append(f'<polygon points="{upper} {lower}" fill="{it[4]}" '
                            f'fill-opacity="0.25" stroke="none"/>')
                if it[5]:
                    legend.append((it[5], it[4], "box"))
            elif kind == "line":
                dash = f' stroke-dasharray="{it[6]}"' if it[6] else ""
                body.append(f'<polyline points="{pts(it[1], it[2])}" fill="none" '
                            f'stroke="{it[4]}" stroke-width="{it[5]}"{dash}/>')
                if it[3]:
                    legend.append((it[3], it[4], it[6] or "line"))
            elif kind == "hline":
                yy = float(sy(it[1]))
                body.append(f'<line x1="{left}" x2="{left + pw}" y1="{yy:.1f}" y2="{yy:.1f}" '
                            f'stroke="{it[3]}" stroke-dasharray="{it[4]}"/>')
                if it[2]:
                    legend.append((it[2], it[3], it[4]))
            elif kind == "vline":
                xx = float(sx(it[1]))
                body.append(f'<line x1="{xx:.1f}" x2="{xx:.1f}" y1="{top}" y2="{top + ph}" '
                            f'stroke="{it[3]}" stroke-dasharray="{it[4]}"/>')
                if it[2]:
                    legend.append((it[2], it[3], it[4]))
            elif kind == "seg":
                for a, b, y in zip(it[1], it[2], it[3], strict=True):
                    yy = float(sy(y))
                    body.append(f'<line x1="{float(sx(a)):.1f}" x2="{float(sx(b)):.1f}" '
                                f'y1="{yy:.1f}" y2="{yy:.1f}" stroke="{it[5]}" '
                                f'stroke-width="2.5"/>')
                if it[4]:
                    legend.append((it[4], it[5], "line"))
        body.append("</g>")
        out += body
        # axes and ticks
        out.append(f'<rect x="{left}" y="{top}" width="{pw}" height="{ph}" fill="none" '
                   f'stroke="#444"/>')
        for xt in nice_ticks(x0, x1, 6):
            xx = float(sx(xt))
            out.append(f'<line x1="{xx:.1f}" x2="{xx:.1f}" y1="{top + ph}" y2="{top + ph + 4}" '
                       f'stroke="#444"/><text x="{xx:.1f}" y="{top + ph + 15}" '
                       f'text-anchor="middle">{fmt(xt)}</text>')
        yt = log_ticks(y0, y1) if self.logy else nice_ticks(y0, y1, 5)
        for v in yt:
            yy = float(sy(v))
            label = f"1e{round(math.log10(v))}" if self.logy else fmt(v)
            out.append(f'<line x1="{left - 4}" x2="{left}" y1="{yy:.1f}" y2="{yy:.1f}" '
                       f'stroke="#444"/><text x="{left - 6}" y="{yy + 4:.1f}" '
                       f'text-anchor="end">{label}</text>')
        out.append(f'<text x="{left + pw / 2:.0f}" y="{h - 6}" text-anchor="middle">'
                   f'{esc(self.xlabel)}</text>')
        out.append(f'<text transform="translate(13,{top + ph / 2:.0f}) rotate(-90)" '
                   f'text-anchor="middle">{esc(self.ylabel)}</text>')
        # legend in the inside corner the lines cross least (top right on a tie)
        bw = 6 * max((len(lab) for lab, _, _ in legend), default=0) + 34
        bh = 14 * len(legend) + 4
        corners = [(left + pw - 8, top + 12), (left + 8 + bw, top + 12),
                   (left + pw - 8, top + ph - bh + 8), (left + 8 + bw, top + ph - bh + 8)]

        def crowd(corner: tuple[float, float]) -> int:
            cx, cy = corner
            return sum(int(np.sum((px >= cx - bw) & (px <= cx) & (py >= cy - 10)
                                  & (py <= cy - 10 + bh))) for px, py in drawn)

        lx, ly = min(corners, key=crowd)
        for i, (label, color, style) in enumerate(legend):
            y = ly + 14 * i
            out.append(f'<text x="{lx - 26}" y="{y + 4}" text-anchor="end" font-size="10" '
                       f'paint-order="stroke" stroke="#fff" stroke-width="3">{esc(label)}</text>')
            if style == "box":
                out.append(f'<rect x="{lx - 22}" y="{y - 5}" width="20" height="9" '
                           f'fill="{color}" fill-opacity="0.6"/>')
            else:
                dash = f' stroke-dasharray="{style}"' if style != "line" else ""
                out.append(f'<line x1="{lx - 22}" x2="{lx - 2}" y1="{y}" y2="{y}" '
                           f'stroke="{color}" stroke-width="2"{dash}/>')
        out.append("</svg>")
        return "\n".join(out)


# -- the solid-fraction map as an inline PNG ----------------------------------------------

def viridis(values: np.ndarray, vmin: float, vmax: float) -> np.ndarray:
    """RGB uint8 of ``values`` through viridis (linear between the 17 stops)."""
    u = np.clip((np.asarray(values, float) - vmin) / (vmax - vmin), 0, 1)
    u = np.where(np.isfinite(u), u, 0.0)
    pos = u * (len(_VIRIDIS_RGB) - 1)
    i = np.minimum(pos.astype(int), len(_VIRIDIS_RGB) - 2)
    f = (pos - i)[..., None]
    return np.round(_VIRIDIS_RGB[i] * (1 - f) + _VIRIDIS_RGB[i + 1] * f).astype(np.uint8)


def png_bytes(rgb: np.ndarray) -> bytes:
    """A truecolour PNG of an (h, w, 3) uint8 array (zlib + the four chunks PNG needs)."""
    h, w, _ = rgb.shape
    raw = b"".join(b"\x00" + rgb[r].tobytes() for r in range(h))

    def chunk(tag: bytes, data: bytes) -> bytes:
        return (struct.pack(">I", len(data)) + tag + data
                + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF))

    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b""))


def map_svg(plane: np.ndarray, width_mm: float, height_mm: float, title: str,
            vmax: float = 0.65, px_per_cell: int = 5, pid: str = "map") -> str:
    """A (nz, ny) map, bottom row first, as an SVG with an inline PNG and a colour bar."""
    nz, ny = plane.shape
    img = viridis(plane[::-1], 0.0, vmax)
    img = np.repeat(np.repeat(img, px_per_cell, axis=0), px_per_cell, axis=1)
    uri = "data:image/png;base64," + base64.b64encode(png_bytes(img)).decode()
    iw, ih = ny * px_per_cell, nz * px_per_cell
    scale = min(1.0, 420 / ih)
    iw, ih = round(iw * scale), round(ih * scale)
    left, top = 44, 26
    w, h = max(left + iw + 80, round(6.8 * len(title)) + left), top + ih + 36
    out = [f'<svg xmlns="http://www.w3.org/2000/svg" id="{esc(pid)}" width="{w}" '
           f'height="{h}" viewBox="0 0 {w} {h}" font-family="sans-serif" font-size="11">',
           f'<text x="{left}" y="16" font-size="12" font-weight="bold">{esc(title)}</text>',
           f'<image x="{left}" y="{top}" width="{iw}" height="{ih}" '
           f'preserveAspectRatio="none" style="image-rendering:pixelated" href="{uri}"/>',
           f'<rect x="{left}" y="{top}" width="{iw}" height="{ih}" fill="none" stroke="#444"/>']
    for zt in nice_ticks(0, height_mm, 5):
        yy = top + ih - zt / height_mm * ih
        out.append(f'<text x="{left - 5}" y="{yy + 4:.1f}" text-anchor="end">{fmt(zt)}</text>')
    for yt in (-width_mm / 2, 0.0, width_mm / 2):
        xx = left + (yt + width_mm / 2) / width_mm * iw
        out.append(f'<text x="{xx:.1f}" y="{top + ih + 14}" text-anchor="middle">'
                   f'{fmt(yt)}</text>')
    out.append(f'<text x="{left + iw / 2:.0f}" y="{h - 4}" text-anchor="middle">y (mm)</text>')
    out.append(f'<text transform="translate(11,{top + ih / 2:.0f}) rotate(-90)" '
               f'text-anchor="middle">z (mm)</text>')
    # colour bar
    stops = "".join(f'<stop offset="{k / (len(VIRIDIS) - 1):.3f}" stop-color="#{c}"/>'
                    for k, c in enumerate(VIRIDIS))
    bx = left + iw + 14
    out.append(f'<defs><linearGradient id="{esc(pid)}-cb" x1="0" y1="1" x2="0" y2="0">{stops}'
               f'</linearGradient></defs><rect x="{bx}" y="{top}" width="12" height="{ih}" '
               f'fill="url(#{esc(pid)}-cb)" stroke="#444"/>')
    for v in nice_ticks(0, vmax, 5):
        yy = top + ih - v / vmax * ih
        out.append(f'<text x="{bx + 16}" y="{yy + 4:.1f}">{fmt(v)}</text>')
    out.append(f'<text transform="translate({bx + 58},{top + ih / 2:.0f}) rotate(-90)" '
               f'text-anchor="middle">solid fraction</text>')
    out.append("</svg>")
    return "\n".join(out)
