"""Extension preferences (Edit > Preferences > Add-ons > Synergist)."""

import bpy

_PACKAGE = __package__.rsplit(".addon", 1)[0]  # the extension's package name (synergist or bl_ext.*.synergist)


class SynergistPreferences(bpy.types.AddonPreferences):
    bl_idname = _PACKAGE

    worker_threads: bpy.props.IntProperty(
        name="Worker threads", default=2, min=1, max=64,
        description="Threads of the batched MuJoCo rollouts (adaptation, optimisation) and "
                    "workers of the study (subjects analysed at once)")
    backup_limit: bpy.props.IntProperty(
        name="Backups per Action", default=10, min=1, max=1000,
        description="Backup Actions kept per Action before Synergist replaces its curves "
                    "(Optimise, re-extract, adapt, restore); older Synergist backups are removed")

    def draw(self, context):
        layout = self.layout
        layout.prop(self, "worker_threads")
        layout.prop(self, "backup_limit")


def worker_threads(context=None):
    """The worker-thread preference (2 when the extension is not enabled as an add-on)."""
    prefs = get(context)
    return int(prefs.worker_threads) if prefs is not None else 2


def get(context=None):
    """The preferences, or None when the extension is not enabled as an add-on (tests)."""
    context = context or bpy.context
    addon = context.preferences.addons.get(_PACKAGE)
    return addon.preferences if addon else None


CLASSES = (SynergistPreferences,)
