"""Small PNG plots without matplotlib: a numpy rasteriser and a zlib + struct PNG codec (bpy-free).

Every plot function returns an RGBA uint8 array (height x width x 4, row 0 at the top) that
:func:`write_png` saves and Blender can load into an image (flip rows for ``Image.pixels``).
Drawing is anti-aliased by pixel coverage (distance to the segment); text uses a built-in
5 x 7 bitmap font (upper case, digits, a few signs).

- :func:`line_plot`: curves with optional SD bands, point markers and horizontal guides;
- :func:`bar_plot`: grouped bars with optional error bars;
- :func:`dendrogram_plot`: the U-links of ``scipy.cluster.hierarchy.dendrogram(no_plot=True)``;
- :func:`study_figures`: the Study panel's pictures from a ``study.analyse`` result.
"""

import math
import struct
import zlib

import numpy as np

from ..errors import SynergistError

PALETTE = [(0.12, 0.47, 0.71), (0.84, 0.15, 0.16), (0.17, 0.63, 0.17), (1.0, 0.50, 0.05),
           (0.58, 0.40, 0.74), (0.55, 0.34, 0.29), (0.89, 0.47, 0.76), (0.50, 0.50, 0.50),
           (0.74, 0.74, 0.13), (0.09, 0.75, 0.81)]
INK = (0.15, 0.15, 0.15)
GRID = (0.90, 0.90, 0.90)

# 5 x 7 glyphs, one hex byte per row (bit 4 = left column).
_FONT_HEX = {
    "0": "0E1113151911 0E", "1": "040C040404040E", "2": "0E1101020408 1F", "3": "1F0204020111 0E",
    "4": "02060A121F0202", "5": "1F101E010111 0E", "6": "060810 1E11110E", "7": "1F010204080808",
    "8": "0E11110E11110E", "9": "0E11110F01020C", "A": "0E1111111F1111", "B": "1E11111E11111E",
    "C": "0E111010101 10E", "D": "1C121111 11121C", "E": "1F10101E10101F", "F": "1F10101E101010",
    "G": "0E111017111 10F", "H": "1111111F111111", "I": "0E04040404040E", "J": "07020202 02120C",
    "K": "11121418141211", "L": "1010101010101F", "M": "111B1515111111", "N": "11111915131111",
    "O": "0E11111111110E", "P": "1E11111E101010", "Q": "0E111111151 20D", "R": "1E11111E141211",
    "S": "0F10100E01011E", "T": "1F040404040404", "U": "1111111111110E", "V": "1111111111 0A04",
    "W": "11111115151 50A", "X": "11110A040A1111", "Y": "1111110A040404", "Z": "1F01020408101F",
    ".": "0000000000 0C0C", ",": "00000000 0C0408", "-": "0000001F000000", "+": "0004041F040400",
    ":": "000C0C000C0C00", "/": "00010204081000", "(": "02040808080402", ")": "08040202020408",
    "%": "18190204081303", "=": "00001F001F0000", "_": "0000000000001F", "^": "040A1100000000",
    "*": "0004150E150400", "'": "0C040800000000", " ": "00000000000000", "<": "02040810080402",
    ">": "08040201020408", "|": "04040404040404", "[": "0E08080808080E", "]": "0E02020202020E",
}
_FONT = {}
for _ch, _hex in _FONT_HEX.items():
    _rows = bytes.fromhex(_hex.replace(" ", ""))
    _FONT[_ch] = np.array([[(r >> (4 - c)) & 1 for c in range(5)] for r in _rows], dtype=float)


# --- PNG codec -----------------------------------------------------------------------------

def encode_png(rgba):
    """PNG bytes of an RGBA uint8 array (8-bit, colour type 6, filter 0 on every row)."""
    a = np.ascontiguousarray(rgba)
    if a.dtype != np.uint8 or a.ndim != 3 or a.shape[2] != 4:
        raise SynergistError(f"encode_png: need an H x W x 4 uint8 array, got {a.dtype} {a.shape}")
    h, w = a.shape[:2]
    raw = np.hstack([np.zeros((h, 1), np.uint8), a.reshape(h, w * 4)]).tobytes()

    def chunk(tag, data):
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data))

    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 6, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b""))


def write_png(path, rgba):
    """Write an RGBA uint8 array as a PNG file; returns the path as str."""
    with open(path, "wb") as handle:
        handle.write(encode_png(rgba))
    return str(path)


