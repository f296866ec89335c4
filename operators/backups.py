"""Restore: put back the curves of any backup Action (addon/scene/backups.py), newest first."""

import bpy
from bpy.props import EnumProperty

from ..addon import jobs
from . import common
from ..addon.bridge import fcurves
from ..addon.scene import backups, controls
from ..errors import SynergistError

_NONE = "NONE"
_items = []  # Blender keeps only pointers into the strings of a dynamic enum: hold them here


def _backup_items(self, context):
    global _items
    _items = backups.items() or [(_NONE, "No backups", "Nothing has replaced any curves yet")]
    return _items


def restore(context, name=None):
    """Restore the backup Action ``name`` (default: the newest backup of the controls' active
    Action, else the newest of all). Returns (backup, target Action, stash of the replaced curves)."""
    obj = controls.find_controls(context)
    if name:
        backup = bpy.data.actions.get(name)
        if not backups.is_backup(backup):
            raise SynergistError(f"Action {name!r}: is not a Synergist backup")
    else:
        active = fcurves.active_action(obj) if obj is not None else None
        found = (backups.backups(active.name) if active is not None else []) or backups.backups()
        if not found:
            raise SynergistError("restore: there is no backup Action (nothing has replaced curves yet)")
        backup = found[0]
    id_type = backups.info(backup).get("id_type", "OBJECT")
    owner = obj if obj is not None and obj.id_type == id_type else None
    target, saved = backups.restore(backup, owner, context=context)
    return backup, target, saved


class SYNERGIST_OT_restore_backup(jobs.Operator, bpy.types.Operator):
    """Put back the curves of a backup Action (newest first); the current curves are backed up
    first, so a restore can itself be restored"""

    bl_idname = "synergist.restore_backup"
    bl_label = "Restore Curves"
    bl_options = {"REGISTER", "UNDO"}
    bl_property = "backup"

    backup: EnumProperty(name="Backup", items=_backup_items,
                         description="The backup Action to restore (newest first)")

    @classmethod
    def poll(cls, context):
        return any(backups.is_backup(a) for a in bpy.data.actions) or common.refuse(
            cls, "No backup Actions yet (Optimise, re-extraction, Reduce Keys and Restore make them)")

    def invoke(self, context, event):
        context.window_manager.invoke_search_popup(self)
        return {"RUNNING_MODAL"}

    def run(self, context):
        name = self.backup if self.properties.is_property_set("backup") else None
        if name == _NONE:
            raise SynergistError("restore: there is no backup Action")
        backup, target, saved = restore(context, name)
        msg = f"Restored {target.name} from {backup.name}" + (f" (its curves before: {saved.name})" if saved else "")
        obj = controls.find_controls(context)
        if obj is not None and fcurves.active_action(obj) == target:
            controls.bake_activation_view(obj, target, force=True)
            try:
                from ..addon.scene import simulate

                simulate.simulate_scene(context.scene)
            except SynergistError as exc:
                msg += f"; not re-simulated: {jobs.error_line(exc)}"
        self.report({"INFO"}, msg)


CLASSES = (SYNERGIST_OT_restore_backup,)
