"""Study operators: run the multi-subject study (background, progress, Esc cancels) and fill
the study's subject list (height / mass) from the scene's recordings."""

import bpy

from ..addon import jobs, study_scene


class SYNERGIST_OT_run_study(jobs.JobOperator, bpy.types.Operator):
    """Run the multi-subject study (Chapter 3): synergies per subject and condition, release
    features, the common strategy by NMF on all trials and by clustering"""

    bl_idname = "synergist.run_study"
    bl_label = "Run Study"
    bl_options = {"REGISTER", "UNDO"}
    job_title = "Study"

    def prepare(self, context):
        self._inputs = inputs = study_scene.build_inputs(context)  # reads bpy: main thread
        return lambda progress, cancelled: study_scene.compute(inputs, progress, cancelled)

    def apply(self, context, result):
        summary = study_scene.apply(context, self._inputs, result)
        dots = ", ".join(f"{d:.3f}" for d in summary["w_all_vs_kmeans_dot"])
        self.report({"INFO"}, f"Study: N = {summary['n']}, best k = {summary['best_k']} "
                              f"(silhouette {summary['silhouette']:.3f}, {summary['interpretation']}); "
                              f"W_All . W_kmeans = {dots}")
        return {"FINISHED"}


class SYNERGIST_OT_study_subjects(bpy.types.Operator):
    """Add the subjects of the included recordings to the study's subject list (default
    height and mass), to set each subject's height and mass"""

    bl_idname = "synergist.study_subjects"
    bl_label = "Subjects from Recordings"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        added = study_scene.sync_subjects(context)
        self.report({"INFO"}, f"{added} subject(s) added")
        return {"FINISHED"}


CLASSES = (SYNERGIST_OT_run_study, SYNERGIST_OT_study_subjects)
