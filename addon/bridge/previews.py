"""Pictures shown in the panels: matplotlib figures (analysis/plots.py) as Blender images.

Each picture is an image datablock (fake user, packed so it survives save and reopen) named
"Synergist <what>"; panels draw it with ``layout.template_icon(icon_value=image.preview.icon_id)``.
"""

import bpy
import numpy as np

from ...analysis import plots

QUALITY_IMAGE = "Synergist r2 VAF"
WEIGHTS_IMAGE = "Synergist W"


def image_from_rgba(name, rgba):
    """Create or replace image ``name`` with an RGBA uint8 array (rows top to bottom)."""
    rgba = np.asarray(rgba)
    h, w = rgba.shape[:2]
    img = bpy.data.images.get(name)
    if img is not None and tuple(img.size) != (w, h):
        bpy.data.images.remove(img)
        img = None
    if img is None:
        img = bpy.data.images.new(name, w, h, alpha=True)
    img.use_fake_user = True
    px = (rgba[::-1].astype(np.float32) / 255.0).ravel()  # Blender's rows go bottom to top
    img.pixels.foreach_set(px)
    img.update()
    img.pack()
    img.preview_ensure()
    return img


def quality_picture(r2, vaf, chosen_n, size=(360, 220)):
    """RGBA plot of r^2 and VAF against N, with the chosen N marked in the title."""
    n = np.arange(1, len(r2) + 1, dtype=float)
    return plots.line_plot({"r$^2$": (n, np.asarray(r2, float)), "VAF": (n, np.asarray(vaf, float))},
                           title=f"Quality vs N (N = {chosen_n})", xlabel="N synergies", ylabel="r$^2$, VAF",
                           size=size, markers=True, ylim=(min(0.0, float(np.nanmin(r2))), 1.0))


def weights_picture(W, muscles, size=(360, 220)):
    """RGBA grouped bars of W (muscles x N): one colour per synergy."""
    W = np.asarray(W, float)
    groups = {f"W{i + 1}": W[:, i].tolist() for i in range(W.shape[1])}
    return plots.bar_plot(groups, [m[:8] for m in muscles], title="Synergy weights", ylabel="Weight (unit norm)",
                          size=size, ylim=(0.0, max(1.0, float(W.max()))))


def update_pictures(result):
    """(Re)draw the Synergies panel's pictures from an extraction summary dict."""
    imgs = {}
    if result.get("r2"):
        imgs["quality"] = image_from_rgba(QUALITY_IMAGE, quality_picture(result["r2"], result["vaf"],
                                                                         result["n"]))
    if result.get("W"):
        imgs["weights"] = image_from_rgba(WEIGHTS_IMAGE, weights_picture(result["W"], result["muscles"]))
    return imgs


def icon_id(name):
    """The preview icon of image ``name`` (0 when it does not exist or has no preview yet)."""
    img = bpy.data.images.get(name)
    if img is None:
        return 0
    img.preview_ensure()
    return img.preview.icon_id if img.preview else 0
