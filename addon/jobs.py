"""Long-running work off Blender's main thread, with progress and cancel.

A :class:`Job` runs ``fn(progress, cancelled)`` where ``progress(fraction, message="")`` reports
0..1 and ``cancelled()`` returns True once the user pressed Esc; ``fn`` must never touch bpy
(it computes from plain data prepared on the main thread) and returns a result that the caller
applies on the main thread. :func:`run_sync` runs it in the caller's thread (headless,
background mode, tests, the demo).

:class:`JobOperator` is the operator mix-in: ``prepare(context) -> fn`` (main thread, reads
bpy), ``apply(context, result)`` (main thread, writes bpy). In background mode or when called
via ``execute`` it runs synchronously; from ``invoke`` it runs a worker thread, polls it with a
window-manager timer, shows progress (``window_manager.progress_*`` and
``scene.synergist.job_status``), and Esc cancels: a cancelled job applies nothing.
"""

import threading

import bpy

from ..errors import SynergistError


class Cancelled(Exception):
    """Raised inside a job function to stop early (``cancelled()`` was True)."""


class Job:
    def __init__(self, fn, title="Synergist"):
        self.fn = fn
        self.title = title
        self.fraction = 0.0
        self.message = ""
        self.result = None
        self.error = None
        self.done = False
        self._cancel = threading.Event()
        self._lock = threading.Lock()
        self._thread = None

    def progress(self, fraction, message=""):
        with self._lock:
            self.fraction = min(1.0, max(0.0, float(fraction)))
            if message:
                self.message = str(message)
        if self._cancel.is_set():
            raise Cancelled()

    def cancelled(self):
        return self._cancel.is_set()

    def cancel(self):
        self._cancel.set()

    def _body(self):
        try:
            self.result = self.fn(self.progress, self.cancelled)
            if self._cancel.is_set():
                raise Cancelled()
        except Cancelled:
            self.error = Cancelled()
        except Exception as exc:  # reported on the main thread
            self.error = exc
        finally:
            self.done = True

    def start(self):
        self._thread = threading.Thread(target=self._body, name=self.title, daemon=True)
        self._thread.start()
        return self

    def run_sync(self):
        """Run in this thread; return the result or raise the job's error."""
        self._body()
        if self.error is not None:
            raise self.error
        return self.result

    def status(self):
        with self._lock:
            return self.fraction, self.message


def run_sync(fn, title="Synergist"):
    return Job(fn, title).run_sync()


def error_line(exc):
    return " ".join(str(exc).split()) or type(exc).__name__


def _interactive(context):
    return not bpy.app.background and context.window_manager is not None and context.window is not None


class JobOperator:
    """Mix-in for operators whose work may take longer than half a second."""

    job_title = "Synergist"
    # File-browser operators (ImportHelper) reach execute(), not invoke(), after the browser:
    # with this set, execute() in an interactive session runs the job modally too.
    modal_from_execute = False

    def prepare(self, context):  # -> fn(progress, cancelled)
        raise NotImplementedError

    def apply(self, context, result):  # -> {"FINISHED"} or {"CANCELLED"}
        raise NotImplementedError

    def _prepare_or_report(self, context):
        try:
            return self.prepare(context)
        except SynergistError as exc:
            self.report({"ERROR"}, error_line(exc))
            return None

    def _apply_or_report(self, context, result):
        try:
            return self.apply(context, result) or {"FINISHED"}
        except SynergistError as exc:
            self.report({"ERROR"}, error_line(exc))
            return {"CANCELLED"}

    def execute(self, context):
        if self.modal_from_execute and _interactive(context):
            return self._start_modal(context)
        fn = self._prepare_or_report(context)
        if fn is None:
            return {"CANCELLED"}
        try:
            result = Job(fn, self.job_title).run_sync()
        except (SynergistError, OSError) as exc:
            self.report({"ERROR"}, error_line(exc))
            return {"CANCELLED"}
        except Cancelled:
            return {"CANCELLED"}
        return self._apply_or_report(context, result)

    def invoke(self, context, event):
        if not _interactive(context):
            return self.execute(context)
        return self._start_modal(context)

    def _start_modal(self, context):
        fn = self._prepare_or_report(context)
        if fn is None:
            return {"CANCELLED"}
        self._job = Job(fn, self.job_title).start()
        wm = context.window_manager
        self._timer = wm.event_timer_add(0.1, window=context.window)
        wm.progress_begin(0, 100)
        context.scene.synergist.job_status = f"{self.job_title}: started (Esc cancels)"
        wm.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def _finish(self, context, status):
        wm = context.window_manager
        wm.event_timer_remove(self._timer)
        wm.progress_end()
        context.scene.synergist.job_status = status
        context.scene.synergist.job_progress = 0.0
        for area in context.screen.areas if context.screen else ():
            area.tag_redraw()

    def modal(self, context, event):
        job = self._job
        if event.type == "ESC":
            job.cancel()
            self._finish(context, f"{self.job_title}: cancelled")
            self.report({"WARNING"}, f"{self.job_title}: cancelled, nothing changed")
            return {"CANCELLED"}
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        fraction, message = job.status()
        context.window_manager.progress_update(int(100 * fraction))
        context.scene.synergist.job_progress = fraction
        context.scene.synergist.job_status = f"{self.job_title}: {message or 'working'} ({100 * fraction:.0f} %)"
        for area in context.screen.areas if context.screen else ():
            area.tag_redraw()
        if not job.done:
            return {"RUNNING_MODAL"}
        if isinstance(job.error, Cancelled):
            self._finish(context, f"{self.job_title}: cancelled")
            return {"CANCELLED"}
        if job.error is not None:
            self._finish(context, f"{self.job_title}: failed")
            self.report({"ERROR"}, error_line(job.error))
            return {"CANCELLED"}
        self._finish(context, f"{self.job_title}: done")
        return self._apply_or_report(context, job.result)
