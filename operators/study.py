"""Study operators: run the multi-subject study (background, progress, Esc cancels) and fill
the study's subject list (height / mass) from the scene's recordings."""

import bpy

from ..addon import jobs
from ..addon.props import settings
from ..addon.scene import study
from . import common


class SYNERGIST_OT_run_study(jobs.JobOperator, bpy.types.Operator):
    """Run the multi-subject study (Chapter 3): synergies per subject and condition, release
    features, the common strategy by NMF on all trials and by clustering"""

    bl_idname = "synergist.run_study"
    bl_label = "Run Study"
    bl_options = {"REGISTER", "UNDO"}
    job_title = "Study"

    @classmethod
    def can_run(cls, context):
        if context.scene is None:
            return False
        st = settings(context).study
        if st.source == "MANIFEST":
            return bool(st.manifest_path.strip()) or common.refuse(cls, "study: no manifest file is set (Study panel > Manifest)")
        return common.has_recordings(cls, context)

    def gather(self, context):
        return study.build_inputs(context)  # reads bpy: main thread

    compute = staticmethod(study.compute)

    def apply(self, context, inputs, result):
        summary = study.apply(context, inputs, result)
        dots = ", ".join(f"{d:.3f}" for d in summary["w_all_vs_kmeans_dot"])
        self.report({"INFO"}, f"Study: N = {summary['n']}, best k = {summary['best_k']} "
                              f"(silhouette {summary['silhouette']:.3f}, {summary['interpretation']}); "
                              f"W_All . W_kmeans = {dots}")


class SYNERGIST_OT_study_subjects(jobs.Operator, bpy.types.Operator):
    """Add the subjects of the included recordings to the study's subject list (default
    height and mass), to set each subject's height and mass"""

    bl_idname = "synergist.study_subjects"
    bl_label = "Subjects from Recordings"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return common.has_recordings(cls, context)

    def run(self, context):
        added = study.sync_subjects(context)
        self.report({"INFO"}, f"{added} subject(s) added")


class SYNERGIST_OT_run_batch(jobs.JobOperator, bpy.types.Operator):
    """Run the manifest's trials (or a folder's recordings) through the batch steps on a local
    pool (Dask when installed in Blender's Python), one folder per trial and batch.json in the
    batch folder; Esc stops it and keeps the finished trials; a rerun resumes"""

    bl_idname = "synergist.run_batch"
    bl_label = "Run Batch"
    bl_options = {"REGISTER"}
    job_title = "Batch"

    @classmethod
    def can_run(cls, context):
        if context.scene is None:
            return False
        st = settings(context).study
        if not st.manifest_path.strip():
            return common.refuse(cls, "batch: no manifest is set (Study panel > Manifest)")
        return bool(st.batch_dir.strip()) or common.refuse(cls, "batch: no batch folder is set")

    def gather(self, context):
        return study.build_batch_inputs(context)

    compute = staticmethod(study.compute_batch)

    def apply(self, context, inputs, result):
        line = study.apply_batch(context, inputs, result)
        level = {"WARNING"} if result["failed"] else {"INFO"}
        self.report(level, f"Batch: {line}; the study now reads {result['index']}")


CLASSES = (SYNERGIST_OT_run_study, SYNERGIST_OT_study_subjects, SYNERGIST_OT_run_batch)
