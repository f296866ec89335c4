"""Drive operators the way Blender's UI does, in the bpy module (no window).

``bpy.ops.synergist.<op>('INVOKE_DEFAULT')`` runs ``invoke`` but, without a window, a job runs
synchronously and a file browser cannot open. To test the interactive paths, :class:`StandIn`
is an operator's ``self`` without RNA (the registered class's methods bound to it, its
properties at their defaults) and :class:`UIContext` a context with a window whose
WindowManager records ``fileselect_add``, timers, progress and modal handlers; timer and Esc
events are fed to ``modal`` by hand.
"""

from types import SimpleNamespace

import bpy


class RecordingWM:
    """The WindowManager calls an operator makes from invoke/modal, recorded."""

    def __init__(self):
        self.calls = []
        self.synergist_job = bpy.context.window_manager.synergist_job  # the real status

    def fileselect_add(self, op):
        self.calls.append("fileselect_add")

    def invoke_props_dialog(self, op, **kw):
        self.calls.append("invoke_props_dialog")
        return {"RUNNING_MODAL"}

    def event_timer_add(self, step, window=None):
        self.calls.append("event_timer_add")
        return SimpleNamespace(time_step=step)

    def event_timer_remove(self, timer):
        self.calls.append("event_timer_remove")

    def modal_handler_add(self, op):
        self.calls.append("modal_handler_add")
        return True

    def progress_begin(self, lo, hi):
        self.calls.append("progress_begin")

    def progress_update(self, value):
        self.calls.append(("progress", value))

    def progress_end(self):
        self.calls.append("progress_end")


class UIContext:
    """bpy.context with a window: window_manager is a :class:`RecordingWM`."""

    def __init__(self):
        self.window_manager = RecordingWM()
        self.window = SimpleNamespace(name="window")
        self.screen = None

    def __getattr__(self, name):
        return getattr(bpy.context, name)


def operator_properties(idname):
    """{name: default} of a registered operator's own properties."""
    module, _, op = idname.partition(".")
    rna = getattr(getattr(bpy.ops, module), op).get_rna_type()
    out = {}
    for p in rna.properties:
        if p.identifier == "rna_type":
            continue
        if p.type == "COLLECTION":
            out[p.identifier] = []
        elif getattr(p, "is_array", False):
            out[p.identifier] = tuple(p.default_array)
        else:
            out[p.identifier] = p.default
    return out


class StandIn:
    """``self`` of operator class ``cls`` without RNA: properties at their defaults (or as
    given), ``report`` recorded, every other attribute looked up on ``cls``."""

    def __init__(self, cls, **props):
        self._cls = cls
        self.reports = []
        given = set(props)
        self.properties = SimpleNamespace(is_property_set=lambda name: name in given)
        self.__dict__.update(operator_properties(cls.bl_idname))
        self.__dict__.update(props)

    def report(self, kind, message):
        self.reports.append((next(iter(kind)), message))

    def __getattr__(self, name):
        if name.startswith("__"):
            raise AttributeError(name)
        raw = next((base.__dict__[name] for base in self._cls.__mro__ if name in base.__dict__), None)
        if raw is None:
            return getattr(self._cls, name)
        if isinstance(raw, (staticmethod, classmethod)):
            return getattr(self._cls, name)
        return raw.__get__(self) if callable(raw) and hasattr(raw, "__get__") else raw

    def invoke(self, context, event):
        return self._cls.invoke(self, context, event)

    def modal(self, context, event):
        return self._cls.modal(self, context, event)


def event(kind):
    return SimpleNamespace(type=kind, value="PRESS")


def run_modal(op, context, timeout_s=30.0, step_s=0.02):
    """Feed timer events to a running modal operator until it returns; its last return."""
    import time

    t0 = time.perf_counter()
    while time.perf_counter() - t0 < timeout_s:
        ret = op.modal(context, event("TIMER"))
        if ret != {"RUNNING_MODAL"}:
            return ret
        time.sleep(step_s)
    raise AssertionError(f"{op._cls.__name__}: still running after {timeout_s} s")


def compute_stops_when_cancelled(compute, inputs):
    """A stage's bpy-free ``compute`` handed an already cancelled progress raises
    ``errors.Cancelled`` (and so returns no result to apply)."""
    import pytest

    from synergist.addon import jobs

    cancelled = jobs.Progress()
    cancelled.cancel()
    with pytest.raises(jobs.Cancelled):
        compute(inputs, cancelled)


def cancel_while_running(monkeypatch, op_cls, compute, join_s=20.0):
    """Start ``op_cls`` as the UI does, with its worker held inside ``compute`` (the stage's
    bpy-free compute), press Esc, then let the worker go: returns the finished job, which must
    end Cancelled with no result."""
    import threading

    from synergist.addon import jobs

    monkeypatch.setattr(jobs, "_interactive", lambda context: True)
    gate = threading.Event()

    def held(inputs, progress):
        gate.wait(5.0)
        return compute(inputs, progress)

    monkeypatch.setattr(op_cls, "compute", staticmethod(held))
    ctx = UIContext()
    op = StandIn(op_cls)
    assert op.invoke(ctx, event("NONE")) == {"RUNNING_MODAL"}
    assert op.modal(ctx, event("ESC")) == {"CANCELLED"}
    gate.set()
    assert op._job.join(join_s) and isinstance(op._job.error, jobs.Cancelled) and op._job.result is None
    return op._job
