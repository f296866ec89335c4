"""Settings and summary of the multi-subject study (thesis Chapter 3): ``scene.synergist_study``.

Inputs: the source (a manifest file, or the scene's recordings list with its subject and
condition columns), the model order (0 = by rule), NMF restarts and seed, the hand marker and
the subjects' height (m) / mass (kg) for the scene route, an optional output folder. Outputs
(set by :func:`addon.study_scene.apply`, saved in the .blend): the summary numbers shown by the
Study panel; the full result is the Text datablock "Synergist study.json".
"""

import bpy
from bpy.props import (BoolProperty, CollectionProperty, EnumProperty, FloatProperty,
                       FloatVectorProperty, IntProperty, PointerProperty, StringProperty)

from .enums import NMF_RULE_ITEMS

# Thesis cohort means (3.2): 1.769 m, 72.4 kg.
DEFAULT_HEIGHT_M = 1.769
DEFAULT_MASS_KG = 72.4
MAX_N = 8  # size of the per-synergy vectors below


class SYNERGIST_PG_study_subject(bpy.types.PropertyGroup):
    """Stature and mass of one subject of the scene's recordings (``name`` is the subject)."""

    height_m: FloatProperty(name="Height", default=DEFAULT_HEIGHT_M, min=0.5, max=2.5, unit="LENGTH",
                            description="Subject height, m (normalises the release height, Eq 3.4)")
    mass_kg: FloatProperty(name="Mass", default=DEFAULT_MASS_KG, min=10.0, max=250.0,
                           description="Subject mass, kg")


class SYNERGIST_PG_study_condition(bpy.types.PropertyGroup):
    """Result summary of one condition (``name`` is the condition, e.g. 4m)."""

    energy: FloatVectorProperty(name="Energy", size=MAX_N, default=(0.0,) * MAX_N,
                                description="Eq 3.8 energy of each c_i of C_All, mean over subjects")
    release_speed_mps: FloatProperty(name="Release speed", description="Mean peak hand speed, m/s")
    release_height: FloatProperty(name="Release height", description="Mean hand height / stature at release")


_figure_items_cache = {"key": None, "items": []}  # Blender needs the item strings kept alive


def _figure_items(self, context):
    """The figure enum's items, rebuilt only when the figure list changed (not on each redraw)."""
    if _figure_items_cache["key"] != self.figure_names:
        names = [n for n in self.figure_names.split(",") if n]
        items = [(n, n.replace("_", " "), f"Figure {n} of the last study") for n in names]
        _figure_items_cache.update(key=self.figure_names, items=items or [("NONE", "None", "No study yet")])
    return _figure_items_cache["items"]


class SYNERGIST_PG_study(bpy.types.PropertyGroup):
    source: EnumProperty(
        name="Source", default="SCENE",
        items=[("SCENE", "Scene recordings", "The recordings list of the EMG panel (subject and condition columns)"),
               ("MANIFEST", "Manifest", "A study manifest file (.csv or .toml) naming the trial files")])
    manifest_path: StringProperty(name="Manifest", subtype="FILE_PATH",
                                  description="Study manifest (.csv or .toml; format in analysis/study/manifest.py)")
    n: IntProperty(name="Synergies", default=0, min=0, max=MAX_N,
                   description="Common number of synergies (0 = the most frequent per-subject choice of the rule)")
    rule: EnumProperty(name="Rule", default="SLOPE", items=NMF_RULE_ITEMS)
    restarts: IntProperty(name="Restarts", default=10, min=1, max=100,
                          description="NMF runs per model from seeded starts (best kept)")
    seed: IntProperty(name="Seed", default=0, min=0, description="Seed of the NMF and k-means++ starts")
    hand_marker: StringProperty(name="Hand marker", default="RHAND",
                                description="Marker label of the hand (scene recordings; thesis: RCAR)")
    default_height_m: FloatProperty(name="Default height", default=DEFAULT_HEIGHT_M, min=0.5, max=2.5,
                                    unit="LENGTH", description="Height, m, of subjects not in the subject list")
    default_mass_kg: FloatProperty(name="Default mass", default=DEFAULT_MASS_KG, min=10.0, max=250.0,
                                   description="Mass, kg, of subjects not in the subject list")
    subjects: CollectionProperty(type=SYNERGIST_PG_study_subject)
    output_dir: StringProperty(name="Output folder", subtype="DIR_PATH",
                               description="Optional: also write study.json and the PNG figures here")
    # Batch (synergist batch over the manifest's trials; cli/batch_run.py)
    batch_steps: StringProperty(name="Steps", default="angles; motion-synergies",
                                description="Verbs with their options, separated by ';' (angles, extract, "
                                            "motion-synergies, simulate, optimise, direct), as `synergist batch --steps`")
    batch_dir: StringProperty(name="Batch folder", subtype="DIR_PATH",
                              description="One folder per trial and batch.json; a rerun resumes (finished trials skipped)")
    batch_summary: StringProperty(name="Last batch", description="Counts of the last batch run")

    # Result summary (set by the Run Study operator)
    has_result: BoolProperty(name="Has result", default=False)
    figure_names: StringProperty(name="Figures", description="Comma-separated figure names of the last study")
    figure: EnumProperty(name="Figure", items=_figure_items, description="Figure shown in the panel")
    result_n: IntProperty(name="N", default=0, description="Number of synergies of the last study")
    subjects_used: IntProperty(name="Subjects", default=0)
    trials_used: IntProperty(name="Trials", default=0)
    best_k: IntProperty(name="Best k", default=0, description="k of the highest mean silhouette (method 2)")
    silhouette: FloatProperty(name="Silhouette", default=0.0, description="Mean silhouette at best k (Eq 3.9)")
    interpretation: StringProperty(name="Interpretation", description="Table 3.3 reading of the silhouette")
    w_all_vs_kmeans_dot: FloatVectorProperty(name="W_All . W_kmeans", size=MAX_N, default=(0.0,) * MAX_N,
                                             description="Normalised dot product of W_All and W_kmeans columns")
    r2_all: FloatProperty(name="r2 W_All", default=0.0, description="r^2 of NMF on all trials (method 1)")
    conditions: CollectionProperty(type=SYNERGIST_PG_study_condition)
    result_seed: IntProperty(name="Seed used", default=0)
    seconds: FloatProperty(name="Time", default=0.0, description="Analysis time, s")


CLASSES = (SYNERGIST_PG_study_subject, SYNERGIST_PG_study_condition, SYNERGIST_PG_study)


def register():
    bpy.types.Scene.synergist_study = PointerProperty(type=SYNERGIST_PG_study)


def unregister():
    if hasattr(bpy.types.Scene, "synergist_study"):
        del bpy.types.Scene.synergist_study
