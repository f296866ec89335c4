"""analysis/plots.py: matplotlib (Agg) figures as RGBA arrays, PNG files, Blender pixels."""

import sys

import numpy as np
import pytest
from scipy.cluster import hierarchy

from synergist.analysis import plots
from synergist.errors import SynergistError


def _mask(img, color, tol=30):
    return np.all(np.abs(img[..., :3].astype(int) - np.array(color) * 255) < tol, axis=2)


def test_png_is_written_by_matplotlib(tmp_path):
    img = plots.line_plot({"a": [0.0, 1.0, 0.5]}, size=(200, 150), xlabel="Time (s)")
    path = plots.write_png(tmp_path / "x.png", img)
    assert open(path, "rb").read(8) == b"\x89PNG\r\n\x1a\n"
    assert plots.png_text(path)["Software"].startswith("Matplotlib")
    np.testing.assert_array_equal(plots.read_png(path), img)  # lossless round trip
    with pytest.raises(SynergistError, match="uint8"):
        plots.write_png(tmp_path / "y.png", img.astype(float))
    (tmp_path / "bad.png").write_bytes(b"not a png")
    with pytest.raises(SynergistError, match="bad.png"):
        plots.read_png(tmp_path / "bad.png")


def test_importing_the_package_does_not_import_matplotlib():
    import subprocess

    code = ("import sys; import synergist.analysis.plots, synergist.analysis.study; "
            "print('matplotlib' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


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
    with pytest.raises(SynergistError, match="no series"):
        plots.line_plot({})


def test_bar_heights_are_proportional():
    img = plots.bar_plot({"v": [1.0, 2.0]}, ["p", "q"], size=(300, 200), ylim=(0.0, 2.5))
    m = _mask(img, plots.PALETTE[0])
    cols = np.nonzero(m.any(axis=0))[0]
    mid = (cols.min() + cols.max()) // 2
    left, right = cols[cols < mid], cols[cols >= mid]
    h1 = m[:, left].any(axis=1).sum()
    h2 = m[:, right].any(axis=1).sum()
    assert h2 / h1 == pytest.approx(2.0, rel=0.03)
    with pytest.raises(SynergistError, match="2 values for 3 categories"):
        plots.bar_plot({"v": [1.0, 2.0]}, ["p", "q", "r"])


def test_mixed_case_labels_are_drawn_and_dendrogram():
    plain = plots.line_plot({"a": [0.0, 1.0]}, size=(300, 200), legend=False)
    labelled = plots.line_plot({"a": [0.0, 1.0]}, size=(300, 200), legend=False, xlabel="Time (s)",
                               ylabel="Elbow angle (deg)", title="Elbow")
    def ink(img):  # dark grey pixels: text, ticks, spines (the curve is blue)
        rgb = img[..., :3].astype(int)
        return int(((rgb.max(axis=2) < 120) & (np.ptp(rgb, axis=2) < 25)).sum())

    assert ink(labelled) > ink(plain) + 100  # the glyphs of three mixed-case labels
    X = np.array([[0.0], [0.1], [5.0], [5.2]])
    d = hierarchy.dendrogram(hierarchy.linkage(X, "average"), no_plot=True)
    img = plots.dendrogram_plot(d, leaf_labels=["A", "B", "C", "D"], size=(300, 200),
                                leaf_colors=[plots.PALETTE[1]] * 2 + [plots.PALETTE[2]] * 2)
    assert (img[..., 0] < 100).sum() > 200
    assert _mask(img, plots.PALETTE[1]).sum() > 10 and _mask(img, plots.PALETTE[2]).sum() > 10


def test_blender_pixels_flip_rows():
    rgba = np.zeros((2, 1, 4), np.uint8)
    rgba[0, 0] = [255, 0, 0, 255]  # top row red
    px = plots.blender_pixels(rgba)
    assert px.dtype == np.float32 and px.tolist() == [0, 0, 0, 0, 1, 0, 0, 1]  # bottom row first
