"""Settings and results of the simulation, adaptation and optimisation: ``scene.synergist_sim``.

The rig and controls object themselves are ``scene.synergist.armature`` / ``.controls``
(addon/props/extract.py). Here: the bone mapping (empty bone names = auto-detect), each bone's
flexion axis in bone-local space (addon/scene/armature.py documents the convention), the subject's
height and mass (de Leva scaling), the muscle -> EMG mapping m1..m6, the target Action, the
adapted model, the optimiser options and the last results (r^2 per DoF).
"""

import bpy
from bpy.props import (BoolProperty, BoolVectorProperty, EnumProperty, FloatProperty,
                       FloatVectorProperty, PointerProperty, StringProperty)

from . import hooks
from ... import defaults  # the one set of defaults shared with the command line
from ...sim.thesis.description import MUSCLE_EMG

_AXIS_ITEMS = [(k, k, f"Flexion about the bone's local {k} axis") for k in ("X", "-X", "Y", "-Y", "Z", "-Z")] + [
    ("DETECTED", "Detected", "Flexion about the axis Detect Arm Bones measured (no local axis within 5°, or "
                             "within 25° but the rest geometry sides with the measured axis; its vector is shown "
                             "in the panel)")]
AXIS_PROPS = ("axis_upper_arm", "axis_forearm", "axis_hand")
_DOF_NAMES = "Shoulder, elbow, wrist"


def _invalidate(self, context):
    """The mapping, model or target changed: live mode re-gathers its cached inputs."""
    hooks.call("invalidate")


def _emg_prop(model_muscle):
    return StringProperty(name=model_muscle, default=MUSCLE_EMG[model_muscle], update=_invalidate,
                          description=f"Muscle (EMG / weight name) whose activation drives model muscle {model_muscle}; "
                                      "none (or empty): no drive, zero excitation (the command line's m6=none)")


def _show_update(self, context):
    hooks.call("show", context.scene, "SIM" if self.show_sim else "TARGET")


def _live_update(self, context):
    hooks.call("live", context.scene, self.live)


