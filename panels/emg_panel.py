"""3D View > Synergist > EMG: recordings (condition, subject per trial), channels, the EMG chain."""

import bpy

from . import common


class SYNERGIST_UL_recordings(bpy.types.UIList):
    def draw_item(self, context, layout, data, item, icon, active_data, active_propname, index=0):
        row = layout.row(align=True)
        row.prop(item, "include", text="")
        row.prop(item, "trial", text="", emboss=False)
        row.prop(item, "condition", text="")
        row.prop(item, "subject", text="")


class SYNERGIST_UL_channels(bpy.types.UIList):
    def draw_item(self, context, layout, data, item, icon, active_data, active_propname, index=0):
        row = layout.row(align=True)
        row.prop(item, "include", text="")
        row.label(text=item.label, icon="NONE" if item.rms_v > 0 else "ERROR")
        row.prop(item, "muscle", text="")


class SYNERGIST_PT_emg(common.SynergistPanel, bpy.types.Panel):
    bl_idname = "SYNERGIST_PT_emg"
    bl_label = "EMG"
    bl_order = 1

    def draw_panel(self, context, layout, cfg):
        s = cfg.extract
        row = layout.row(align=True)
        row.operator("synergist.import_emg", icon="FILE_NEW")
        row.operator("synergist.recording_remove", text="", icon="REMOVE")
        row.operator("synergist.recordings_clear", text="", icon="TRASH")
        layout.label(text=f"Recordings ({len(s.recordings)}): include, trial, condition, subject")
        layout.template_list("SYNERGIST_UL_recordings", "", s, "recordings", s, "recording_index", rows=4)
        row = layout.row()
        row.label(text=f"Channels ({sum(c.include for c in s.channels)} of {len(s.channels)} used)")
        op = row.operator("synergist.channels_toggle", text="", icon="CHECKBOX_HLT")
        op.include = True
        op = row.operator("synergist.channels_toggle", text="", icon="CHECKBOX_DEHLT")
        op.include = False
        layout.template_list("SYNERGIST_UL_channels", "", s, "channels", s, "channel_index", rows=6)
        box = layout.box()
        box.label(text="EMG chain")
        col = box.column(align=True)
        col.prop(s, "bandpass_low_hz")
        col.prop(s, "bandpass_high_hz")
        col.prop(s, "lowpass_hz")
        col.prop(s, "bandpass_order")
        col.prop(s, "lowpass_order")
        box.prop(s, "normalise")


CLASSES = (SYNERGIST_UL_recordings, SYNERGIST_UL_channels, SYNERGIST_PT_emg)
