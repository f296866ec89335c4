"""3D View > Synergist > Study: the multi-subject study (thesis Chapter 3): source, settings,
run, the summary (best k read with Table 3.3, W_All vs W_kmeans, energy and release speed per
condition) and the selected figure as a picture."""

import bpy

from ..addon.bridge import previews
from ..addon.scene import study as study_scene
from . import common

# Table 3.3 (Kaufman & Rousseeuw): the silhouette bands.
TABLE_3_3 = ">= 0.71 strong, 0.51-0.70 reasonable, 0.25-0.50 weak, <= 0.25 none"


class SYNERGIST_PT_study(common.SynergistPanel, bpy.types.Panel):
    bl_idname = "SYNERGIST_PT_study"
    bl_label = "Study"
    bl_order = 6

    def draw_panel(self, context, layout, cfg):
        st = cfg.study
        layout.prop(st, "source", expand=True)
        if st.source == "MANIFEST":
            layout.prop(st, "manifest_path")
            box = layout.box()
            box.label(text="Batch: each trial through the steps (synergist batch)")
            box.prop(st, "batch_steps")
            box.prop(st, "batch_dir")
            box.operator("synergist.run_batch", icon="PLAY")
            if st.batch_summary:
                box.label(text=f"Last batch: {st.batch_summary}")
        else:
            layout.label(text=f"{sum(r.include for r in cfg.extract.recordings)} included recordings "
                              "(EMG panel: subject, condition)")
            col = layout.column(align=True)
            col.prop(st, "hand_marker")
            col.prop(st, "default_height_m")
            col.prop(st, "default_mass_kg")
            box = layout.box()
            row = box.row()
            row.label(text="Subjects")
            row.operator("synergist.study_subjects", text="", icon="FILE_REFRESH")
            for sub in st.subjects:
                row = box.row(align=True)
                row.label(text=sub.name)
                row.prop(sub, "height_m", text="")
                row.prop(sub, "mass_kg", text="")
        col = layout.column(align=True)
        col.prop(st, "n")
        col.prop(st, "rule")
        col.prop(st, "restarts")
        col.prop(st, "seed")
        layout.prop(st, "output_dir")
        layout.operator("synergist.run_study", icon="PLAY")
        if not st.has_result:
            layout.label(text="No study yet")
            return
        n = st.result_n
        box = layout.box()
        col = box.column(align=True)
        col.label(text=f"{st.subjects_used} subjects, {st.trials_used} trials: N = {n}, "
                       f"r2 W_All {st.r2_all:.3f} (seed {st.result_seed}, {st.seconds:.1f} s)")
        col.label(text=f"Best k = {st.best_k}: silhouette {st.silhouette:.3f}, {st.interpretation} structure")
        col.label(text=f"Table 3.3: {TABLE_3_3}")
        dots = ", ".join(f"w{i + 1} {st.w_all_vs_kmeans_dot[i]:.3f}" for i in range(min(n, len(st.w_all_vs_kmeans_dot))))
        col.label(text=f"W_All . W_kmeans: {dots}")
        col = box.column(align=True)
        col.label(text="Condition   energy of c_i   release v (m/s)   h/hs")
        for c in st.conditions:
            energy = " ".join(f"{c.energy[i]:.1f}" for i in range(min(n, len(c.energy))))
            col.label(text=f"{c.name}:   {energy}   {c.release_speed_mps:.2f}   {c.release_height:.3f}")
        layout.prop(st, "figure")
        name = study_scene.image_name(st.figure)
        if bpy.data.images.get(name) is not None:
            layout.template_icon(icon_value=previews.icon_id(name), scale=10.0)


CLASSES = (SYNERGIST_PT_study,)
