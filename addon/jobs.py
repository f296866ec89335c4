"""The job protocol: gather (main thread) -> compute (worker thread) -> apply (main thread).

Every long stage has three steps:

- ``gather(context) -> inputs`` reads the scene into plain data (main thread, bpy);
- ``compute(inputs, progress) -> result`` never touches bpy and may run in a worker thread;
  it reports ``progress(fraction, message)`` (fraction 0..1) and stops by raising
  :class:`errors.Cancelled` (``progress`` raises it once the user pressed Esc; code that
  loops without reporting can poll ``progress.cancelled()``);
- ``apply(context, inputs, result)`` writes the result (main thread). A cancelled or failed
  compute applies nothing.

:class:`Progress` is the ``progress`` callable; :class:`Job` runs a compute in a thread
(``start``) or in the caller's thread (``run_sync``). :class:`JobOperator` is the operator
base for such stages: ``poll`` (refuses while another job runs), progress in the status bar
and the panels, Esc cancels, status kept on the WindowManager (``wm.synergist_job``: not
saved in the .blend, not undone). :class:`Operator` is the base of the short operators:
``run(context)`` with the one error-reporting path (:func:`report_error`).
"""

import threading

import bpy

from ..errors import Cancelled, SynergistError
from .bridge import handlers


class Progress:
    """``progress(fraction, message="")``: records the state (and passes it on to ``report``
    when given, e.g. a log); raises Cancelled once cancelled."""

    def __init__(self, report=None):
        self.fraction = 0.0
        self.message = ""
        self.report = report
        self._cancel = threading.Event()
        self._lock = threading.Lock()

    def __call__(self, fraction, message=""):
        with self._lock:
            self.fraction = min(1.0, max(0.0, float(fraction)))
            if message:
                self.message = str(message)
        if self.report is not None:
            self.report(self.fraction, message)
        self.check()

    def check(self):
        """Raise :class:`errors.Cancelled` if cancelled."""
        if self._cancel.is_set():
            raise Cancelled()

    def cancelled(self):
        return self._cancel.is_set()

    def cancel(self):
        self._cancel.set()

    def status(self):
        with self._lock:
            return self.fraction, self.message


def as_progress(progress):
    """``progress`` as a :class:`Progress` (None: a silent one; a plain callable
    ``f(fraction, message)``: wrapped so it still receives every report)."""
    if isinstance(progress, Progress):
        return progress
    return Progress(report=progress)


class Job:
    """Runs ``compute(progress)`` once. After it is done: ``result``; ``error`` (an exception,
    :class:`errors.Cancelled` when cancelled); ``done``."""

    def __init__(self, compute, title="Synergist"):
        self.compute = compute
        self.title = title
        self.progress = Progress()
        self.result = None
        self.error = None
        self.done = False
        self._thread = None

    def cancel(self):
        self.progress.cancel()

    def cancelled(self):
        return self.progress.cancelled()

    def status(self):
        return self.progress.status()

    def _body(self):
        try:
            self.result = self.compute(self.progress)
            self.progress.check()  # a cancel that came during the last step
        except Cancelled as exc:
            self.result, self.error = None, exc
        except Exception as exc:  # reported on the main thread
            self.result, self.error = None, exc
        finally:
            self.done = True

    def start(self):
        self._thread = threading.Thread(target=self._body, name=self.title, daemon=True)
        self._thread.start()
        return self

    def join(self, timeout=None):
        if self._thread is not None:
            self._thread.join(timeout)
        return self.done

    def run_sync(self):
        """Run in this thread; return the result or raise the job's error (or Cancelled)."""
        self._body()
        if self.error is not None:
            raise self.error
        return self.result


def error_line(exc):
    """The one-line text of an error, as reported to the user."""
    return " ".join(str(exc).split()) or type(exc).__name__


def report_error(op, exc):
    """Report a user-facing error (SynergistError, OSError) on operator ``op``: one line."""
    op.report({"ERROR"}, error_line(exc))
    return {"CANCELLED"}


def guarded(op, fn, *args):
    """(True, fn(*args)), or (False, {"CANCELLED"}) after a user-facing error was reported:
    the one error-reporting path of every operator step."""
    try:
        return True, fn(*args)
    except (SynergistError, OSError) as exc:
        return False, report_error(op, exc)