def blender_pixels(rgba):
    """An RGBA uint8 array as the flat float32 list ``bpy.types.Image.pixels`` takes (rows
    bottom-up, values 0..1): ``image.pixels.foreach_set(blender_pixels(rgba))``."""
    return (np.ascontiguousarray(rgba[::-1], dtype=np.float32) / 255.0).ravel()


def read_png(path):
    """Read back a PNG written by :func:`write_png` (8-bit RGBA, filter 0) as an array."""
    with open(path, "rb") as handle:
        data = handle.read()
    if data[:8] != b"\x89PNG\r\n\x1a\n":
        raise SynergistError(f"{path}: not a PNG file")
    pos, idat, size = 8, b"", None
    while pos < len(data):
        (n,) = struct.unpack(">I", data[pos:pos + 4])
        tag, body = data[pos + 4:pos + 8], data[pos + 8:pos + 8 + n]
        if struct.unpack(">I", data[pos + 8 + n:pos + 12 + n])[0] != zlib.crc32(tag + body):
            raise SynergistError(f"{path}: bad CRC in chunk {tag!r}")
        if tag == b"IHDR":
            size = struct.unpack(">IIBBBBB", body)
        elif tag == b"IDAT":
            idat += body
        pos += 12 + n
    w, h, depth, ctype = size[0], size[1], size[2], size[3]
    if (depth, ctype) != (8, 6):
        raise SynergistError(f"{path}: only 8-bit RGBA PNGs are read (depth {depth}, type {ctype})")
    rows = np.frombuffer(zlib.decompress(idat), np.uint8).reshape(h, w * 4 + 1)
    if np.any(rows[:, 0] != 0):
        raise SynergistError(f"{path}: only filter type 0 is read")
    return rows[:, 1:].reshape(h, w, 4).copy()


# --- rasteriser ----------------------------------------------------------------------------

class Canvas:
    """An RGB float image (white) with coverage-blended primitives; pixel (x, y), y down."""

    def __init__(self, width, height):
        self.w, self.h = int(width), int(height)
        self.img = np.ones((self.h, self.w, 3))

    def _blend(self, ys, xs, cover, color, alpha=1.0):
        a = (np.clip(cover, 0.0, 1.0) * alpha)[..., None]
        self.img[ys, xs] = self.img[ys, xs] * (1 - a) + np.asarray(color) * a

    def segment(self, x0, y0, x1, y1, color, width=1.5):
        r = width / 2.0 + 1.0
        xa, xb = int(max(0, math.floor(min(x0, x1) - r))), int(min(self.w, math.ceil(max(x0, x1) + r) + 1))
        ya, yb = int(max(0, math.floor(min(y0, y1) - r))), int(min(self.h, math.ceil(max(y0, y1) + r) + 1))
        if xa >= xb or ya >= yb:
            return
        py, px = np.mgrid[ya:yb, xa:xb].astype(float)
        dx, dy = x1 - x0, y1 - y0
        L2 = dx * dx + dy * dy
        t = np.clip(((px - x0) * dx + (py - y0) * dy) / L2, 0, 1) if L2 > 0 else 0.0
        d = np.hypot(px - (x0 + t * dx), py - (y0 + t * dy))
        self._blend(slice(ya, yb), slice(xa, xb), width / 2.0 + 0.5 - d, color)

    def polyline(self, xs, ys, color, width=1.5):
        for i in range(len(xs) - 1):
            if np.isfinite([xs[i], ys[i], xs[i + 1], ys[i + 1]]).all():
                self.segment(xs[i], ys[i], xs[i + 1], ys[i + 1], color, width)

    def rect(self, x0, y0, x1, y1, color, alpha=1.0):
        xa, xb = sorted((x0, x1))
        ya, yb = sorted((y0, y1))
        xa, ya = int(max(0, round(xa))), int(max(0, round(ya)))
        xb, yb = int(min(self.w, round(xb))), int(min(self.h, round(yb)))
        if xa < xb and ya < yb:
            self._blend(slice(ya, yb), slice(xa, xb), np.ones((yb - ya, xb - xa)), color, alpha)

    def disc(self, x, y, radius, color):
        xa, xb = int(max(0, x - radius - 1)), int(min(self.w, x + radius + 2))
        ya, yb = int(max(0, y - radius - 1)), int(min(self.h, y + radius + 2))
        if xa < xb and ya < yb:
            py, px = np.mgrid[ya:yb, xa:xb].astype(float)
            self._blend(slice(ya, yb), slice(xa, xb), radius + 0.5 - np.hypot(px - x, py - y), color)

    def band(self, xs, lo, hi, color, alpha=0.25):
        """Fill between two curves given at pixel abscissae xs (increasing)."""
        xa, xb = int(max(0, math.ceil(xs[0]))), int(min(self.w - 1, math.floor(xs[-1])))
        if xa > xb:
            return
        cols = np.arange(xa, xb + 1)
        top = np.interp(cols, xs, np.minimum(lo, hi))
        bot = np.interp(cols, xs, np.maximum(lo, hi))
        rows = np.arange(self.h)[:, None]
        mask = (rows >= np.round(top)) & (rows <= np.round(bot))
        a = mask * alpha
        region = self.img[:, xa:xb + 1]
        self.img[:, xa:xb + 1] = region * (1 - a[..., None]) + np.asarray(color) * a[..., None]

    def text(self, x, y, s, color=INK, scale=1, anchor="left", vertical=False):
        """Draw upper-cased text with its top-left at (x, y); anchor 'center'/'right' shifts it."""
        s = str(s).upper()
        glyphs = [_FONT.get(ch, _FONT["*"]) for ch in s]
        if not glyphs:
            return
        bitmap = np.hstack([np.pad(g, ((0, 0), (0, 1))) for g in glyphs])[:, :-1]
        bitmap = np.kron(bitmap, np.ones((scale, scale)))
        if vertical:  # True / "up": reads bottom to top; "down": top to bottom
            bitmap = np.rot90(bitmap, -1 if vertical == "down" else 1)
        bh, bw = bitmap.shape
        if anchor == "center":
            x, y = (x - bw / 2, y) if not vertical else (x, y - bh / 2)
        elif anchor == "right":
            x, y = (x - bw, y) if not vertical else (x, y - bh)
        x, y = int(round(x)), int(round(y))
        xa, ya = max(0, x), max(0, y)
        xb, yb = min(self.w, x + bw), min(self.h, y + bh)
        if xa < xb and ya < yb:
            self._blend(slice(ya, yb), slice(xa, xb), bitmap[ya - y:yb - y, xa - x:xb - x], color)

    def rgba(self):
        out = np.empty((self.h, self.w, 4), np.uint8)
        out[..., :3] = np.round(np.clip(self.img, 0, 1) * 255)
        out[..., 3] = 255
        return out


