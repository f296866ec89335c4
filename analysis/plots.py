"""Figures with matplotlib (Agg backend; bpy-free).

Every plot function draws a matplotlib ``Figure`` on the Agg canvas (no window, no pyplot
state: safe in a worker thread and inside Blender) and returns its pixels as an RGBA uint8
array (height x width x 4, row 0 at the top): :func:`write_png` saves it (PNG through
matplotlib / Pillow, with matplotlib's default ``Software: Matplotlib version...`` text
chunk), and :func:`blender_pixels` turns it into what ``bpy.types.Image.pixels`` takes, so
the panels show the same figures as packed images. ``size`` is in pixels (at 100 dpi); the
fonts scale with it. Axis labels are mixed case with their units.

- :func:`line_plot`: curves with optional SD bands, point markers and horizontal guides;
- :func:`bar_plot`: grouped bars with optional error bars;
- :func:`dendrogram_plot`: the U-links of ``scipy.cluster.hierarchy.dendrogram(no_plot=True)``;
- :func:`study_figures`: the Study panel's pictures from a ``study.analyse`` result.

matplotlib is imported (and the Agg backend chosen, ``matplotlib.use("Agg")``, unless pyplot
is already in use by someone else) on the first figure, never when the package is imported.
"""

from pathlib import Path

import numpy as np

from ..errors import SynergistError

# matplotlib's "tab10" colours (RGB 0..1), the order of the series
PALETTE = [(0.12, 0.47, 0.71), (0.84, 0.15, 0.16), (0.17, 0.63, 0.17), (1.0, 0.50, 0.05),
           (0.58, 0.40, 0.74), (0.55, 0.34, 0.29), (0.89, 0.47, 0.76), (0.50, 0.50, 0.50),
           (0.74, 0.74, 0.13), (0.09, 0.75, 0.81)]
INK = (0.15, 0.15, 0.15)
DPI = 100


def _agg():
    """Choose the Agg backend, unless pyplot is already in use (another add-on's figures:
    switching would close them); the figures here draw on an explicit Agg canvas anyway."""
    import sys

    import matplotlib

    if "matplotlib.pyplot" not in sys.modules:
        matplotlib.use("Agg")


def _figure(size, scale=1):
    """A new (Figure, Axes) of ``size`` = (width, height) pixels on the Agg canvas."""
    _agg()
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    w, h = (int(v) for v in size)
    if w < 50 or h < 50:
        raise SynergistError(f"plot: size {size!r} pixels is too small (at least 50 x 50)")
    fig = Figure(figsize=(w / DPI, h / DPI), dpi=DPI)
    FigureCanvasAgg(fig)
    fs = float(np.clip(9.0 * min(w / 640.0, h / 400.0) * scale, 6.5, 14.0))
    ax = fig.add_subplot(1, 1, 1)
    ax.tick_params(labelsize=fs * 0.9)
    ax.grid(True, color="0.9", linewidth=0.6)
    ax.set_axisbelow(True)
    for side in ("top", "right"):
        ax.spines[side].set_visible(False)
    return fig, ax, fs