class SYNERGIST_PG_sim(bpy.types.PropertyGroup):
    # The arm model (issue 12): the thesis's three hinges, or MyoArm (addon/scene/arms/myoarm/simulate.py)
    model: EnumProperty(
        update=_invalidate, name="Model", default="thesis",
        items=[("thesis", "Thesis arm", "Three sagittal hinges, six muscles (the thesis; hinge angles on the mapped bones)"),
               ("myoarm", "MyoArm", "MyoArm (MoBL-ARMS, myo-sim): 7 arm DoF, its published muscles; full 3D "
                                    "rotations of the clavicle, upper arm, forearm and hand from the rig's rest pose")],
        description="Arm model the synergies drive")
    muscle_paths: BoolProperty(update=_invalidate, name="Muscle paths", default=False,
                               description="MyoArm: draw each muscle's path (a curve per muscle, keyed at every "
                                           "baked frame) in the collection '<rig> muscle paths'")
    # Bone mapping (names on scene.synergist.armature; empty = auto-detect)
    bone_upper_arm: StringProperty(update=_invalidate, name="Upper arm", description="Upper-arm bone (shoulder hinge); empty = auto-detect")
    bone_forearm: StringProperty(update=_invalidate, name="Forearm", description="Forearm bone (elbow hinge); empty = auto-detect")
    bone_hand: StringProperty(update=_invalidate, name="Hand", description="Hand bone (wrist hinge); empty = auto-detect")
    axis_upper_arm: EnumProperty(update=_invalidate, name="Axis", items=_AXIS_ITEMS, default="X",
                                 description="Shoulder flexion axis in the upper-arm bone's local space")
    axis_forearm: EnumProperty(update=_invalidate, name="Axis", items=_AXIS_ITEMS, default="X",
                               description="Elbow flexion axis in the forearm bone's local space")
    axis_hand: EnumProperty(update=_invalidate, name="Axis", items=_AXIS_ITEMS, default="X",
                            description="Wrist flexion axis in the hand bone's local space")
    # Detect Arm Bones' measured axes (addon/scene/armature.py detect_hinge_axes): used when an axis is "DETECTED"
    axis_upper_arm_vector: FloatVectorProperty(update=_invalidate, name="Shoulder axis", size=3, default=(1.0, 0.0, 0.0),
                                               description="Measured shoulder flexion axis, upper-arm bone-local")
    axis_forearm_vector: FloatVectorProperty(update=_invalidate, name="Elbow axis", size=3, default=(1.0, 0.0, 0.0),
                                             description="Measured elbow flexion axis, forearm bone-local")
    axis_hand_vector: FloatVectorProperty(update=_invalidate, name="Wrist axis", size=3, default=(1.0, 0.0, 0.0),
                                          description="Measured wrist flexion axis, hand bone-local")
    axes_evidence: StringProperty(name="Axes evidence", default="",
                                  description="Detect Arm Bones' evidence for each hinge axis, a line per hinge")
    height_m: FloatProperty(update=_invalidate, name="Height", default=1.769, min=0.5, max=2.5, unit="LENGTH",
                            description="Subject height, m (scales de Leva's segment masses and inertias)")
    mass_kg: FloatProperty(update=_invalidate, name="Mass", default=72.4, min=10.0, max=300.0,
                           description="Subject body mass, kg (de Leva's segment mass fractions)")
    moment_arms: EnumProperty(
        update=_invalidate, name="Moment arms", default="CONSTANT",
        items=[("CONSTANT", "Constant", "Pulley routing with a constant moment arm r (the thesis, Eq 4.3-4.7)"),
               ("WRAPPING", "Posture-dependent",
                "Tendons wrapping a cylinder of radius |r| at each joint: r while wrapped, growing "
                "with the angle past it (sim/thesis/wrapping.py)")],
        description="Muscle routing of the MuJoCo arm")
    emg_m1: _emg_prop("m1")
    emg_m2: _emg_prop("m2")
    emg_m3: _emg_prop("m3")
    emg_m4: _emg_prop("m4")
    emg_m5: _emg_prop("m5")
    emg_m6: _emg_prop("m6")

    # Target and result
    target_action: PointerProperty(update=_invalidate, name="Target", type=bpy.types.Action,
                                   description="The rig's animation to match (empty: its active Action)")
    sim_action: PointerProperty(name="Simulation", type=bpy.types.Action,
                                description="The Action holding the simulated joint angles")
    show_sim: BoolProperty(name="Show simulation", default=True, update=_show_update,
                           description="Show the simulated motion on the rig (off: the target animation)")
    r2: FloatVectorProperty(name="r²", size=3, default=(0.0, 0.0, 0.0),
                            description=f"r² of the simulated vs target angles ({_DOF_NAMES})")
    has_result: BoolProperty(name="Has result", default=False)
    sim_seconds: FloatProperty(name="Simulation time", default=0.0, description="Wall time of the last simulation, s")
    live: BoolProperty(name="Live", default=False, update=_live_update,
                       description="Re-simulate whenever a synergy key or weight changes")
    live_ms: FloatProperty(name="Live update", default=0.0,
                           description="Time of the last live update (edit -> the shown frame updated; "
                                       "the rest of the clip follows once the edits pause), ms")

    # Adaptation (thesis Eq 4.8)
    adapted_desc: StringProperty(update=_invalidate, name="Adapted model", default="",
                                 description="JSON of the adapted arm description (empty: the default from the rig)")
    myoarm_scalings: StringProperty(update=_invalidate, name="Adapted MyoArm", default="",
                                    description="JSON {group: [F0 x, l_o x]} of the muscle-group scalings Adapt "
                                                "fitted with MyoArm (sim/myoarm/adapt.py; empty: the published muscles)")
    adapt_starts: bpy.props.IntProperty(name="Starts", default=defaults.ADAPT["starts"], min=1, max=64,
                                        description="Multiple starts of the local optimiser")
    adapt_seed: bpy.props.IntProperty(name="Seed", default=0, min=0)
    adapt_r2_before: FloatVectorProperty(name="r² before", size=3)
    adapt_r2_after: FloatVectorProperty(name="r² after", size=3)

    # Coefficient optimisation (thesis 4.4)
    opt_method: EnumProperty(
        name="Method", default="KEYFRAMES",
        items=[("KEYFRAMES", "Keyframes", "Optimise the values of the c_i keys in one dynamic optimisation"),
               ("STEPWISE", "Stepwise", "The thesis's per-step static optimisation, then the activation filter")])
    opt_weights: FloatVectorProperty(name="Weights", size=3, default=(1.0, 1.0, 1.0), min=0.0,
                                     description=f"Weight of each DoF's error ({_DOF_NAMES})")
    opt_dofs: BoolVectorProperty(name="Match", size=3, default=(True, True, True),
                                 description=f"DoFs to match ({_DOF_NAMES})")
    opt_max_iter: bpy.props.IntProperty(name="Iterations", default=defaults.OPTIMISE["max_iter"], min=1, max=500,
                                        description="Most solver iterations of the keyframe method")
    opt_key_step: bpy.props.IntProperty(
        name="Key step", default=0, min=0, max=1000,
        description="0 (default): optimise your own c_i keys at their own frames; n > 0: re-key the c_i "
                    "every n simulation samples and on the last first (the command line's --key-step, "
                    f"default {defaults.OPTIMISE['key_step']}; your keys stay in the backup Action)")
    opt_reg_orig: FloatProperty(name="Keep close", default=defaults.OPTIMISE["reg_orig"], min=0.0, precision=5,
                                description="Weight keeping the c_i close to their start curves (--reg-orig)")
    opt_reg_effort: FloatProperty(name="Effort", default=defaults.OPTIMISE["reg_effort"], min=0.0, precision=6,
                                  description="Weight of the effort term, the squared activations (--reg-effort)")
    opt_r2_before: FloatVectorProperty(name="r² before", size=3)
    opt_r2_after: FloatVectorProperty(name="r² after", size=3)
    opt_has_result: BoolProperty(name="Has optimisation result", default=False)
    opt_seconds: FloatProperty(name="Optimisation time", default=0.0, description="s")
    opt_image: StringProperty(name="Picture", default="", description="Image of the original vs new c_i")
    opt_note: StringProperty(name="Re-keyed", default="",
                             description="How the last Optimise re-keyed the c_i before optimising (empty: your keys as they were)")
    myoarm_protocol: EnumProperty(
        update=_invalidate, name="Protocol", default="ALL",
        items=[("ALL", "All 7 DoF", "MyoArm: every arm DoF muscle-driven"),
               ("THESIS", "Thesis protocol", "MyoArm: shoulder elevation, elbow and wrist flexion muscle-driven, "
                                             "the other four DoF prescribed from the target Action (the command "
                                             "line's --myoarm protocol=thesis)")],
        description="Which of MyoArm's DoF the muscles drive in Simulate and Optimise")

    # Throw to Target and From Motion (issue 13: addon/scene/throw.py, addon/scene/from_motion.py)
    throw_goal: EnumProperty(
        name="Goal", default="TARGET",
        items=[("TARGET", "Target", "The ball must land on the target Empty (drag-free flight, g = 9.81 m/s²)"),
               ("SPEED", "Speed", "Release speed in m/s"),
               ("PERCENT", "+%", "Release speed as a change of the current one, in percent")])
    throw_target: PointerProperty(name="Target", type=bpy.types.Object, poll=lambda self, ob: ob.type == "EMPTY",
                                  description="Empty the ball must land on (its height is the landing height)")
    throw_speed_m_s: FloatProperty(name="Speed", default=10.0, min=0.1, max=60.0,
                                   description="Release speed goal, m/s")
    throw_speed_percent: FloatProperty(name="Change", default=10.0, min=-90.0, max=300.0,
                                       description="Release speed goal: the current release speed + this, %")
    throw_release_frame: bpy.props.IntProperty(
        name="Release frame", default=0, min=0,
        description="Scene frame of the release (0: a timeline marker named \"release\", else the recorded "
                    "release, the hand-speed peak of the target Action inside the clip)")
    throw_tolerance_m: FloatProperty(name="Tolerance", default=0.5, min=0.001, max=10.0, unit="LENGTH",
                                     description="Throw to Target succeeds only when the baked ball lands within "
                                                 "this distance of the target, m")
    throw_max_iter: bpy.props.IntProperty(name="Iterations", default=25, min=1, max=200,
                                          description="Most solver iterations of Throw to Target")
    throw_report: StringProperty(name="Throw report", default="",
                                 description="JSON of the last Throw to Target (goal, achieved, errors, landing)")
    motion_source: EnumProperty(
        name="Motion", default="AUTO",
        items=[("AUTO", "Auto", "The rig's target Action's hinge angles when there is one (what Simulate bakes and "
                                "judges), else the C3D markers of the active marker collection"),
               ("MARKERS", "C3D markers", "The joint angles of the recorded C3D markers (analysis.angles; Simulate "
                                          "still judges against the rig's Action, so its r² may differ)"),
               ("ACTION", "Target Action", "The hinge angles of the rig's target Action")],
        description="Where From Motion takes the joint-angle targets")
    motion_adapt: BoolProperty(name="Adapt arm", default=True,
                               description="Adapt the arm's parameters to the recorded motion first (stored as "
                                           "the scene's adapted model)")
    motion_refine: BoolProperty(name="Refine", default=True,
                                description="Last stage: keyframe optimisation of the c_i against the whole motion")


