"""The numpy rasteriser and PNG codec of analysis/plots.py."""

import struct
import zlib

import numpy as np
import pytest
from scipy.cluster import hierarchy

from synergist.analysis import plots
from synergist.errors import SynergistError


def test_png_bytes_follow_the_format(tmp_path):
    rgba = np.random.default_rng(0).integers(0, 256, (7, 5, 4), dtype=np.uint8)
    data = plots.encode_png(rgba)
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    n, tag = struct.unpack(">I4s", data[8:16])
    assert (n, tag) == (13, b"IHDR")
    assert struct.unpack(">IIBBBBB", data[16:29]) == (5, 7, 8, 6, 0, 0, 0)
    assert struct.unpack(">I", data[29:33])[0] == zlib.crc32(data[12:29])
    # IDAT: each row is a filter byte 0 and the raw RGBA bytes
    (m,) = struct.unpack(">I", data[33:37])
    raw = zlib.decompress(data[41:41 + m])
    assert raw == b"".join(b"\x00" + row.tobytes() for row in rgba)
    path = plots.write_png(tmp_path / "x.png", rgba)
    assert np.array_equal(plots.read_png(path), rgba)
    with pytest.raises(SynergistError, match="uint8"):
        plots.encode_png(rgba.astype(float))


def _mask(img, color, tol=30):
    return np.all(np.abs(img[..., :3].astype(int) - np.array(color) * 255) < tol, axis=2)


def test_line_plot_draws_series_bands_and_guides():
    x = np.linspace(0, 1, 50)
    img = plots.line_plot({"a": x, "b": 1 - x}, x=x, bands={"a": (x - 0.1, x + 0.1)}, hlines=(0.5,),
                          size=(300, 200), legend=False)
    assert img.shape == (200, 300, 4) and img.dtype == np.uint8
    a = _mask(img, plots.PALETTE[0])
    b = _mask(img, plots.PALETTE[1])
    ya, xa = np.nonzero(a)
    yb, xb = np.nonzero(b)
    # a rises (y pixel decreases to the right), b falls
    assert np.corrcoef(xa, ya)[0, 1] < -0.9 and np.corrcoef(xb, yb)[0, 1] > 0.9
    band = _mask(img, 0.75 * np.ones(3) + 0.25 * np.array(plots.PALETTE[0]), tol=12)
    assert band.sum() > 500  # the translucent SD band


def test_bar_heights_are_proportional():
    img = plots.bar_plot({"v": [1.0, 2.0]}, ["p", "q"], size=(300, 200), ylim=(0.0, 2.5))
    m = _mask(img, plots.PALETTE[0])
    cols = np.nonzero(m.any(axis=0))[0]
    left, right = cols[cols < 150], cols[cols >= 150]
    h1 = m[:, left].any(axis=1).sum()
    h2 = m[:, right].any(axis=1).sum()
    assert h2 / h1 == pytest.approx(2.0, rel=0.03)
    with pytest.raises(SynergistError, match="2 values for 3 categories"):
        plots.bar_plot({"v": [1.0, 2.0]}, ["p", "q", "r"])


def test_text_and_dendrogram():
    c = plots.Canvas(60, 20)
    c.text(1, 1, "R2 0.7")
    dark = (c.rgba()[..., 0] < 100).sum()
    assert 20 < dark < 400
    assert plots.nice_ticks(0.0, 1.0) == [0.0, 0.2, 0.4, 0.6, 0.8, 1.0]
    X = np.array([[0.0], [0.1], [5.0], [5.2]])
    d = hierarchy.dendrogram(hierarchy.linkage(X, "average"), no_plot=True)
    img = plots.dendrogram_plot(d, leaf_labels=["A", "B", "C", "D"], size=(300, 200))
    assert (img[..., 0] < 100).sum() > 200


def test_blender_pixels_flip_rows():
    rgba = np.zeros((2, 1, 4), np.uint8)
    rgba[0, 0] = [255, 0, 0, 255]  # top row red
    px = plots.blender_pixels(rgba)
    assert px.dtype == np.float32 and px.tolist() == [0, 0, 0, 0, 1, 0, 0, 1]  # bottom row first
