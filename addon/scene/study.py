"""The multi-subject study (thesis Chapter 3) from the Study panel's settings (headless).

Three steps, so that the operator can run the slow middle one in a worker thread:

1. :func:`build_inputs` (main thread) reads ``scene.synergist_study``: the study is read from
   a manifest (``analysis.study.read_manifest``) or built from the scene's recordings list
   (:func:`study_from_scene`: subject and condition columns, the EMG panel's channel map,
   heights / masses from the subject list or the defaults, the hand-marker label);
2. :func:`compute` (any thread, never touches bpy) runs ``analysis.study.analyse`` and
   renders ``analysis.plots.study_figures``; a cancelled ``progress`` stops it (raises
   :class:`errors.Cancelled`) and nothing is applied;
3. :func:`apply` (main thread) stores the result JSON in the Text datablock
   "Synergist study.json", the figures as packed images "Synergist study <figure>", the
   summary in ``scene.synergist_study``, and optionally study.json + PNGs in the output folder.

:func:`run_study` does all three (tests, the demo, scripts).
"""

import json
import re
from pathlib import Path

import bpy

from ...errors import SynergistError
from ..bridge import previews
from ..jobs import as_progress
from ..props.enums import NMF_RULE_CODES
from ..props import preferences
from ..props.study import MAX_N
from ..props import settings

TEXT_NAME = "Synergist study.json"
IMAGE_PREFIX = "Synergist study "


def image_name(figure):
    return IMAGE_PREFIX + figure


def sync_subjects(context):
    """Add a row (default height / mass) to the study's subject list for every subject of the
    scene's included recordings that has none. Returns the number added."""
    st = settings(context).study
    known = {row.name for row in st.subjects}
    added = 0
    for r in settings(context).extract.recordings:
        name = r.subject or "S01"
        if r.include and name not in known:
            row = st.subjects.add()
            row.name, row.height_m, row.mass_kg = name, st.default_height_m, st.default_mass_kg
            known.add(name)
            added += 1
    return added


def _condition_key(cond):
    """Natural order of condition labels: 2m < 4m < 10m; non-numeric ones after, by name."""
    m = re.match(r"\s*(\d+(?:[.,]\d+)?)", cond)
    return (0, float(m.group(1).replace(",", ".")), cond) if m else (1, 0.0, cond)


def study_from_scene(context):
    """An unloaded ``analysis.study.Study`` of the scene's included recordings (no file is read)."""
    from ...analysis.study import Study, Trial
    from .extract import build_spec

    scene = context.scene
    st = settings(scene).study
    spec = build_spec(context)  # included files and channel map; errors name the channel
    muscles = list(spec["channels"].values())
    by_muscle = {muscle: label for label, muscle in spec["channels"].items()}
    rows = {row.name: row for row in st.subjects}
    hand = st.hand_marker.strip()
    if not hand:
        raise SynergistError("study: the hand marker label is empty (Study panel > Hand marker)")
    study = Study(muscles=muscles, name=f"{scene.name} study", source=f"scene {scene.name!r} recordings",
                  lowpass_hz=float(settings(scene).extract.lowpass_hz))
    for f in spec["files"]:
        if not f["condition"].strip():
            raise SynergistError(f"{f['path']}: recording {f['trial']!r} has no condition "
                                 "(set it in the EMG panel's recordings list)")
        if not Path(f["path"]).is_file():
            raise SynergistError(f"{f['path']}: recording {f['trial']!r}: no such file")
        name = f["subject"]
        if study.subject(name) is None:
            row = rows.get(name)
            study.add_subject(name, row.height_m if row else st.default_height_m,
                              row.mass_kg if row else st.default_mass_kg, hand_marker=hand,
                              channels=dict(by_muscle))
        study.add_trial(name, Trial(name=f["trial"], condition=f["condition"].strip(), file=f["path"]))
    study.conditions.sort(key=_condition_key)
    return study.validate()