def nice_ticks(lo, hi, count=5):
    """About ``count`` round tick values (1, 2, 5 x 10^k steps) covering [lo, hi]."""
    if not (np.isfinite(lo) and np.isfinite(hi)) or hi <= lo:
        hi = lo + 1.0
    raw = (hi - lo) / max(1, count)
    mag = 10 ** math.floor(math.log10(raw))
    step = next(m * mag for m in (1, 2, 2.5, 5, 10) if m * mag >= raw)
    start = math.ceil(lo / step - 1e-9) * step
    return [round(v, 10) for v in np.arange(start, hi + step * 1e-6, step)]


def _fmt(v):
    if v == 0:
        return "0"
    if abs(v) >= 1e4 or abs(v) < 1e-3:
        return f"{v:.0e}".replace("e+0", "e").replace("e-0", "e-")
    return f"{v:.4g}"


class Axes:
    """Data-to-pixel mapping of a plot area, with its frame, grid, ticks, labels and legend."""

    def __init__(self, canvas, xlim, ylim, title="", xlabel="", ylabel="", scale=1, bottom_pad=0):
        self.c, self.s = canvas, scale
        self.left, self.right = 14 + 40 * scale, canvas.w - 12
        self.top, self.bottom = 10 + 14 * scale, canvas.h - 14 - 20 * scale - bottom_pad
        self.xlim, self.ylim = _pad_lim(xlim, 0.0), _pad_lim(ylim, 0.05)
        self.title, self.xlabel, self.ylabel = title, xlabel, ylabel

    def px(self, x):
        x0, x1 = self.xlim
        return self.left + (np.asarray(x, float) - x0) / (x1 - x0) * (self.right - self.left)

    def py(self, y):
        y0, y1 = self.ylim
        return self.bottom - (np.asarray(y, float) - y0) / (y1 - y0) * (self.bottom - self.top)

    def frame(self, xticks=True, xticklabels=None):
        c, s = self.c, self.s
        for v in nice_ticks(*self.ylim):
            if self.ylim[0] <= v <= self.ylim[1]:
                y = float(self.py(v))
                c.segment(self.left, y, self.right, y, GRID, 1.0)
                c.segment(self.left - 4, y, self.left, y, INK, 1.0)
                c.text(self.left - 6, y - 3.5 * s, _fmt(v), scale=s, anchor="right")
        if xticklabels is not None:
            for x, label in xticklabels:
                c.text(float(self.px(x)), self.bottom + 6, label, scale=s, anchor="center")
        elif xticks:
            for v in nice_ticks(*self.xlim):
                if self.xlim[0] <= v <= self.xlim[1]:
                    x = float(self.px(v))
                    c.segment(x, self.bottom, x, self.bottom + 4, INK, 1.0)
                    c.text(x, self.bottom + 6, _fmt(v), scale=s, anchor="center")
        c.segment(self.left, self.top, self.left, self.bottom, INK, 1.0)
        c.segment(self.left, self.bottom, self.right, self.bottom, INK, 1.0)
        c.text((self.left + self.right) / 2, 4, self.title, scale=s, anchor="center")
        c.text((self.left + self.right) / 2, c.h - 9 * s - 2, self.xlabel, scale=s, anchor="center")
        c.text(2, (self.top + self.bottom) / 2, self.ylabel, scale=s, anchor="center", vertical=True)

    def legend(self, entries):
        c, s = self.c, self.s
        y = self.top + 4
        width = max((len(str(label)) for label, _ in entries), default=0) * 6 * s + 18
        x = self.right - width - 4
        c.rect(x - 4, y - 3, self.right, y + 9 * s * len(entries) + 1, (1.0, 1.0, 1.0), 0.85)
        for label, color in entries:
            c.rect(x, y + 1, x + 10, y + 7 * s - 1, color)
            c.text(x + 14, y, label, scale=s)
            y += 9 * s


