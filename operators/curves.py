"""Coefficient and weight curves: key reduction, trial selection, constant / keyed weights."""

import bpy
from bpy.props import BoolProperty, StringProperty

from ..addon import controls, fcurves
from ..addon.jobs import error_line
from ..errors import SynergistError


def _controls_or_report(op, context):
    obj = controls.find_controls(context)
    if obj is None:
        op.report({"ERROR"}, "No Synergist controls object in the scene (extract synergies first)")
    return obj


def _active_trial_or_report(op, context):
    """(controls object, its active trial Action), or (None, None) after reporting why."""
    obj = _controls_or_report(op, context)
    action = fcurves.active_action(obj) if obj else None
    if obj is not None and action is None:
        op.report({"ERROR"}, f"{obj.name}: no active trial Action (select a trial first)")
    return (obj, action) if action is not None else (None, None)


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
        out[action.name] = controls.reduce_coefficients(obj, action, tol)
        controls.bake_activation_view(obj, action)
    return out


def reset_weights(obj, action):
    """Constant weight curves (one key at the Action's first frame) from the extraction's W."""
    result = controls.get_result(obj)
    if not result:
        raise SynergistError(f"{obj.name}: has no extraction result to take W from")
    f0 = controls.action_frames(action)[0]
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


class SYNERGIST_OT_select_trial(bpy.types.Operator):
    """Show this trial's coefficient curves (make its Action active on the controls object)"""

    bl_idname = "synergist.select_trial"
    bl_label = "Select Trial"
    bl_options = {"REGISTER", "UNDO"}

    action: StringProperty(name="Action")

    def execute(self, context):
        obj = _controls_or_report(self, context)
        action = bpy.data.actions.get(self.action)
        if obj is None:
            return {"CANCELLED"}
        if action is None:
            self.report({"ERROR"}, f"Action {self.action!r}: not found")
            return {"CANCELLED"}
        select_trial(context, obj, action)
        return {"FINISHED"}


class SYNERGIST_OT_reduce_keys(bpy.types.Operator):
    """Re-key the synergy coefficient curves from the dense result within the key tolerance
    (replaces edits of those curves)"""

    bl_idname = "synergist.reduce_keys"
    bl_label = "Reduce Keys"
    bl_options = {"REGISTER", "UNDO"}

    all_trials: BoolProperty(name="All trials", default=False)

    def invoke(self, context, event):
        obj = controls.find_controls(context)
        action = fcurves.active_action(obj) if obj else None
        if action is not None and controls.is_edited(obj, action):
            return context.window_manager.invoke_confirm(self, event)
        return self.execute(context)

    def execute(self, context):
        obj = _controls_or_report(self, context)
        if obj is None:
            return {"CANCELLED"}
        actions = controls.trial_actions(obj) if self.all_trials else [fcurves.active_action(obj)]
        if not actions or actions[0] is None:
            self.report({"ERROR"}, f"{obj.name}: no trial Action")
            return {"CANCELLED"}
        try:
            counts = reduce_keys(context, obj, actions, context.scene.synergist.key_tolerance)
        except SynergistError as exc:
            self.report({"ERROR"}, error_line(exc))
            return {"CANCELLED"}
        first = next(iter(counts.values()))
        self.report({"INFO"}, f"{len(counts)} Action(s) re-keyed; keys per synergy {first}")
        return {"FINISHED"}


class SYNERGIST_OT_reset_weights(bpy.types.Operator):
    """Make every weight curve of the active trial constant again, at the extracted W"""

    bl_idname = "synergist.reset_weights"
    bl_label = "Constant Weights"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        obj, action = _active_trial_or_report(self, context)
        if action is None:
            return {"CANCELLED"}
        try:
            reset_weights(obj, action)
        except SynergistError as exc:
            self.report({"ERROR"}, error_line(exc))
            return {"CANCELLED"}
        return {"FINISHED"}


class SYNERGIST_OT_key_weights(bpy.types.Operator):
    """Key all weights at the current frame (time-varying synergies W(t))"""

    bl_idname = "synergist.key_weights"
    bl_label = "Key Weights Here"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        obj, action = _active_trial_or_report(self, context)
        if action is None:
            return {"CANCELLED"}
        n = key_weights(obj, action, float(context.scene.frame_current))
        self.report({"INFO"}, f"Keyed {n} weights at frame {context.scene.frame_current}")
        return {"FINISHED"}


class SYNERGIST_OT_bake_activations(bpy.types.Operator):
    """Re-bake the locked activation curves of the active trial (they also follow edits by themselves)"""

    bl_idname = "synergist.bake_activations"
    bl_label = "Refresh Activations"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        obj, action = _active_trial_or_report(self, context)
        if action is None:
            return {"CANCELLED"}
        controls.bake_activation_view(obj, action, force=True)
        return {"FINISHED"}


CLASSES = (SYNERGIST_OT_select_trial, SYNERGIST_OT_reduce_keys, SYNERGIST_OT_reset_weights,
           SYNERGIST_OT_key_weights, SYNERGIST_OT_bake_activations)
