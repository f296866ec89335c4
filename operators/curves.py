"""Coefficient and weight curves: key reduction, trial selection, constant / keyed weights."""

import bpy
from bpy.props import BoolProperty, StringProperty

from ..addon import jobs
from ..addon.bridge import fcurves
from ..addon.props import settings
from ..addon.scene import backups, controls
from ..errors import SynergistError
from . import common


def active_trial(context):
    """(controls object, its active trial Action); a SynergistError says what is missing."""
    obj = controls.find_controls(context)
    if obj is None:
        raise SynergistError("No Synergist controls object in the scene (extract synergies first)")
    action = fcurves.active_action(obj)
    if action is None:
        raise SynergistError(f"{obj.name}: no active trial Action (select a trial first)")
    return obj, action


def select_trial(context, obj, action):
    """Make ``action`` the controls object's active Action and frame the scene to it."""
    fcurves.assign(obj, action)
    frames = controls.action_frames(action)
    context.scene.frame_start, context.scene.frame_end = int(frames[0]), int(frames[-1])
    controls.bake_activation_view(obj, action)


def reduce_keys(context, obj, actions, tol):
    """Re-key the synergy curves of ``actions`` from their dense C; returns keys per Action."""
    out = {}
    for action in actions:
        backups.stash(action, "Reduce Keys", obj.id_type, context=context)
        out[action.name] = controls.reduce_coefficients(obj, action, tol)
        controls.bake_activation_view(obj, action)
    return out


def reset_weights(obj, action):
    """Constant weight curves (one key at the Action's first frame) from the extraction's W."""
    result = controls.get_result(obj)
    if not result:
        raise SynergistError(f"{obj.name}: has no extraction result to take W from")
    f0 = controls.action_frames(action)[0]
    backups.stash(action, "Constant Weights", obj.id_type)
    for j, m in enumerate(result["muscles"]):
        for i in range(1, result["n"] + 1):
            controls.set_weight_keys(obj, action, m, i, [f0], [result["W"][j][i - 1]])
    controls.bake_activation_view(obj, action)


def key_weights(obj, action, frame):
    """Key every weight at ``frame`` with its current value (W becomes time-varying there)."""
    n = 0
    for m in controls.muscles_of(obj):
        for i in range(1, controls.n_of(obj) + 1):
            prop = controls.weight_prop(m, i)
            fc = fcurves.ensure(action, controls.path(prop), group="Weights", id_data=obj)
            value = fcurves.evaluate(fc, [frame])[0] if len(fc.keyframe_points) else obj[prop]
            fc.keyframe_points.insert(frame, float(value))
            n += 1
    return n


class SYNERGIST_OT_select_trial(jobs.Operator, bpy.types.Operator):
    """Show this trial's coefficient curves (make its Action active on the controls object)"""

    bl_idname = "synergist.select_trial"
    bl_label = "Select Trial"
    bl_options = {"REGISTER", "UNDO"}

    action: StringProperty(name="Action")

    @classmethod
    def poll(cls, context):
        return common.has_controls(cls, context)

    def run(self, context):
        obj = controls.find_controls(context)
        action = bpy.data.actions.get(self.action)
        if action is None:
            raise SynergistError(f"Action {self.action!r}: not found")
        select_trial(context, obj, action)


class SYNERGIST_OT_reduce_keys(jobs.Operator, bpy.types.Operator):
    """Re-key the synergy coefficient curves from the dense result within the key tolerance
    (replaces edits of those curves)"""

    bl_idname = "synergist.reduce_keys"
    bl_label = "Reduce Keys"
    bl_options = {"REGISTER", "UNDO"}

    all_trials: BoolProperty(name="All trials", default=False)

    @classmethod
    def poll(cls, context):
        return common.has_controls(cls, context)

    def invoke(self, context, event):
        obj = controls.find_controls(context)
        action = fcurves.active_action(obj) if obj else None
        if action is not None and controls.is_edited(obj, action):
            return context.window_manager.invoke_confirm(self, event)
        return self.execute(context)

    def run(self, context):
        obj = controls.find_controls(context)
        actions = controls.trial_actions(obj) if self.all_trials else [fcurves.active_action(obj)]
        if not actions or actions[0] is None:
            raise SynergistError(f"{obj.name}: no trial Action")
        counts = reduce_keys(context, obj, actions, settings(context).extract.key_tolerance)
        first = next(iter(counts.values()))
        self.report({"INFO"}, f"{len(counts)} Action(s) re-keyed; keys per synergy {first}")
        if backups.last_pruned:
            self.report({"WARNING"}, backups.prune_notice(actions[-1].name, backups.last_pruned, backups.limit(context)))


class SYNERGIST_OT_reset_weights(jobs.Operator, bpy.types.Operator):
    """Make every weight curve of the active trial constant again, at the extracted W"""

    bl_idname = "synergist.reset_weights"
    bl_label = "Constant Weights"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return common.has_controls(cls, context)

    def run(self, context):
        reset_weights(*active_trial(context))


class SYNERGIST_OT_key_weights(jobs.Operator, bpy.types.Operator):
    """Key all weights at the current frame (time-varying synergies W(t))"""

    bl_idname = "synergist.key_weights"
    bl_label = "Key Weights Here"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return common.has_controls(cls, context)

    def run(self, context):
        n = key_weights(*active_trial(context), float(context.scene.frame_current))
        self.report({"INFO"}, f"Keyed {n} weights at frame {context.scene.frame_current}")


class SYNERGIST_OT_bake_activations(jobs.Operator, bpy.types.Operator):
    """Re-bake the locked activation curves of the active trial (they also follow edits by themselves)"""

    bl_idname = "synergist.bake_activations"
    bl_label = "Refresh Activations"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return common.has_controls(cls, context)

    def run(self, context):
        controls.bake_activation_view(*active_trial(context), force=True)


CLASSES = (SYNERGIST_OT_select_trial, SYNERGIST_OT_reduce_keys, SYNERGIST_OT_reset_weights,
           SYNERGIST_OT_key_weights, SYNERGIST_OT_bake_activations)