def build_inputs(context):
    """The study and analysis settings as plain data (main thread; errors as SynergistError)."""
    from ...analysis import study as study_core
    from .extract import bpy_abspath

    st = settings(context).study
    if st.source == "MANIFEST":
        if not st.manifest_path.strip():
            raise SynergistError("study: no manifest file is set (Study panel > Manifest)")
        from ...workflows import batch_study

        path = bpy_abspath(st.manifest_path)
        study = (batch_study.study_from_batch(path) if batch_study.is_batch_index(path)
                 else study_core.read_manifest(path))
    else:
        study = study_from_scene(context)
    output_dir = bpy_abspath(st.output_dir) if st.output_dir.strip() else ""
    if output_dir:
        package = Path(__file__).resolve().parents[2]  # the extension root
        out = Path(output_dir).resolve()
        if out == package or package in out.parents:
            raise SynergistError(f"study: output folder {output_dir} is inside the extension's folder")
    return {"study": study, "n": st.n or None, "rule": NMF_RULE_CODES[st.rule], "restarts": int(st.restarts),
            "seed": int(st.seed), "output_dir": output_dir, "workers": preferences.worker_threads(context)}


def compute(inputs, progress=None):
    """Run the analysis and render the figures (no bpy). Returns {"result", "figures"};
    raises errors.Cancelled when ``progress`` (a jobs.Progress) is cancelled."""
    from ...analysis import plots
    from ...analysis import study as study_core

    progress = as_progress(progress)
    state = {"fraction": 0.0}

    def report(*args):
        """The analysis' progress: (fraction, message) scaled into 0..0.9 of the job."""
        if len(args) >= 2 and isinstance(args[0], (int, float)):
            state["fraction"] = 0.9 * float(args[0])
            message = args[1]
        else:  # a message-only report keeps the last fraction
            message = args[0] if args else ""
        progress(state["fraction"], str(message).strip())

    progress(0.0, "loading the study")
    result = study_core.analyse(inputs["study"], n=inputs["n"], rule=inputs["rule"],
                                restarts=inputs["restarts"], seed=inputs["seed"],
                                workers=inputs.get("workers"), progress=report)
    progress(0.9, "figures")
    figures = plots.study_figures(result)
    progress(1.0, "done")
    return {"result": result, "figures": figures}


def apply(context, inputs, out):
    """Write the result into the file (main thread). Returns the summary dict."""
    from ...analysis import plots

    result, figures = out["result"], out["figures"]
    if inputs.get("output_dir"):
        folder = Path(inputs["output_dir"])
        paths = plots.write_figures(figures, folder)
        result = dict(result, figures={k: Path(p).name for k, p in paths.items()})
        (folder / "study.json").write_text(json.dumps(result, indent=1))
    text = bpy.data.texts.get(TEXT_NAME) or bpy.data.texts.new(TEXT_NAME)
    text.clear()
    text.write(json.dumps(result, indent=1))
    text.use_fake_user = True
    keep = {image_name(name) for name in figures}
    for img in [i for i in bpy.data.images if i.name.startswith(IMAGE_PREFIX) and i.name not in keep]:
        bpy.data.images.remove(img)  # figures of an earlier study with another N
    for name, rgba in figures.items():
        previews.image_from_rgba(image_name(name), rgba)
    return _set_summary(settings(context).study, result, list(figures))


def _set_summary(st, result, figure_names):
    clus = result["clustering"]
    n = int(result["n"])
    st.has_result = True
    st.result_n = n
    st.subjects_used = len(result["subjects"])
    st.trials_used = sum(s["trials"] for s in result["subjects"])
    st.best_k = int(clus["best_k"])
    st.silhouette = float(clus["best_silhouette"])
    st.interpretation = clus["interpretation"]
    dots = list(clus["w_all_vs_kmeans_dot"] or [])[:MAX_N]
    st.w_all_vs_kmeans_dot = [float(d) for d in dots] + [0.0] * (MAX_N - len(dots))
    st.r2_all = float(result["common"]["r2"])
    st.result_seed = int(result["settings"]["seed"])
    st.seconds = float(result["seconds"])
    st.conditions.clear()
    for c in result["conditions"]:
        row = st.conditions.add()
        row.name = c
        e = list(result["energy_by_condition"][c])[:MAX_N]
        row.energy = [float(x) for x in e] + [0.0] * (MAX_N - len(e))
        row.release_speed_mps = float(result["release_speed_by_condition"][c])
        row.release_height = float(result["release_height_by_condition"][c])
    previous = st.figure if st.figure_names else ""
    st.figure_names = ",".join(figure_names)
    st.figure = previous if previous in figure_names else ("w_all" if "w_all" in figure_names else figure_names[0])
    return {"n": n, "best_k": int(clus["best_k"]), "silhouette": float(clus["best_silhouette"]),
            "interpretation": clus["interpretation"],
            "w_all_vs_kmeans_dot": dots, "figures": figure_names, "text": TEXT_NAME}


