"""The Study panel's work in real Blender: the multi-subject study from a manifest and from the
scene's recordings, its Text datablock and figure images (also after save + reopen), Esc-cancel
changing nothing, errors as one-line reports, and the panel's draw()."""

import json
from pathlib import Path

import bpy
import numpy as np
import pytest

from synergist.addon.scene import recordings as channel_ui, study as study_scene
from synergist.addon import jobs
from synergist.addon.bridge import previews
from synergist.demo import study as demo_study
from synergist.analysis import study as study_core
from synergist.errors import SynergistError
from synergist.panels import study_panel
from synergist.demo import blender_stages

from layout_recorder import draw_panel

SUBJECTS, TRIALS = 3, 2  # per condition: small, so that each analysis takes < 1 s
RESTARTS = 3


@pytest.fixture(scope="module")
def study_files(tmp_path_factory):
    """A synthetic 3-subject study (planted W, release speed / height rising with distance)
    written as C3D files + manifest.toml; returns (manifest path, truth, in-memory Study)."""
    st, truth = demo_study.make_study(n_subjects=SUBJECTS, trials_per_condition=TRIALS, seed=0)
    manifest = demo_study.write_files(tmp_path_factory.mktemp("study"), st)
    return manifest, truth, st


def _settings(scene, **kw):
    st = scene.synergist_study
    st.restarts, st.seed = RESTARTS, 0
    for k, v in kw.items():
        setattr(st, k, v)
    return st


def _study_images():
    return sorted(i.name for i in bpy.data.images if i.name.startswith(study_scene.IMAGE_PREFIX))


def _add_scene_recordings(study_files):
    manifest, truth, st = study_files
    for s in st.subjects:  # one subject per call, as a user adds each subject's files
        files = sorted(str(p) for p in (manifest.parent / s.name).glob("*.c3d"))
        assert len(files) == 3 * TRIALS
        channel_ui.add_recordings(bpy.context, files, subject=s.name)


def test_manifest_study_fills_text_images_and_summary(empty_scene, study_files, tmp_path):
    manifest, truth, _ = study_files
    scene = empty_scene
    st = _settings(scene, source="MANIFEST", manifest_path=str(manifest), output_dir=str(tmp_path / "out"))
    assert not st.has_result and study_scene.stored_result() is None
    summary = study_scene.run_study(bpy.context)
    # Same numbers as the core on the same manifest and seed.
    ref = study_core.analyse(study_core.read_manifest(manifest), restarts=RESTARTS, seed=0, progress=None)
    result = study_scene.stored_result()
    assert result["n"] == ref["n"] == summary["n"] == st.result_n == 2
    assert result["clustering"]["best_k"] == ref["clustering"]["best_k"] == st.best_k == 2
    np.testing.assert_allclose(result["clustering"]["w_all_vs_kmeans_dot"],
                               ref["clustering"]["w_all_vs_kmeans_dot"], atol=1e-9)
    assert st.silhouette == pytest.approx(ref["clustering"]["best_silhouette"], abs=1e-6)
    assert st.interpretation == ref["clustering"]["interpretation"]
    assert list(st.w_all_vs_kmeans_dot[:2]) == pytest.approx(ref["clustering"]["w_all_vs_kmeans_dot"], abs=1e-6)
    assert min(st.w_all_vs_kmeans_dot[:2]) > 0.9  # one planted strategy: the two methods agree
    assert (st.subjects_used, st.trials_used) == (SUBJECTS, SUBJECTS * 3 * TRIALS)
    assert [c.name for c in st.conditions] == ["2m", "4m", "7m"]
    speeds = [c.release_speed_mps for c in st.conditions]
    assert speeds == sorted(speeds) and speeds[-1] - speeds[0] > 1.5  # planted: +1.3 m/s per step
    # Figures: one packed image per figure, the panel's enum lists them.
    figures = summary["figures"]
    assert {"w_all", "silhouette_vs_k", "dendrogram", "c1_by_condition", "release_speed"} <= set(figures)
    assert _study_images() == sorted(study_scene.image_name(f) for f in figures)
    for f in figures:
        img = bpy.data.images[study_scene.image_name(f)]
        assert img.packed_file is not None and img.size[0] >= 300 and img.size[1] >= 200
    assert st.figure == "w_all"
    st.figure = "dendrogram"
    assert st.figure == "dendrogram"
    # Output folder: study.json and one PNG per figure.
    out = tmp_path / "out"
    assert json.loads((out / "study.json").read_text())["clustering"]["best_k"] == 2
    assert sorted(p.stem for p in out.glob("*.png")) == sorted(figures)