CLASSES = (SYNERGIST_PG_sim,)


def register():
    bpy.types.Scene.synergist_sim = PointerProperty(type=SYNERGIST_PG_sim)


def unregister():
    if hasattr(bpy.types.Scene, "synergist_sim"):
        del bpy.types.Scene.synergist_sim


def bone_names(settings):
    return (settings.bone_upper_arm, settings.bone_forearm, settings.bone_hand)


def bone_axes(settings):
    """The three flexion axes: a local axis name, or the measured vector where the axis is "DETECTED"."""
    return tuple(tuple(getattr(settings, p + "_vector")) if getattr(settings, p) == "DETECTED" else getattr(settings, p)
                 for p in AXIS_PROPS)


def set_bone_axes(settings, hinges, evidence):
    """Store Detect Arm Bones' three ``armature.HingeAxis`` (name, vector) and their ``evidence`` lines."""
    for prop, h in zip(AXIS_PROPS, hinges):
        setattr(settings, prop + "_vector", tuple(float(x) for x in h.vector))
        setattr(settings, prop, h.name)
    settings.axes_evidence = "\n".join(evidence)


def emg_map(settings):
    """{m1: 'DeltA', ...} as edited in the panel; a muscle set to none (or empty) maps to None:
    no drive (``workflows.drive.NONE``, as the command line's ``--muscle-map m6=none``)."""
    from ...workflows.drive import NONE

    out = {}
    for k in range(1, 7):
        name = getattr(settings, f"emg_m{k}").strip()
        out[f"m{k}"] = None if not name or name.lower() in NONE else name
    return out