def _pad_lim(lim, frac):
    lo, hi = float(lim[0]), float(lim[1])
    if not (np.isfinite(lo) and np.isfinite(hi)):
        lo, hi = 0.0, 1.0
    if hi <= lo:
        lo, hi = lo - 0.5, hi + 0.5
    pad = (hi - lo) * frac
    return lo - pad, hi + pad


def _colors(n, colors=None):
    return list(colors) if colors else [PALETTE[i % len(PALETTE)] for i in range(n)]


def line_plot(series, x=None, bands=None, title="", xlabel="", ylabel="", size=(640, 400),
              markers=False, colors=None, ylim=None, hlines=(), scale=1, legend=True):
    """Curves as an RGBA array.

    ``series``: dict label -> y values (or (x, y) pairs); ``x``: shared abscissae (default the
    sample index); ``bands``: dict label -> (low, high) drawn under the curve of the same label
    (e.g. mean -/+ SD); ``hlines``: y values of dashed guides (e.g. 0.71); ``ylim`` overrides
    the data range.
    """
    if not series:
        raise SynergistError("line_plot: no series to draw")
    curves = {}
    for label, val in series.items():
        if isinstance(val, tuple) and len(val) == 2:
            cx, cy = np.asarray(val[0], float), np.asarray(val[1], float)
        else:
            cy = np.asarray(val, float)
            cx = np.arange(cy.size, dtype=float) if x is None else np.asarray(x, float)
        curves[label] = (cx, cy)
    bands = bands or {}
    ys = [cy for _, cy in curves.values()] + [np.asarray(b, float) for lh in bands.values() for b in lh]
    allx = np.concatenate([cx for cx, _ in curves.values()])
    ally = np.concatenate([np.ravel(v) for v in ys] + [np.asarray(list(hlines), float)])
    ally = ally[np.isfinite(ally)]
    ylim = ylim or ((ally.min(), ally.max()) if ally.size else (0, 1))
    canvas = Canvas(*size)
    ax = Axes(canvas, (allx.min(), allx.max()), ylim, title, xlabel, ylabel, scale)
    ax.frame()
    cols = dict(zip(curves, _colors(len(curves), colors)))
    for label, (lo, hi) in bands.items():
        cx = curves[label][0] if label in curves else np.arange(len(lo), dtype=float)
        canvas.band(ax.px(cx), ax.py(lo), ax.py(hi), cols.get(label, INK))
    for yv in hlines:
        y = float(ax.py(yv))
        for x0 in np.arange(ax.left, ax.right, 10.0):
            canvas.segment(x0, y, min(x0 + 5, ax.right), y, (0.4, 0.4, 0.4), 1.0)
    for label, (cx, cy) in curves.items():
        canvas.polyline(ax.px(cx), ax.py(cy), cols[label], 2.0)
        if markers:
            for px_, py_ in zip(ax.px(cx), ax.py(cy)):
                if np.isfinite(py_):
                    canvas.disc(px_, py_, 3.0, cols[label])
    if legend:
        ax.legend([(label, cols[label]) for label in curves])
    return canvas.rgba()