def test_study_survives_save_and_reopen(empty_scene, study_files, tmp_path):
    manifest, _, _ = study_files
    st = _settings(empty_scene, source="MANIFEST", manifest_path=str(manifest))
    study_scene.run_study(bpy.context)
    st.figure = "silhouette_vs_k"
    before = study_scene.stored_result()
    images = _study_images()
    pixels = np.array(bpy.data.images[study_scene.image_name("w_all")].pixels[:])
    path = tmp_path / "study.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    bpy.ops.wm.read_factory_settings(use_empty=True)
    assert study_scene.stored_result() is None
    bpy.ops.wm.open_mainfile(filepath=str(path), load_ui=False)
    st = bpy.context.scene.synergist_study
    assert study_scene.stored_result() == before
    assert _study_images() == images
    img = bpy.data.images[study_scene.image_name("w_all")]
    assert img.packed_file is not None
    np.testing.assert_allclose(np.array(img.pixels[:]), pixels, atol=1.0 / 255)  # packed losslessly
    assert st.has_result and st.best_k == before["clustering"]["best_k"] and st.figure == "silhouette_vs_k"
    assert [c.name for c in st.conditions] == before["conditions"]


def test_scene_recordings_study_with_subject_heights(empty_scene, study_files):
    manifest, truth, mem = study_files
    scene = empty_scene
    _add_scene_recordings(study_files)
    st = _settings(scene, source="SCENE")
    assert study_scene.sync_subjects(bpy.context) == SUBJECTS
    assert study_scene.sync_subjects(bpy.context) == 0
    for row in st.subjects:
        assert row.height_m == pytest.approx(1.769)
        row.height_m = mem.subject(row.name).height_m
    assert bpy.ops.synergist.run_study() == {"FINISHED"}  # background: runs synchronously
    result = study_scene.stored_result()
    assert [s["name"] for s in result["subjects"]] == [s.name for s in mem.subjects]
    assert [s["height_m"] for s in result["subjects"]] == pytest.approx([s.height_m for s in mem.subjects])
    assert result["conditions"] == ["2m", "4m", "7m"] and result["muscles"] == mem.muscles
    assert result["n"] == 2 and st.best_k == 2
    # Release height / stature: the planted cohort ratios when each subject's height is right.
    for c in result["conditions"]:
        assert result["release_height_by_condition"][c] == pytest.approx(demo_study.RELEASE_HEIGHT_RATIO[c],
                                                                         abs=0.04)
    # The common synergies are the planted ones (normalised dot of the best matching columns).
    W = np.asarray(result["common"]["W_all"])
    W = W / np.linalg.norm(W, axis=0)
    assert np.abs(W.T @ truth["W"]).max(axis=0).min() > 0.95
    # A subject not in the list gets the default height; the hand marker is the setting's.
    st.subjects.remove(0)
    st.default_height_m = 2.0
    study = study_scene.study_from_scene(bpy.context)
    assert study.subjects[0].height_m == 2.0 and study.subjects[1].height_m == pytest.approx(mem.subjects[1].height_m)
    assert study.subjects[0].hand_marker == "RHAND"


def test_cancelled_study_changes_nothing(empty_scene, study_files):
    manifest, _, _ = study_files
    st = _settings(empty_scene, source="MANIFEST", manifest_path=str(manifest))
    calls = []

    def cancel_after_first_step(fraction, message=""):
        calls.append(message)
        if len(calls) > 1:
            raise jobs.Cancelled()

    with pytest.raises(jobs.Cancelled):
        study_scene.run_study(bpy.context, progress=cancel_after_first_step)
    assert len(calls) >= 2
    assert study_scene.TEXT_NAME not in bpy.data.texts and _study_images() == []
    assert not st.has_result and st.figure_names == "" and len(st.conditions) == 0
    # After a finished study, a cancelled rerun (another seed) leaves its result as it was.
    study_scene.run_study(bpy.context)
    before, images = study_scene.stored_result(), _study_images()
    pixels = np.array(bpy.data.images[study_scene.image_name("w_all")].pixels[:])
    st.seed = 5
    inputs = study_scene.build_inputs(bpy.context)
    job = jobs.Job(lambda progress: study_scene.compute(inputs, progress))
    job.cancel()  # Esc before the worker reports anything
    with pytest.raises(jobs.Cancelled):
        job.run_sync()
    assert study_scene.stored_result() == before and _study_images() == images
    assert st.result_seed == 0
    np.testing.assert_array_equal(np.array(bpy.data.images[study_scene.image_name("w_all")].pixels[:]), pixels)


