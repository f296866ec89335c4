"""The real UI paths (issue 10 item 9): panels registered, import operators open the file
browser, jobs started through invoke run modally with progress, Esc cancels, one job at a time,
and every operator has a poll."""

import threading

import bpy
import pytest

from synergist.addon import jobs, registration
from synergist.addon.bridge import fcurves
from synergist.operators import import_emg, import_mocap, simulate as simulate_op
from synergist.addon.scene import simulate as simulate_scene

from test_simulate_blender import build_demo_scene
from ui_driver import StandIn, UIContext, event, run_modal

PANELS = {"SYNERGIST_PT_import", "SYNERGIST_PT_emg", "SYNERGIST_PT_synergies", "SYNERGIST_PT_coefficients",
          "SYNERGIST_PT_simulation", "SYNERGIST_PT_optimisation", "SYNERGIST_PT_study"}


def _our_classes(prefix):
    out = []
    for module in registration._modules():
        out += [c for c in getattr(module, "CLASSES", ()) if c.__name__.startswith(prefix)]
    return out


def test_every_panel_is_registered_in_the_sidebar():
    registered = {name for name in PANELS if getattr(getattr(bpy.types, name, None), "is_registered", False)}
    assert registered == PANELS  # fails when a panel is missing or none is registered
    for name in PANELS:
        cls = getattr(bpy.types, name)
        assert (cls.bl_space_type, cls.bl_region_type, cls.bl_category) == ("VIEW_3D", "UI", "Synergist")


def test_every_operator_has_a_poll():
    ops = _our_classes("SYNERGIST_OT_")
    assert len(ops) >= 20
    missing = [c.__name__ for c in ops if not any("poll" in base.__dict__ for base in c.__mro__
                                                  if base is not bpy.types.Operator)]
    assert missing == []


def test_every_import_operator_invoke_opens_the_file_browser(empty_scene):
    from bpy_extras.io_utils import ImportHelper

    importers = [c for c in _our_classes("SYNERGIST_OT_") if issubclass(c, ImportHelper)]
    assert {c.bl_idname for c in importers} >= {"synergist.import_emg", "synergist.import_mocap"}
    for cls in importers:
        ctx = UIContext()
        op = StandIn(cls)
        try:
            ret = op.invoke(ctx, event("LEFTMOUSE"))
        except Exception as exc:  # a job started on filepath "" instead of the browser
            ret = exc
        assert ctx.window_manager.calls == ["fileselect_add"], (cls.bl_idname, ret)
        assert ret == {"RUNNING_MODAL"}


def test_add_emg_recordings_opens_the_browser_not_a_job(empty_scene):
    """The bug of issue 10: JobOperator before ImportHelper made invoke start a job on ''."""
    cls = import_emg.SYNERGIST_OT_import_emg
    ctx = UIContext()
    op = StandIn(cls)
    try:
        ret = op.invoke(ctx, event("LEFTMOUSE"))
    except Exception as exc:
        ret = exc
    assert ret == {"RUNNING_MODAL"} and "fileselect_add" in ctx.window_manager.calls, ret
    assert op.reports == [] and "progress_begin" not in ctx.window_manager.calls
    assert len(empty_scene.synergist.recordings) == 0


def test_dropped_files_skip_the_browser(empty_scene, demo_dataset, monkeypatch):
    """A FileHandler drop sets the paths: invoke then asks for the options (or runs)."""
    from pathlib import Path

    monkeypatch.setattr(jobs, "_interactive", lambda context: True)
    path = str(Path(demo_dataset["dir"]) / demo_dataset["trials"][0]["file"])
    ctx = UIContext()
    op = StandIn(import_mocap.SYNERGIST_OT_import_mocap, filepath=path)
    ret = op.invoke(ctx, event("NONE"))
    assert "fileselect_add" not in ctx.window_manager.calls
    assert ret == {"RUNNING_MODAL"}
    if hasattr(bpy.types, "FileHandler"):
        names = {c.bl_idname for c in _our_classes("SYNERGIST_FH_")}
        assert names == {"SYNERGIST_FH_mocap", "SYNERGIST_FH_emg"}
        exts = ";".join(getattr(bpy.types, n).bl_file_extensions for n in names).split(";")
        assert {".c3d", ".csv", ".bvh", ".fbx"} <= set(exts)


def test_invoke_default_runs_the_job(empty_scene):
    """bpy.ops with INVOKE_DEFAULT, as a button does (without a window the job runs at once)."""
    scene, rig, obj, mocap, q = build_demo_scene(tol=0.01)
    assert bpy.ops.synergist.simulate("INVOKE_DEFAULT") == {"FINISHED"}
    assert scene.synergist_sim.sim_action is not None and scene.synergist_sim.has_result