def bar_plot(groups, categories, errors=None, title="", xlabel="", ylabel="", size=(640, 400),
             colors=None, ylim=None, scale=1, legend=True):
    """Grouped bars as an RGBA array.

    ``groups``: dict series label -> one value per category; ``categories``: the x labels;
    ``errors``: dict series label -> one SD per category (error bars).
    """
    if not groups:
        raise SynergistError("bar_plot: no values to draw")
    ncat = len(categories)
    for label, vals in groups.items():
        if len(vals) != ncat:
            raise SynergistError(f"bar_plot: series {label!r} has {len(vals)} values for {ncat} categories")
    errors = errors or {}
    top = [np.asarray(v, float) + np.asarray(errors.get(k, 0.0), float) for k, v in groups.items()]
    lo = min(0.0, min(float(np.min(v)) for v in groups.values()))
    hi = max(float(np.max(t)) for t in top)
    canvas = Canvas(*size)
    ax = Axes(canvas, (-0.5, ncat - 0.5), ylim or (lo, hi), title, xlabel, ylabel, scale)
    head = 0.08 + (0.1 * len(groups) if legend and len(groups) > 1 else 0.0)  # room for the legend
    ax.ylim = ylim or (lo, hi + head * (hi - lo))
    ax.frame(xticklabels=list(enumerate(categories)))
    cols = _colors(len(groups), colors)
    width = 0.8 / len(groups)
    for g, (label, vals) in enumerate(groups.items()):
        for i, v in enumerate(vals):
            x0 = i - 0.4 + g * width
            canvas.rect(ax.px(x0 + 0.1 * width), ax.py(0.0), ax.px(x0 + 0.9 * width), ax.py(v), cols[g])
            if label in errors:
                e = float(errors[label][i])
                xc = float(ax.px(x0 + width / 2))
                canvas.segment(xc, float(ax.py(v - e)), xc, float(ax.py(v + e)), INK, 1.0)
                for yy in (v - e, v + e):
                    canvas.segment(xc - 3, float(ax.py(yy)), xc + 3, float(ax.py(yy)), INK, 1.0)
    if legend and len(groups) > 1:
        ax.legend(list(zip(groups, cols)))
    return canvas.rgba()


def dendrogram_plot(dendro, leaf_labels=None, leaf_colors=None, title="", ylabel="distance",
                    size=(640, 400), scale=1):
    """A dendrogram from ``scipy.cluster.hierarchy.dendrogram(no_plot=True)`` output.

    ``dendro``: dict with "icoord", "dcoord", "leaves"; ``leaf_labels``: text per original
    vector index; ``leaf_colors``: an RGB per original vector (e.g. its k-means cluster).
    """
    ic = np.asarray(dendro["icoord"], float)
    dc = np.asarray(dendro["dcoord"], float)
    leaves = list(dendro["leaves"])
    labels = [str(leaf_labels[leaf]) if leaf_labels is not None else str(leaf) for leaf in leaves]
    canvas = Canvas(*size)
    pad = max(0, max(len(t) for t in labels) * 6 * scale - 16 * scale) if labels else 0
    ax = Axes(canvas, (0.0, 10.0 * len(leaves)), (0.0, float(dc.max()) if dc.size else 1.0),
              title, "", ylabel, scale, bottom_pad=pad)
    ax.frame(xticklabels=[])
    for xs, ys in zip(ic, dc):
        canvas.polyline(ax.px(xs), ax.py(ys), INK, 1.5)
    for pos, leaf in enumerate(leaves):
        x = float(ax.px(5.0 + 10.0 * pos))
        color = leaf_colors[leaf] if leaf_colors is not None else INK
        canvas.disc(x, ax.bottom, 3.0, color)
        canvas.text(x - 3.5 * scale, ax.bottom + 6, labels[pos], color=color, scale=scale, vertical="down")
    return canvas.rgba()


# --- the Study panel's figures -------------------------------------------------------------

