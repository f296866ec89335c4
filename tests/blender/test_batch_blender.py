"""The Study panel's batch in real Blender (issue 21): Run Batch over a study manifest (demo study
C3D files through ``extract``), batch.json and one folder per trial, the study then reading the
batch; a cancelled batch keeps its finished trials and the next run resumes; the panel's draw."""

import json

import bpy
import pytest

from synergist.addon import jobs
from synergist.addon.scene import study as study_scene
from synergist.demo import study as demo_study
from synergist.errors import Cancelled, SynergistError
from synergist.panels import study_panel

from layout_recorder import draw_panel

STEPS = "extract --restarts 2"


@pytest.fixture(scope="module")
def manifest(tmp_path_factory):
    st, _ = demo_study.make_study(n_subjects=2, trials_per_condition=2, seed=0)
    return demo_study.write_files(tmp_path_factory.mktemp("batch_study"), st, fmt="csv"), st


def test_run_batch_then_the_study_over_it(empty_scene, manifest, tmp_path):
    path, st_mem = manifest
    st = empty_scene.synergist_study
    st.source, st.manifest_path, st.batch_steps, st.batch_dir = "MANIFEST", str(path), STEPS, str(tmp_path / "b")
    st.restarts = 2
    assert bpy.ops.synergist.run_batch() == {"FINISHED"}  # background: runs synchronously
    index = json.loads((tmp_path / "b" / "batch.json").read_text())
    n = sum(len(s.trials) for s in st_mem.subjects)
    assert index["complete"] and index["counts"]["done"] == n
    assert all((tmp_path / "b" / t["name"] / "synergies.json").is_file() for t in index["trials"])
    assert st.manifest_path == str(tmp_path / "b" / "batch.json") and st.batch_summary.startswith(f"{n} done")
    assert bpy.ops.synergist.run_study() == {"FINISHED"}
    assert st.has_result and st.subjects_used == 2 and st.trials_used == n


def test_a_cancelled_batch_keeps_finished_trials_and_resumes(empty_scene, manifest, tmp_path):
    path, _ = manifest
    st = empty_scene.synergist_study
    st.source, st.manifest_path, st.batch_steps, st.batch_dir = "MANIFEST", str(path), STEPS, str(tmp_path / "b")
    inputs = study_scene.build_batch_inputs(bpy.context)
    progress = jobs.Progress()
    seen = []

    def report(fraction, message):
        seen.append(message)
        if message.startswith("batch: 1 done"):
            progress.cancel()

    progress.report = report
    with pytest.raises(Cancelled):
        study_scene.compute_batch(inputs, progress)
    index = json.loads((tmp_path / "b" / "batch.json").read_text())
    done = [t for t in index["trials"] if t["status"] == "done"]
    assert done and not index["complete"]
    assert all((tmp_path / "b" / t["name"] / "synergies.json").is_file() for t in done)
    summary = study_scene.compute_batch(inputs, jobs.Progress())
    assert summary["skipped"] >= len(done) and summary["failed"] == 0 and not summary["cancelled"]


def test_bad_batch_settings_are_one_line_errors(empty_scene, manifest):
    path, _ = manifest
    st = empty_scene.synergist_study
    st.source, st.manifest_path, st.batch_dir = "MANIFEST", str(path), str(path.parent / "b")
    st.batch_steps = "angels"
    with pytest.raises(SynergistError, match="not a batch step"):
        study_scene.build_batch_inputs(bpy.context)
    st.batch_dir = ""
    assert not bpy.ops.synergist.run_batch.poll()


def test_the_panel_draws_the_batch_box(empty_scene, manifest):
    st = empty_scene.synergist_study
    st.source, st.manifest_path = "MANIFEST", str(manifest[0])
    rec = draw_panel(study_panel.SYNERGIST_PT_study)
    assert {"batch_steps", "batch_dir"} <= set(rec.names("prop"))
    assert "synergist.run_batch" in rec.names("operator")