def test_modal_job_progress_and_apply(monkeypatch):
    scene, rig, obj, mocap, q = build_demo_scene(tol=0.01)
    monkeypatch.setattr(jobs, "_interactive", lambda context: True)
    ctx = UIContext()
    op = StandIn(simulate_op.SYNERGIST_OT_simulate)
    assert op.invoke(ctx, event("NONE")) == {"RUNNING_MODAL"}
    assert jobs.running_title() == "Simulate"
    assert ctx.window_manager.synergist_job.running
    # One job at a time: the poll refuses and a second start is refused with a message.
    assert not simulate_op.SYNERGIST_OT_simulate.poll(bpy.context)
    with pytest.raises(RuntimeError, match="Simulate is running"):
        bpy.ops.synergist.simulate()
    other = StandIn(simulate_op.SYNERGIST_OT_simulate)
    assert other.invoke(UIContext(), event("NONE")) == {"CANCELLED"}
    assert "is running" in other.reports[0][1]
    assert op.modal(ctx, event("MOUSEMOVE")) == {"PASS_THROUGH"}
    assert run_modal(op, ctx) == {"FINISHED"}
    calls = ctx.window_manager.calls
    assert calls[:3] == ["event_timer_add", "progress_begin", "modal_handler_add"]
    assert ("progress", 100) in calls and calls[-2:] == ["event_timer_remove", "progress_end"]
    assert jobs.running_title() == "" and not ctx.window_manager.synergist_job.running
    assert ctx.window_manager.synergist_job.status == "Simulate: done"
    assert fcurves.active_action(rig) == scene.synergist_sim.sim_action
    assert op.reports and op.reports[-1][0] == "INFO" and "Simulated into" in op.reports[-1][1]
    assert simulate_op.SYNERGIST_OT_simulate.poll(bpy.context)


def test_esc_cancels_and_changes_nothing(monkeypatch):
    scene, rig, obj, mocap, q = build_demo_scene(tol=0.01)
    monkeypatch.setattr(jobs, "_interactive", lambda context: True)
    gate = threading.Event()
    compute = simulate_scene.compute

    def held(inputs, progress):  # the worker waits until Esc was pressed
        gate.wait(5.0)
        return compute(inputs, progress)

    monkeypatch.setattr(simulate_op.SYNERGIST_OT_simulate, "compute", staticmethod(held))
    actions = {a.name for a in bpy.data.actions}
    ctx = UIContext()
    op = StandIn(simulate_op.SYNERGIST_OT_simulate)
    assert op.invoke(ctx, event("NONE")) == {"RUNNING_MODAL"}
    assert op.modal(ctx, event("ESC")) == {"CANCELLED"}
    gate.set()
    assert op._job.join(5.0) and isinstance(op._job.error, jobs.Cancelled)
    assert {a.name for a in bpy.data.actions} == actions and fcurves.active_action(rig) == mocap
    assert not scene.synergist_sim.has_result
    assert ctx.window_manager.synergist_job.status == "Simulate: cancelled" and jobs.running_title() == ""
    assert op.reports[-1][0] == "WARNING"


def test_job_status_is_not_saved_in_the_blend(tmp_path, monkeypatch):
    build_demo_scene(tol=0.01)
    wm = bpy.context.window_manager
    wm.synergist_job.status = "Simulate: done"
    path = str(tmp_path / "status.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    wm.synergist_job.status = "changed"
    bpy.ops.wm.open_mainfile(filepath=path, load_ui=True)  # the file's own window manager
    assert bpy.context.window_manager.synergist_job.status == ""
    assert not hasattr(bpy.context.scene.synergist, "job_status")


def test_esc_returns_at_once_while_the_worker_is_stuck(monkeypatch):
    """A worker blocked inside a reader: Esc ends the operator at once, applies nothing, and
    the next job may start (the stuck thread's result is dropped whenever it ends)."""
    import time

    build_demo_scene(tol=0.01)
    monkeypatch.setattr(jobs, "_interactive", lambda context: True)
    stuck = threading.Event()
    monkeypatch.setattr(simulate_op.SYNERGIST_OT_simulate, "compute",
                        staticmethod(lambda inputs, progress: stuck.wait(30.0)))
    ctx = UIContext()
    op = StandIn(simulate_op.SYNERGIST_OT_simulate)
    assert op.invoke(ctx, event("NONE")) == {"RUNNING_MODAL"}
    t0 = time.perf_counter()
    assert op.modal(ctx, event("ESC")) == {"CANCELLED"}
    assert time.perf_counter() - t0 < 1.0 and not op._job.done  # still stuck, the UI is free
    assert jobs.running_title() == "" and simulate_op.SYNERGIST_OT_simulate.poll(bpy.context)
    stuck.set()
    assert op._job.join(5.0) and isinstance(op._job.error, jobs.Cancelled)


def test_worker_threads_preference_reaches_the_jobs(monkeypatch):
    from synergist.addon.props import preferences
    from synergist.addon.scene import adapt, optimise

    assert "live_update" not in preferences.SynergistPreferences.__annotations__  # nothing read it
    build_demo_scene(tol=0.01)
    monkeypatch.setattr(preferences, "worker_threads", lambda context=None: 5)
    assert adapt.gather(bpy.context.scene).threads == 5
    assert optimise.gather(bpy.context.scene).threads == 5
