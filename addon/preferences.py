"""Extension preferences (Edit > Preferences > Add-ons > Synergist)."""

import bpy

_PACKAGE = __package__.rsplit(".", 1)[0]  # the extension's package name


class SynergistPreferences(bpy.types.AddonPreferences):
    bl_idname = _PACKAGE

    worker_threads: bpy.props.IntProperty(
        name="Simulation threads", default=2, min=1, max=64,
        description="Threads for batched MuJoCo rollouts (optimisation, adaptation)")
    live_update: bpy.props.BoolProperty(
        name="Live simulation", default=False,
        description="Re-simulate the clip whenever a synergy coefficient key or weight changes")

    def draw(self, context):
        layout = self.layout
        layout.prop(self, "worker_threads")
        layout.prop(self, "live_update")


def get(context=None):
    """The preferences, or None when the extension is not enabled as an add-on (tests)."""
    context = context or bpy.context
    addon = context.preferences.addons.get(_PACKAGE)
    return addon.preferences if addon else None


CLASSES = (SynergistPreferences,)