def _finish(fig, ax, fs, title, xlabel, ylabel):
    if title:
        ax.set_title(title, fontsize=fs * 1.1)
    if xlabel:
        ax.set_xlabel(xlabel, fontsize=fs)
    if ylabel:
        ax.set_ylabel(ylabel, fontsize=fs)
    try:
        fig.tight_layout(pad=0.4)
    except (ValueError, RuntimeError):  # labels larger than the figure: keep the default layout
        pass
    fig.canvas.draw()
    rgba = np.asarray(fig.canvas.buffer_rgba(), dtype=np.uint8).copy()
    fig.clear()
    return rgba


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
        if cx.shape != cy.shape:
            raise SynergistError(f"line_plot: series {label!r} has {cx.size} x values for {cy.size} y values")
        curves[label] = (cx, cy)
    fig, ax, fs = _figure(size, scale)
    cols = dict(zip(curves, _colors(len(curves), colors)))
    for label, (lo, hi) in (bands or {}).items():
        cx = curves[label][0] if label in curves else np.arange(len(lo), dtype=float)
        ax.fill_between(cx, np.asarray(lo, float), np.asarray(hi, float), color=cols.get(label, INK),
                        alpha=0.25, linewidth=0)
    for yv in hlines:
        ax.axhline(float(yv), color="0.4", linestyle="--", linewidth=1.0)
    for label, (cx, cy) in curves.items():
        ax.plot(cx, cy, color=cols[label], linewidth=2.0, label=str(label),
                marker="o" if markers else None, markersize=4 if markers else None)
    allx = np.concatenate([cx for cx, _ in curves.values()])
    if allx.size and np.all(np.isfinite(allx)) and np.all(allx == np.round(allx)) and np.ptp(allx) <= 20:
        from matplotlib.ticker import MaxNLocator

        ax.xaxis.set_major_locator(MaxNLocator(integer=True))  # N, k: whole numbers
    if ylim is not None:
        ax.set_ylim(*ylim)
    if legend:
        ax.legend(fontsize=fs * 0.85, frameon=False, loc="best")
    return _finish(fig, ax, fs, title, xlabel, ylabel)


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
    fig, ax, fs = _figure(size, scale)
    cols = _colors(len(groups), colors)
    width = 0.8 / len(groups)
    pos = np.arange(ncat, dtype=float)
    for g, (label, vals) in enumerate(groups.items()):
        err = np.asarray(errors[label], float) if label in errors else None
        ax.bar(pos - 0.4 + (g + 0.5) * width, np.asarray(vals, float), width * 0.8, color=cols[g],
               label=str(label), yerr=err, capsize=3 if err is not None else 0,
               error_kw={"ecolor": INK, "elinewidth": 1.0})
    ax.set_xticks(pos, [str(c) for c in categories], fontsize=fs * 0.85,
                  rotation=45 if ncat > 8 else 0, ha="right" if ncat > 8 else "center")
    ax.set_xlim(-0.5, ncat - 0.5)
    ax.grid(False, axis="x")
    if ylim is not None:
        ax.set_ylim(*ylim)
    if legend and len(groups) > 1:
        ax.legend(fontsize=fs * 0.85, frameon=False, loc="best")
    return _finish(fig, ax, fs, title, xlabel, ylabel)


def dendrogram_plot(dendro, leaf_labels=None, leaf_colors=None, title="", ylabel="Distance",
                    size=(640, 400), scale=1):
    """A dendrogram from ``scipy.cluster.hierarchy.dendrogram(no_plot=True)`` output.

    ``dendro``: dict with "icoord", "dcoord", "leaves"; ``leaf_labels``: text per original
    vector index; ``leaf_colors``: an RGB per original vector (e.g. its k-means cluster).
    """
    ic = np.asarray(dendro["icoord"], float)
    dc = np.asarray(dendro["dcoord"], float)
    leaves = list(dendro["leaves"])
    labels = [str(leaf_labels[leaf]) if leaf_labels is not None else str(leaf) for leaf in leaves]
    fig, ax, fs = _figure(size, scale)
    for xs, ys in zip(ic, dc):
        ax.plot(xs, ys, color=INK, linewidth=1.2)
    xs = 5.0 + 10.0 * np.arange(len(leaves))
    colors = [leaf_colors[leaf] if leaf_colors is not None else INK for leaf in leaves]
    ax.scatter(xs, np.zeros(len(leaves)), c=[tuple(c) for c in colors], s=14, zorder=3, clip_on=False)
    ax.set_xticks(xs, labels, rotation=90, fontsize=fs * 0.75)
    for tick, color in zip(ax.get_xticklabels(), colors):
        tick.set_color(color)
    ax.set_xlim(0.0, 10.0 * max(len(leaves), 1))
    ax.set_ylim(bottom=0.0)
    ax.grid(False, axis="x")
    return _finish(fig, ax, fs, title, "", ylabel)


# --- files and Blender images --------------------------------------------------------------

def write_png(path, rgba):
    """Write an RGBA uint8 array as a PNG file (``matplotlib.image.imsave``: the PNG carries
    matplotlib's default ``Software`` text chunk); returns the path as str."""
    _agg()
    import matplotlib.image as mimage

    a = np.asarray(rgba)
    if a.dtype != np.uint8 or a.ndim != 3 or a.shape[2] != 4:
        raise SynergistError(f"write_png: need an H x W x 4 uint8 array, got {a.dtype} {a.shape}")
    mimage.imsave(str(path), a, format="png")
    return str(path)


def read_png(path):
    """A PNG file as an RGBA uint8 array (height x width x 4, row 0 at the top; Pillow)."""
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(path) as img:
            return np.asarray(img.convert("RGBA"), dtype=np.uint8).copy()
    except (OSError, UnidentifiedImageError) as exc:
        raise SynergistError(f"{path}: not a readable PNG file ({exc})") from None


