"""Every Synergist panel's draw() and UIList draw_item() against a recording stand-in layout:
each property named exists on its data, each operator is registered (real bpy)."""

import bpy
import pytest

from synergist.addon.scene import controls
from synergist.panels import coefficients_panel, emg_panel, import_panel, synergies_panel

from layout_recorder import LayoutRecorder, draw_list_items, draw_panel

OURS = (import_panel.SYNERGIST_PT_import, emg_panel.SYNERGIST_PT_emg,
        synergies_panel.SYNERGIST_PT_synergies, coefficients_panel.SYNERGIST_PT_coefficients)


def synergist_panels():
    """All registered panels in the Synergist sidebar tab (other issues' panels too)."""
    return [cls for cls in bpy.types.Panel.__subclasses__()
            if getattr(cls, "bl_category", "") == "Synergist" and getattr(cls, "is_registered", False)]


def test_our_panels_are_in_the_sidebar_tab():
    found = synergist_panels()
    for cls in OURS:
        assert cls in found
        assert (cls.bl_space_type, cls.bl_region_type) == ("VIEW_3D", "UI")
    assert [c.bl_label for c in OURS] == ["Import", "EMG", "Synergies", "Coefficients"]


def test_all_panels_draw_in_an_empty_scene(empty_scene):
    for cls in synergist_panels():
        draw_panel(cls)


def test_panels_after_extraction_show_curves_and_pictures(extracted):
    obj, result = extracted
    rec = {cls: draw_panel(cls) for cls in synergist_panels()}
    syn = rec[synergies_panel.SYNERGIST_PT_synergies]
    icons = [c for c in syn.calls if c[0] == "template_icon"]
    assert len(icons) == 2  # the r^2/VAF curve and the W bars, as pictures
    for name in ("Synergist r2 VAF", "Synergist W"):
        img = bpy.data.images[name]
        assert img.size[0] > 100 and img.size[1] > 100
    assert "synergist.extract" in syn.names("operator")
    coef = rec[coefficients_panel.SYNERGIST_PT_coefficients]
    props = coef.names("prop")
    n, muscles = controls.n_of(obj), controls.muscles_of(obj)
    for i in range(1, n + 1):
        assert f'["synergy_{i}"]' in props
        for m in muscles:
            assert f'["weight_{m}_{i}"]' in props
    assert all(f'["activation_{m}"]' in props for m in muscles)
    assert coef.names("operator").count("synergist.select_trial") == 18
    emg = rec[emg_panel.SYNERGIST_PT_emg]
    assert [c[1][0] for c in emg.calls if c[0] == "template_list"] == ["SYNERGIST_UL_recordings",
                                                                       "SYNERGIST_UL_channels"]
    s = bpy.context.scene.synergist
    r1 = draw_list_items(emg_panel.SYNERGIST_UL_recordings, s, "recordings")
    r2 = draw_list_items(emg_panel.SYNERGIST_UL_channels, s, "channels")
    assert r1.names("prop").count("condition") == 18 and r2.names("prop").count("muscle") == 6


def test_misspelt_names_fail(extracted):
    obj, _ = extracted
    s = bpy.context.scene.synergist
    with pytest.raises(AssertionError, match="bandpas_low_hz"):
        LayoutRecorder().prop(s, "bandpas_low_hz")
    with pytest.raises(AssertionError, match="synergy_9"):
        LayoutRecorder().prop(obj, '["synergy_9"]')
    with pytest.raises(AssertionError, match="synergist.extrct"):
        LayoutRecorder().operator("synergist.extrct")
    with pytest.raises(AssertionError, match="actoin"):
        LayoutRecorder().operator("synergist.select_trial").actoin = "x"

    class Misspelt:
        def draw(self, context):
            self.layout.prop(context.scene.synergist, "key_tolerence")

    with pytest.raises(AssertionError, match="key_tolerence"):
        draw_panel(Misspelt)


def test_all_panels_draw_with_myoarm_adapted(empty_scene):
    """MyoArm selected and adapted: the Simulation panel shows the group-scaling fit (no starts) and its r^2."""
    from synergist.panels import simulation_panel
    from rigs import make_mixamo

    empty_scene.synergist.armature = make_mixamo()
    sim = empty_scene.synergist_sim
    sim.model, sim.myoarm_scalings = "myoarm", '{"elbow_flexors": [1.5, 1.0]}'
    rec = {cls: draw_panel(cls) for cls in synergist_panels()}
    panel = rec[simulation_panel.SYNERGIST_PT_simulation]
    labels = [c[2].get("text", "") for c in panel.calls if c[0] == "label"]
    assert any("F0 x 0.5-2" in str(t) for t in labels) and "adapt_starts" not in panel.names("prop")
    assert any(str(t).startswith("after") for t in labels)
    sim.model = "thesis"
    assert "adapt_starts" in draw_panel(simulation_panel.SYNERGIST_PT_simulation).names("prop")