def stored_result():
    """The last study's result dict from the Text datablock, or None."""
    text = bpy.data.texts.get(TEXT_NAME)
    if text is None or not text.as_string().strip():
        return None
    return json.loads(text.as_string())


def run_study(context, progress=None):
    """Headless study from the panel's settings: build_inputs, compute, apply."""
    inputs = build_inputs(context)
    return apply(context, inputs, compute(inputs, progress))



# -- Batch: the manifest's trials through a chain of verbs (cli/batch_run.py, via addon/seams.py) --

def build_batch_inputs(context):
    """The batch's settings as plain data (main thread): the manifest (or a folder / file) as
    input, the steps, the batch folder, the seed and the worker count."""
    from .. import seams

    _, batch_steps = seams.batch()
    from .extract import bpy_abspath

    st = settings(context).study
    if not st.manifest_path.strip():
        raise SynergistError("batch: no manifest is set (Study panel > Manifest: a study manifest, a folder "
                             "or a recording)")
    if not st.batch_dir.strip():
        raise SynergistError("batch: no batch folder is set (Study panel > Batch folder)")
    steps = batch_steps.parse_steps(st.batch_steps)  # one-line errors before the job starts
    out = Path(bpy_abspath(st.batch_dir)).resolve()
    package = Path(__file__).resolve().parents[2]
    if out == package or package in out.parents:
        raise SynergistError(f"batch: batch folder {out} is inside the extension's folder")
    return {"inputs": [bpy_abspath(st.manifest_path)], "steps": steps, "out": str(out), "seed": int(st.seed),
            "workers": preferences.worker_threads(context)}


def compute_batch(inputs, progress=None):
    """Run the batch (no bpy): progress per finished trial; a cancelled ``progress`` stops it
    like Ctrl-C (finished trials stay in the batch folder and batch.json; the next run resumes)
    and raises errors.Cancelled. Without dask.distributed (Blender's Python) the local pool runs
    it, and its first message says how to enable Dask. Returns run_batch's summary."""
    from ...errors import Cancelled
    from .. import seams

    batch, _ = seams.batch()

    progress = as_progress(progress)

    def said(line):
        try:
            progress(progress.status()[0], line)
        except Cancelled:
            pass

    def step(c):
        try:
            progress((c["done"] + c["failed"] + c["skipped"]) / max(c["total"], 1), c["line"])
        except Cancelled:
            pass  # run_batch polls progress.cancelled and stops cleanly

    progress(0.0, "batch: starting")
    summary = batch.run_batch(inputs["inputs"], inputs["steps"], inputs["out"], seed=inputs["seed"],
                              workers=inputs.get("workers"), say=said, progress=step, cancel=progress.cancelled)
    if summary["cancelled"]:
        raise Cancelled()
    return summary


def apply_batch(context, inputs, summary):
    """Point the study at the batch's batch.json (Run Study then analyses the batch's results)
    and keep the counts for the panel. Returns the summary line."""
    st = settings(context).study
    line = (f"{summary['done']} done, {summary['failed']} failed, {summary['skipped']} skipped "
            f"in {summary['wall_s']:.1f} s")
    st.batch_summary = line
    st.source = "MANIFEST"
    st.manifest_path = summary["index"]
    return line