# -- transactions: an apply that fails midway leaves the scene as it was ---------------------------

# the data-block collections an apply may add to (removed again on a rollback)
_ID_COLLECTIONS = ("actions", "objects", "meshes", "curves", "texts", "images", "collections", "materials")


def _undo_push(message):
    try:
        return bpy.ops.ed.undo_push(message=message) == {"FINISHED"}
    except RuntimeError:  # no undo stack (undo disabled, no window manager)
        return False


def transaction(title):
    """Begin an apply: an undo step "Before <title>" (the state a rollback returns to) and the
    names of the data-blocks there are now. Returns the mark :func:`rollback` takes."""
    pushed = _undo_push(f"Before {title}")
    names = {c: {i.name for i in getattr(bpy.data, c)} for c in _ID_COLLECTIONS}
    return {"title": title, "undo": pushed, "names": names}


def rollback(mark):
    """Undo what an apply wrote before it failed: back to the mark's undo step (memfile undo, works
    in background bpy too), else remove the data-blocks it created (edits of existing ones stay:
    there was no undo stack)."""
    if mark["undo"] and _undo_push(f"{mark['title']} failed"):
        try:
            if bpy.ops.ed.undo() == {"FINISHED"}:
                return True
        except RuntimeError:
            pass
    for c, before in mark["names"].items():
        coll = getattr(bpy.data, c)
        for name in [i.name for i in coll if i.name not in before]:
            coll.remove(coll[name])
    return False


# -- the running job: one at a time, status on the WindowManager --------------------------------

_running = {"title": "", "owner": None}


def running_title():
    """Title of the job running now, or ''."""
    return _running["title"]


def _claim(owner, title):
    _running.update(title=title, owner=owner)


def _release(owner=None):
    if owner is None or _running["owner"] is owner:
        _running.update(title="", owner=None)


def status(context=None):
    """``wm.synergist_job`` (status, progress, running), or None before registration."""
    wm = (context or bpy.context).window_manager
    return getattr(wm, "synergist_job", None) if wm is not None else None


def _set_status(context, text, fraction=0.0, running=False):
    st = status(context)
    if st is not None:
        st.status, st.progress, st.running = text, fraction, running
    screen = getattr(context, "screen", None)
    for area in screen.areas if screen else ():
        area.tag_redraw()


def _interactive(context):
    return (not bpy.app.background and getattr(context, "window_manager", None) is not None
            and getattr(context, "window", None) is not None)


class Operator:
    """Base of the short operators: subclasses implement ``run(context)`` (returns None or a
    set like {"FINISHED"}); a SynergistError or OSError becomes one ERROR report."""

    def run(self, context):
        raise NotImplementedError

    def execute(self, context):
        ok, ret = guarded(self, self.run, context)
        return (ret or {"FINISHED"}) if ok else ret