def test_bad_inputs_are_one_line_errors(empty_scene, study_files):
    manifest, _, _ = study_files
    st = _settings(empty_scene, source="MANIFEST", manifest_path="")
    with pytest.raises(RuntimeError, match="no manifest file"):  # the operator's poll says why
        bpy.ops.synergist.run_study()
    bad = manifest.parent / "bad.toml"  # relative file paths resolve from the manifest's folder
    bad.write_text(manifest.read_text().replace('file = "S02/', 'file = "S09/', 1))
    st.manifest_path = str(bad)
    with pytest.raises(SynergistError, match=r"bad.toml line \d+: file 'S09/.*does not exist"):
        study_scene.build_inputs(bpy.context)
    st.source = "SCENE"
    with pytest.raises(SynergistError, match="no recording is included"):
        study_scene.build_inputs(bpy.context)
    _add_scene_recordings(study_files)
    rec = bpy.context.scene.synergist.recordings[0]
    rec.condition = ""
    with pytest.raises(RuntimeError, match=f"{rec.trial}.*has no condition") as info:
        bpy.ops.synergist.run_study()
    assert "\n" not in str(info.value).strip()
    rec.condition = "2m"
    rec.include = False  # S01 keeps one 2m trial
    with pytest.raises(SynergistError, match="subject S01 has 1 trial.*'2m'"):
        study_scene.build_inputs(bpy.context)
    assert study_scene.TEXT_NAME not in bpy.data.texts and not st.has_result


def test_study_panel_draws_settings_summary_and_figure(empty_scene, study_files):
    manifest, _, _ = study_files
    panel = study_panel.SYNERGIST_PT_study
    assert (panel.bl_category, panel.bl_space_type, panel.bl_region_type) == ("Synergist", "VIEW_3D", "UI")
    others = [c.bl_order for c in bpy.types.Panel.__subclasses__()  # top-level panels (not sub-panels)
              if getattr(c, "bl_category", "") == "Synergist" and c is not panel and c.is_registered
              and not getattr(c, "bl_parent_id", "")]
    assert panel.bl_order > max(others)  # after the Optimisation panel
    st = _settings(empty_scene, source="SCENE")
    rec = draw_panel(panel)
    assert {"hand_marker", "default_height_m", "n", "rule", "restarts", "seed"} <= set(rec.names("prop"))
    assert rec.names("operator") == ["synergist.study_subjects", "synergist.run_study"]
    assert not [c for c in rec.calls if c[0] == "template_icon"]
    st.source = "MANIFEST"
    st.manifest_path = str(manifest)
    assert "manifest_path" in draw_panel(panel).names("prop")
    study_scene.run_study(bpy.context)
    rec = draw_panel(panel)
    labels = [c[2].get("text", "") for c in rec.calls if c[0] == "label"]
    assert any(f"Best k = {st.best_k}" in t and st.interpretation in t for t in labels)
    assert any("W_All . W_kmeans" in t and f"{st.w_all_vs_kmeans_dot[1]:.3f}" in t for t in labels)
    assert sum(t.startswith(("2m:", "4m:", "7m:")) for t in labels) == 3
    assert "figure" in rec.names("prop")
    for figure in ("w_all", "energy_by_condition"):
        st.figure = figure
        icons = [c[1][0] for c in draw_panel(panel).calls if c[0] == "template_icon"]
        assert icons == [previews.icon_id(study_scene.image_name(figure))]


def test_worker_thread_result_applies_like_the_sync_run(empty_scene, study_files):
    """The modal route: compute in a Job's thread (no bpy there), apply on the main thread."""
    import time

    manifest, _, _ = study_files
    _settings(empty_scene, source="MANIFEST", manifest_path=str(manifest))
    inputs = study_scene.build_inputs(bpy.context)
    job = jobs.Job(lambda progress: study_scene.compute(inputs, progress)).start()
    seen = set()
    t0 = time.perf_counter()
    while not job.done and time.perf_counter() - t0 < 60:
        seen.add(job.status()[0])
        time.sleep(0.01)
    assert job.done and job.error is None
    assert job.status()[0] == 1.0 and len(seen) >= 2  # progress moved while it ran
    study_scene.apply(bpy.context, inputs, job.result)
    threaded = study_scene.stored_result()
    study_scene.run_study(bpy.context)
    sync = study_scene.stored_result()
    assert (threaded["n"], threaded["conditions"]) == (sync["n"], sync["conditions"])
    for c in sync["conditions"]:
        assert threaded["energy_by_condition"][c] == pytest.approx(sync["energy_by_condition"][c])
        assert threaded["release_speed_by_condition"][c] == pytest.approx(sync["release_speed_by_condition"][c])
    assert threaded["clustering"]["best_k"] == sync["clustering"]["best_k"]


def test_demo_stage_puts_the_study_in_the_scene(empty_scene, tmp_path):
    class Ctx:
        out, seed, report, data = tmp_path, 3, {}, {}

        @staticmethod
        def log(msg):
            pass

    blender_stages.stage_study(Ctx, n_subjects=3, trials_per_condition=2)
    sec = Ctx.report["blender_study"]
    st = bpy.context.scene.synergist_study
    assert sec["seed"] == st.result_seed == 3 and sec["subjects"] == 3 and sec["trials"] == 18
    assert Path(st.manifest_path) == tmp_path / "study_files" / "manifest.toml"
    assert sec["best_k"] == st.best_k and all(name in bpy.data.images for name in sec["images"])
    assert study_scene.stored_result()["settings"]["seed"] == 3