def study_figures(result, size=(640, 400)):
    """Figures of a ``study.analyse`` result: dict name -> RGBA array.

    r2_vs_n, vaf_vs_n (per subject), w_all (W_All and W_kmeans bars), c<i>_by_condition
    (mean c_i(t) of C_All with SD bands), energy_by_condition, silhouette_vs_k, dendrogram,
    release_speed, release_height.
    """
    figs = {}
    conds = result["conditions"]
    subs = result["subjects"]
    for key, name in (("r2", "R^2"), ("vaf", "VAF")):
        series = {s["name"]: (np.arange(1, len(s["sweep"][key]) + 1), s["sweep"][key]) for s in subs}
        figs[f"{key}_vs_n"] = line_plot(series, title=f"{name} VS N PER SUBJECT", xlabel="N SYNERGIES",
                                        ylabel=name, markers=True, size=size, legend=len(subs) <= 10)
    common = result["common"]
    W_all = np.asarray(common["W_all"])
    groups = {f"W{i + 1} ALL": W_all[:, i] for i in range(W_all.shape[1])}
    if result["clustering"].get("W_kmeans") is not None:
        W_km = np.asarray(result["clustering"]["W_kmeans"])
        for i in range(W_km.shape[1]):
            groups[f"W{i + 1} KMEANS"] = W_km[:, i]
    figs["w_all"] = bar_plot(groups, result["muscles"], title="W ALL AND W KMEANS", ylabel="WEIGHT", size=size)
    coeff = common["coefficients"]
    x = np.linspace(0.0, 100.0, len(next(iter(coeff.values()))["mean"][0]))
    for i in range(W_all.shape[1]):
        series = {c: (x, np.asarray(coeff[c]["mean"][i])) for c in conds}
        bands = {c: (np.asarray(coeff[c]["mean"][i]) - np.asarray(coeff[c]["sd"][i]),
                     np.asarray(coeff[c]["mean"][i]) + np.asarray(coeff[c]["sd"][i])) for c in conds}
        figs[f"c{i + 1}_by_condition"] = line_plot(series, bands=bands, title=f"MEAN C{i + 1}(T) -/+ SD",
                                                   xlabel="% OF THROW", ylabel=f"C{i + 1}", size=size)
    energy = common["energy"]
    figs["energy_by_condition"] = bar_plot(
        {f"C{i + 1}": [energy[c]["mean"][i] for c in conds] for i in range(W_all.shape[1])}, conds,
        errors={f"C{i + 1}": [energy[c]["sd"][i] for c in conds] for i in range(W_all.shape[1])},
        title="ENERGY OF C PER CONDITION", ylabel="E", size=size)
    clus = result["clustering"]
    ks = sorted(int(k) for k in clus["silhouette_by_k"])
    figs["silhouette_vs_k"] = line_plot({"MEAN SIL": (ks, [clus["silhouette_by_k"][str(k)] for k in ks])},
                                        title="SILHOUETTE VS K", xlabel="K", ylabel="SIL", markers=True,
                                        hlines=(0.71,), size=size, legend=False)
    labels = clus.get("labels_at_n")
    colors = [PALETTE[c % len(PALETTE)] for c in labels] if labels else None
    figs["dendrogram"] = dendrogram_plot(clus["dendrogram"], leaf_labels=clus.get("pool_names"),
                                         leaf_colors=colors, title="SYNERGY POOL: AVERAGE LINKAGE",
                                         size=size)
    kin = result["kinematics"]["all"]
    for key, name, unit in (("v_mps", "RELEASE SPEED", "V M/S"), ("h_ratio", "RELEASE HEIGHT", "H / HS")):
        sd_key = "v_sd" if key == "v_mps" else "h_sd"
        per_subject = {s["name"]: [s["features"][key][c] for c in conds] for s in subs}
        figs["release_speed" if key == "v_mps" else "release_height"] = bar_plot(
            {"ALL": [kin[key][c] for c in conds]}, conds, errors={"ALL": [kin[sd_key][c] for c in conds]},
            title=f"{name} PER CONDITION ({len(per_subject)} SUBJECTS)", ylabel=unit, size=size)
    return figs


def write_figures(figs, out_dir):
    """Write dict name -> RGBA as out_dir/<name>.png; returns name -> path (str)."""
    from pathlib import Path

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    return {name: write_png(out / f"{name}.png", rgba) for name, rgba in figs.items()}