class JobOperator:
    """Operator base of a long stage (put it before ``bpy.types.Operator``, after ImportHelper).

    Subclasses implement ``gather(context) -> inputs``, ``compute(inputs, progress)`` (a
    staticmethod, bpy-free) and ``apply(context, inputs, result)`` (returns None or a set). In
    background mode, or through ``execute`` from a script, the job runs synchronously; from
    ``invoke`` (and from ``execute`` after a file browser, ``modal_from_execute``) it runs in
    a worker thread polled by a timer, with progress in the status bar; Esc cancels and a
    cancelled job changes nothing.
    """

    job_title = "Synergist"
    # File-browser operators (ImportHelper) reach execute(), not invoke(), after the browser:
    # with this set, execute() in an interactive session runs the job modally too.
    modal_from_execute = False

    @classmethod
    def poll(cls, context):
        if running_title():
            cls.poll_message_set(f"{running_title()} is running (Esc cancels it)")
            return False
        return cls.can_run(context)

    @classmethod
    def can_run(cls, context):
        """Extra poll condition of a subclass (default True)."""
        return True

    def gather(self, context):
        raise NotImplementedError

    @staticmethod
    def compute(inputs, progress):
        raise NotImplementedError

    def apply(self, context, inputs, result):
        raise NotImplementedError

    def _refuse_if_busy(self):
        if running_title():
            self.report({"ERROR"}, f"{running_title()} is running: wait for it or press Esc")
            return True
        return False

    def _apply_or_report(self, context, inputs, result):
        """Apply inside a transaction (:func:`transaction`): an apply that fails is rolled back.
        The undo step of a success: the modal path's is Blender's own (bl_options UNDO), the
        synchronous ``execute`` pushes one."""
        mark = transaction(self.job_title)
        try:
            ok, ret = guarded(self, self.apply, context, inputs, result)
        except BaseException:
            rollback(mark)
            raise
        if not ok:
            rollback(mark)
            return ret
        return ret or {"FINISHED"}

    def execute(self, context):
        if self.modal_from_execute and _interactive(context):
            return self._start_modal(context)
        if self._refuse_if_busy():
            return {"CANCELLED"}
        ok, inputs = guarded(self, self.gather, context)
        if not ok:
            return inputs
        job = Job(lambda progress: self.compute(inputs, progress), self.job_title)
        try:
            ok, result = guarded(self, job.run_sync)
        except Cancelled:
            return {"CANCELLED"}
        if not ok:
            return result
        ret = self._apply_or_report(context, inputs, result)
        if "FINISHED" in ret:  # bpy.ops from a script (and background bpy) pushes no step of its own
            _undo_push(self.job_title)
        return ret

    def invoke(self, context, event):
        if not _interactive(context):
            return self.execute(context)
        return self._start_modal(context)

    def _start_modal(self, context):
        if self._refuse_if_busy():
            return {"CANCELLED"}
        ok, inputs = guarded(self, self.gather, context)
        if not ok:
            return inputs
        self._inputs = inputs
        self._job = Job(lambda progress: self.compute(inputs, progress), self.job_title).start()
        wm = context.window_manager
        self._timer = wm.event_timer_add(0.1, window=context.window)
        wm.progress_begin(0, 100)
        _claim(self._job, self.job_title)
        _set_status(context, f"{self.job_title}: started (Esc cancels)", 0.0, True)
        wm.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def _finish(self, context, text):
        wm = context.window_manager
        wm.event_timer_remove(self._timer)
        wm.progress_end()
        _release(self._job)
        _set_status(context, text)

    def modal(self, context, event):
        job = self._job
        if event.type == "ESC":
            job.cancel()  # the worker stops at its next progress report; its result is dropped
            self._finish(context, f"{self.job_title}: cancelled")
            self.report({"WARNING"}, f"{self.job_title}: cancelled, nothing changed")
            return {"CANCELLED"}
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        fraction, message = job.status()
        context.window_manager.progress_update(int(100 * fraction))
        _set_status(context, f"{self.job_title}: {message or 'working'} ({100 * fraction:.0f} %)",
                    fraction, True)
        if not job.done:
            return {"RUNNING_MODAL"}
        if isinstance(job.error, Cancelled):
            self._finish(context, f"{self.job_title}: cancelled")
            return {"CANCELLED"}
        if job.error is not None:
            self._finish(context, f"{self.job_title}: failed")
            if isinstance(job.error, (SynergistError, OSError)):
                return report_error(self, job.error)
            self.report({"ERROR"}, f"{self.job_title}: internal error: {type(job.error).__name__}: "
                                   f"{error_line(job.error)}")
            return {"CANCELLED"}
        self._finish(context, f"{self.job_title}: done")
        return self._apply_or_report(context, self._inputs, job.result)


class SYNERGIST_PG_job(bpy.types.PropertyGroup):
    """The running job's status (on the WindowManager: never saved, never undone)."""

    status: bpy.props.StringProperty(name="Status", default="")
    progress: bpy.props.FloatProperty(name="Progress", default=0.0, min=0.0, max=1.0, subtype="FACTOR")
    running: bpy.props.BoolProperty(name="Running", default=False)


CLASSES = (SYNERGIST_PG_job,)


@bpy.app.handlers.persistent
def _on_load_pre(*_args):
    """A file is being loaded: a job of the old file can never apply; forget it."""
    _release()


def register():
    bpy.types.WindowManager.synergist_job = bpy.props.PointerProperty(type=SYNERGIST_PG_job)
    handlers.add("load_pre", _on_load_pre)


def unregister():
    _release()
    handlers.remove("load_pre", _on_load_pre)
    if hasattr(bpy.types.WindowManager, "synergist_job"):
        del bpy.types.WindowManager.synergist_job
