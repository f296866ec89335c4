"""Scene- and object-level settings of Synergist (saved in the .blend).

``scene.synergist`` (:class:`SYNERGIST_PG_settings`): the recordings list (one row per trial
file, with its condition and subject), the EMG channel list (label in the file -> muscle name,
include toggle), the import options, the EMG chain and NMF settings (thesis defaults, METHOD.md
section 2 and 4), and the key-reduction tolerance (a running job's status is on the
WindowManager: addon/jobs.py).
``obj.synergist`` (:class:`SYNERGIST_PG_controls`) marks a controls object and records what its
curves came from (muscles, N, the recordings used); the extraction result (r^2 / VAF curves,
dense C) is stored as ID properties next to it (see addon/scene/controls.py).
"""

import bpy
from bpy.props import (BoolProperty, CollectionProperty, EnumProperty, FloatProperty,
                       IntProperty, PointerProperty, StringProperty)

from .enums import IMPORT_SCALE_ITEMS, NMF_RULE_ITEMS, RATE_MODE_ITEMS

from ... import defaults  # the one set of defaults shared with the command line


class SYNERGIST_PG_channel(bpy.types.PropertyGroup):
    """One analog channel label found in the EMG files."""

    label: StringProperty(name="Label", description="Channel label as stored in the file")
    muscle: StringProperty(name="Muscle", description="Muscle name used for this channel "
                           "(pre-filled from the label; the weights are named after it)")
    include: BoolProperty(name="Include", default=True, description="Use this channel as a muscle")
    rms_v: FloatProperty(name="RMS", default=0.0, unit="NONE",
                         description="RMS of the raw signal in V over the first file (0 = dead channel)")


class SYNERGIST_PG_recording(bpy.types.PropertyGroup):
    """One trial file (C3D or CSV)."""

    filepath: StringProperty(name="File", subtype="FILE_PATH")
    trial: StringProperty(name="Trial", description="Trial name (names its Action)")
    condition: StringProperty(name="Condition", description="Task condition, e.g. 2m")
    subject: StringProperty(name="Subject", default="S01")
    include: BoolProperty(name="Include", default=True, description="Use this trial in the extraction")
    markers: StringProperty(name="Markers", description="Collection of this trial's marker empties")


def _armature_poll(self, obj):
    return obj.type == "ARMATURE"


def _empty_poll(self, obj):
    return obj.type == "EMPTY"


class SYNERGIST_PG_settings(bpy.types.PropertyGroup):
    recordings: CollectionProperty(type=SYNERGIST_PG_recording)
    recording_index: IntProperty(name="Recording", default=0)
    channels: CollectionProperty(type=SYNERGIST_PG_channel)
    channel_index: IntProperty(name="Channel", default=0)

    # Import
    rate_mode: EnumProperty(name="Frame rate", default="AUTO", items=RATE_MODE_ITEMS)
    import_scale: EnumProperty(name="Import scale", default="AUTO", items=IMPORT_SCALE_ITEMS)
    character: StringProperty(name="Character", default="Character",
                              description="Character name (names the controls object '<character> Synergist')")
    armature: PointerProperty(name="Armature", type=bpy.types.Object, poll=_armature_poll,
                              description="Armature whose arm bones follow the marker empties")
    drive_arm: BoolProperty(name="Drive arm from markers", default=False,
                            description="After a C3D import, bake the arm bones' rotations from the markers")
    new_arm: BoolProperty(name="New stick arm", default=False,
                          description="Drive Arm without a character: bake onto a new stick armature "
                                      "(off: the picked armature, or the active one)")

    # EMG chain (thesis 3.2.3): band-pass, full-wave rectify, low-pass envelope
    bandpass_low_hz: FloatProperty(name="Band-pass low", default=10.0, min=0.1, max=1000.0,
                                   description="Band-pass lower cut-off, Hz")
    bandpass_high_hz: FloatProperty(name="Band-pass high", default=450.0, min=1.0, max=5000.0,
                                    description="Band-pass upper cut-off, Hz (clipped below Nyquist)")
    lowpass_hz: FloatProperty(name="Envelope low-pass", default=6.0, min=0.1, max=100.0,
                              description="Low-pass cut-off of the rectified signal, Hz")
    bandpass_order: IntProperty(name="Band-pass order", default=2, min=1, max=8,
                                description="Butterworth order of the band-pass (applied zero-phase)")
    lowpass_order: IntProperty(name="Low-pass order", default=4, min=1, max=8,
                               description="Butterworth order of the envelope low-pass (applied zero-phase)")
    normalise: EnumProperty(
        name="Normalise", default="SUBJECT",
        items=[("SUBJECT", "Per subject", "Divide each muscle by its peak over all trials of the subject"),
               ("NONE", "None", "Keep the envelope amplitudes")])

    # NMF model order (thesis 3.4)
    n_mode: EnumProperty(name="N", default="AUTO",
                         items=[("AUTO", "Auto", "Choose N with a rule"), ("FIXED", "Fixed", "Use a fixed N")])
    n_rule: EnumProperty(name="Rule", default="SLOPE", items=NMF_RULE_ITEMS)
    vaf_threshold: FloatProperty(name="VAF threshold", default=0.90, min=0.5, max=1.0)
    n_fixed: IntProperty(name="Synergies", default=2, min=1, max=32)
    n_max: IntProperty(name="Max N", default=defaults.EXTRACT["n_max"], min=1, max=32,
                       description="Largest N tried (never more than the muscles)")
    restarts: IntProperty(name="Restarts", default=defaults.EXTRACT["restarts"], min=1, max=100,
                          description="NMF runs per N from different seeded starts (best kept)")
    seed: IntProperty(name="Seed", default=0, min=0)
    n_override: IntProperty(name="Use N", default=0, min=0, max=32,
                            description="Override the chosen N (0 = use the rule's choice)")

    # Curves
    key_tolerance: FloatProperty(name="Key tolerance", default=0.01, min=0.0, max=0.5, precision=4,
                                 description="Largest error of the reduced keys vs the dense curve "
                                             "(fraction of full scale 0..1)")
    controls: PointerProperty(name="Controls", type=bpy.types.Object, poll=_empty_poll,
                              description="The character's controls object")


class SYNERGIST_PG_controls(bpy.types.PropertyGroup):
    """Marks an object as a controls object and records what built it."""

    is_controls: BoolProperty(name="Controls object", default=False)
    character: StringProperty(name="Character")
    muscles: StringProperty(name="Muscles", description="Comma-separated muscle names, in W's row order")
    n_synergies: IntProperty(name="Synergies", default=0, min=0)
    recordings: StringProperty(name="Recordings", description="Files used by the last extraction (JSON list)")
    rate_hz: FloatProperty(name="Rate", default=100.0, description="Sample rate of the dense C, Hz")


CLASSES = (SYNERGIST_PG_channel, SYNERGIST_PG_recording, SYNERGIST_PG_settings, SYNERGIST_PG_controls)


def register():
    bpy.types.Scene.synergist = PointerProperty(type=SYNERGIST_PG_settings)
    bpy.types.Object.synergist = PointerProperty(type=SYNERGIST_PG_controls)


def unregister():
    for owner in (bpy.types.Scene, bpy.types.Object):
        if hasattr(owner, "synergist"):
            del owner.synergist