def png_text(path):
    """The text chunks of a PNG file as a dict (e.g. ``{"Software": "Matplotlib version..."}``)."""
    from PIL import Image

    with Image.open(path) as img:
        return dict(getattr(img, "text", {}) or {})


def blender_pixels(rgba):
    """An RGBA uint8 array as the flat float32 list ``bpy.types.Image.pixels`` takes (rows
    bottom-up, values 0..1): ``image.pixels.foreach_set(blender_pixels(rgba))``."""
    return (np.ascontiguousarray(rgba[::-1], dtype=np.float32) / 255.0).ravel()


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
    for key, name in (("r2", "r$^2$"), ("vaf", "VAF")):
        series = {s["name"]: (np.arange(1, len(s["sweep"][key]) + 1), s["sweep"][key]) for s in subs}
        figs[f"{key}_vs_n"] = line_plot(series, title=f"{name} vs N per subject", xlabel="N synergies",
                                        ylabel=name, markers=True, size=size, legend=len(subs) <= 10)
    common = result["common"]
    W_all = np.asarray(common["W_all"])
    groups = {f"W{i + 1} all": W_all[:, i] for i in range(W_all.shape[1])}
    if result["clustering"].get("W_kmeans") is not None:
        W_km = np.asarray(result["clustering"]["W_kmeans"])
        for i in range(W_km.shape[1]):
            groups[f"W{i + 1} k-means"] = W_km[:, i]
    figs["w_all"] = bar_plot(groups, result["muscles"], title="W$_{All}$ and W$_{kmeans}$",
                             ylabel="Weight (unit norm)", size=size)
    coeff = common["coefficients"]
    x = np.linspace(0.0, 100.0, len(next(iter(coeff.values()))["mean"][0]))
    for i in range(W_all.shape[1]):
        series = {c: (x, np.asarray(coeff[c]["mean"][i])) for c in conds}
        bands = {c: (np.asarray(coeff[c]["mean"][i]) - np.asarray(coeff[c]["sd"][i]),
                     np.asarray(coeff[c]["mean"][i]) + np.asarray(coeff[c]["sd"][i])) for c in conds}
        figs[f"c{i + 1}_by_condition"] = line_plot(series, bands=bands, title=f"Mean c$_{i + 1}$(t) ± SD",
                                                   xlabel="Time (% of throw)", ylabel=f"c$_{i + 1}$",
                                                   size=size)
    energy = common["energy"]
    figs["energy_by_condition"] = bar_plot(
        {f"c{i + 1}": [energy[c]["mean"][i] for c in conds] for i in range(W_all.shape[1])}, conds,
        errors={f"c{i + 1}": [energy[c]["sd"][i] for c in conds] for i in range(W_all.shape[1])},
        title="Energy of c per condition (Eq 3.8)", ylabel="Energy E (dimensionless)", size=size)
    clus = result["clustering"]
    ks = sorted(int(k) for k in clus["silhouette_by_k"])
    figs["silhouette_vs_k"] = line_plot({"mean silhouette": (ks, [clus["silhouette_by_k"][str(k)] for k in ks])},
                                        title="Silhouette vs k", xlabel="k clusters", ylabel="Mean silhouette",
                                        markers=True, hlines=(0.71,), size=size, legend=False)
    labels = clus.get("labels_at_n")
    colors = [PALETTE[c % len(PALETTE)] for c in labels] if labels else None
    figs["dendrogram"] = dendrogram_plot(clus["dendrogram"], leaf_labels=clus.get("pool_names"),
                                         leaf_colors=colors, title="Synergy pool: average linkage",
                                         ylabel="Distance (Euclidean)", size=size)
    kin = result["kinematics"]["all"]
    for key, name, unit in (("v_mps", "Release speed", "Speed v (m/s)"),
                            ("h_ratio", "Release height", "Height h / stature")):
        sd_key = "v_sd" if key == "v_mps" else "h_sd"
        per_subject = {s["name"]: [s["features"][key][c] for c in conds] for s in subs}
        figs["release_speed" if key == "v_mps" else "release_height"] = bar_plot(
            {"all": [kin[key][c] for c in conds]}, conds, errors={"all": [kin[sd_key][c] for c in conds]},
            title=f"{name} per condition ({len(per_subject)} subjects)", xlabel="Condition", ylabel=unit,
            size=size)
    return figs


def write_figures(figs, out_dir):
    """Write dict name -> RGBA as out_dir/<name>.png; returns name -> path (str)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    return {name: write_png(out / f"{name}.png", rgba) for name, rgba in figs.items()}
