"""Long work as a modal operator: computed off the main thread, written on it.

An operator's work is a ``Job``: ``compute(progress)``, a plain function of data already copied
out of Blender (numpy arrays, options; no bpy), and ``write(context, result)``, which makes the
Blender data and returns the operator's result. ``JobOperator`` is the operator mixin:

- ``execute`` runs the job to completion at once: scripts (``bpy.ops`` runs EXEC_DEFAULT), a
  background Blender (``blender -b``) and Adjust Last Operation (redo runs ``execute``).
- ``invoke`` (a click in a window) runs ``compute`` in a worker thread and polls it on a timer:
  the stage and the object in the status bar, the window's progress cursor and a bar in the
  panel (``draw_progress``). Esc cancels: the worker stops at its next stage and nothing is
  written. ``write`` runs on the main thread when the worker is done; the operator's UNDO flag
  makes that one undo step.

A bad selection is refused before the worker starts (``job`` raises), so it is reported at once.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

import bpy

from ..core.errors import USER_ERRORS
from .context import window_manager_of, window_of, workspace_of

T = TypeVar("T")
ProgressCallback = Callable[[str, float], None]

POLL_S = 0.1  # how often the modal operator looks at the worker
STEPS = 1000  # the window manager's progress cursor counts to this
CANCEL_KEYS = {"ESC"}
# Events that pass on to Blender while a job runs (timers, the window, looking around the view);
# any other (a click, a key) is held back, so the scene stays as it was read until the result is
# written.
PASSED = {"NONE", "MIDDLEMOUSE", "MOUSEROTATE", "WINDOW_DEACTIVATE"}
PASSED_PREFIXES = ("TIMER", "MOUSEMOVE", "INBETWEEN_MOUSEMOVE", "WHEEL", "TRACKPAD", "NDOF")


class Cancelled(Exception):
    """Raised in the worker by ``Progress`` at the first stage after Esc: the job stops there."""


class Progress:
    """The worker's progress, read by the main thread: the current stage's label and the share
    of the whole job done (0 to 1). Every stage the worker starts is kept in ``stages``.

    Calling it records a stage; after ``cancel`` it raises ``Cancelled`` instead, so a core
    function taking a ``progress`` callback stops at its next stage. ``on_update`` (the
    synchronous path's status bar) is called with each stage, in the calling thread.
    """

    def __init__(self, on_update: ProgressCallback | None = None) -> None:
        self._lock = threading.Lock()
        self._cancel = threading.Event()
        self._label = ""
        self._done = 0.0
        self.stages: list[tuple[str, float]] = []
        self.on_update = on_update

    def __call__(self, label: str, done: float) -> None:
        if self._cancel.is_set():
            raise Cancelled(label)
        done = min(max(float(done), 0.0), 1.0)
        with self._lock:
            self._label, self._done = label, done
            self.stages.append((label, done))
        if self.on_update is not None:
            self.on_update(label, done)

    def cancel(self) -> None:
        """Ask the worker to stop at its next stage."""
        self._cancel.set()

    @property
    def cancelled(self) -> bool:
        return self._cancel.is_set()

    def state(self) -> tuple[str, float]:
        """The current stage's label and the share done."""
        with self._lock:
            return self._label, self._done


def within(progress: ProgressCallback | None, start: float, end: float, prefix: str = "") -> ProgressCallback:
    """A callback for one part of a job, the span ``start`` to ``end`` of the whole: the part's own
    share done (0 to 1) is mapped into the span and its labels get ``prefix``. None: a callback
    that does nothing."""

    def report(label: str, done: float) -> None:
        if progress is not None:
            progress(f"{prefix}{label}" if prefix else label, start + (end - start) * done)

    return report


@dataclass
class Job(Generic[T]):
    """An operator's work: ``compute`` (in the worker; no bpy) and ``write`` (on the main
    thread, with what ``compute`` returned; returns the operator's result). ``title`` starts
    the status line. ``read``: reading that must be done on the main thread before ``compute``
    (an animated mesh's frames), one step per ``next``, each yielding its label and the share of
    the job done; closing it (Esc) undoes what reading changed."""

    title: str
    compute: Callable[[Progress], T]
    write: Callable[[bpy.types.Context, T], set[str]]
    read: Iterator[tuple[str, float]] | None = None


Report = Callable[[Any, str], Any]  # Operator.report: ({"ERROR"}, message)


def _finish_error(error: BaseException, report: Report) -> set[str]:
    """The operator's result for a job that raised: Esc and user errors are reported and
    CANCELLED; anything else is a bug and propagates."""
    if isinstance(error, Cancelled):
        report({"INFO"}, "Cancelled: nothing was made")
        return {"CANCELLED"}
    if isinstance(error, USER_ERRORS):
        report({"ERROR"}, str(error))
        return {"CANCELLED"}
    raise error


def run_now(context: bpy.types.Context, job: Job[Any], report: Report) -> set[str]:
    """Run ``job`` to completion in this thread, the window manager's progress cursor and the
    status line following its stages (where there is a window)."""
    wm = window_manager_of(context)
    workspace = workspace_of(context)

    def update(label: str, done: float) -> None:
        wm.progress_update(int(done * STEPS))
        if workspace is not None:
            workspace.status_text_set(f"{job.title}: {label}")

    progress = Progress(update)
    wm.progress_begin(0, STEPS)
    try:
        for label, done in job.read or ():
            progress(label, done)
        result = job.compute(progress)
    except BaseException as e:  # user errors are reported, the rest re-raised
        return _finish_error(e, report)
    finally:
        wm.progress_end()
        if workspace is not None:
            workspace.status_text_set(None)
    return job.write(context, result)


RUNNING: dict[str, Runner] = {}  # "job": the modal job of this session, if one runs (the panel's bar)


class Runner:
    """One job's worker thread, driven by a modal operator (``JobOperator.modal`` passes its
    events to ``step``). ``start`` starts the worker and the timer; ``step`` answers an event:
    PASS_THROUGH or RUNNING_MODAL while the worker runs, then ``job.write``'s result (or
    CANCELLED)."""

    def __init__(self, job: Job[Any], report: Report) -> None:
        self.job = job
        self.report = report
        self.progress = Progress()
        self._result: list[Any] = []
        self._error: list[BaseException] = []
        self._thread = threading.Thread(target=self._work, name=f"point2skeleton: {job.title}", daemon=True)
        self._timer: bpy.types.Timer | None = None
        self._reading = job.read  # main-thread steps, one per timer tick, before the worker starts

    def _work(self) -> None:
        try:
            self._result.append(self.job.compute(self.progress))
        except BaseException as e:  # handed to the main thread
            self._error.append(e)

    def start(self, context: bpy.types.Context) -> None:
        """Start the worker, the timer and the progress display."""
        wm = window_manager_of(context)
        self._timer = wm.event_timer_add(POLL_S, window=window_of(context))
        wm.progress_begin(0, STEPS)
        RUNNING["job"] = self
        if self._reading is None:
            self._thread.start()
        self._show(context)

    @property
    def running(self) -> bool:
        return self._reading is not None or self._thread.is_alive()

    def _read_step(self, context: bpy.types.Context) -> set[str] | None:
        """One main-thread reading step (None: read, or more to read), the worker started once
        the reading is done; after Esc, or when reading fails, the reading is closed and the
        job ends."""
        assert self._reading is not None
        try:
            if self.progress.cancelled:
                raise Cancelled("reading")
            label, done = next(self._reading)
            self.progress(label, done)
        except StopIteration:
            self._reading = None
            self._thread.start()
        except BaseException as e:  # Esc and user errors are reported, the rest re-raised
            self.stop(context)
            return _finish_error(e, self.report)
        return None

    def status(self) -> str:
        """The status line: the job, its stage and its share done."""
        label, done = self.progress.state()
        if self.progress.cancelled:
            return f"{self.job.title}: cancelling…"
        stage = f": {label}" if label else ""
        return f"{self.job.title}{stage} ({100 * done:.0f} %)  Esc: cancel"

    def _show(self, context: bpy.types.Context) -> None:
        _, done = self.progress.state()
        window_manager_of(context).progress_update(int(done * STEPS))
        workspace = workspace_of(context)
        if workspace is not None:
            workspace.status_text_set(self.status())
        _redraw_panels(context)

    def step(self, context: bpy.types.Context, event: Any) -> set[str]:
        """Answer one event: Esc cancels, a timer tick shows the progress (PASS_THROUGH while the
        worker runs) and, once the worker is done, writes the result (the job's result) or
        reports why not (CANCELLED). Other events pass (PASS_THROUGH) or are held back
        (RUNNING_MODAL)."""
        kind = str(getattr(event, "type", ""))
        if kind in CANCEL_KEYS:
            self.progress.cancel()
            self._show(context)
            return {"RUNNING_MODAL"}
        passed = kind in PASSED or kind.startswith(PASSED_PREFIXES)
        if kind != "TIMER":
            return {"PASS_THROUGH"} if passed else {"RUNNING_MODAL"}
        if self._reading is not None and (ended := self._read_step(context)) is not None:
            return ended
        if self.running:  # every timer's tick is passed on: other timers are not this job's
            self._show(context)
            return {"PASS_THROUGH"}
        self._thread.join()
        cancelled = self.progress.cancelled
        self.stop(context)
        if self._error:
            return _finish_error(self._error[0], self.report)
        if cancelled:  # Esc after the last stage: still nothing is written
            return _finish_error(Cancelled(), self.report)
        return self.job.write(context, self._result[0])

    def stop(self, context: bpy.types.Context) -> None:
        """Remove the timer and the progress display, close the reading (the worker is left to
        end on its own)."""
        self.progress.cancel()
        if self._reading is not None:
            reading, self._reading = self._reading, None
            close = getattr(reading, "close", None)
            if close is not None:
                close()
        wm = window_manager_of(context)
        if self._timer is not None:
            wm.event_timer_remove(self._timer)
            self._timer = None
        wm.progress_end()
        workspace = workspace_of(context)
        if workspace is not None:
            workspace.status_text_set(None)
        if RUNNING.get("job") is self:
            del RUNNING["job"]
        _redraw_panels(context)


def _redraw_panels(context: bpy.types.Context) -> None:
    """Redraw the 3D views' sidebars (the panel's progress bar)."""
    screen = getattr(context, "screen", None)
    for area in getattr(screen, "areas", ()):
        if area.type == "VIEW_3D":
            for region in area.regions:
                if region.type == "UI":
                    region.tag_redraw()


def draw_progress(layout: bpy.types.UILayout) -> bool:
    """Draw the running job's progress bar (a label before Blender 4.0, which has no
    ``UILayout.progress``). Returns whether a job is running."""
    runner = RUNNING.get("job")
    if runner is None:
        return False
    _, done = runner.progress.state()
    text = runner.status()
    bar = getattr(layout, "progress", None)
    if bar is not None:
        bar(factor=done, type="BAR", text=text)
    else:
        layout.label(text=text, icon="TIME")
    return True


class JobOperator:
    """Mixin for an operator whose work is a ``Job`` (put it before ``bpy.types.Operator``).

    The operator defines ``job(context)``: it reads and checks what the job needs (raising a
    user error for a bad selection or settings, reported at once) and returns the ``Job``.
    ``prepare(context)`` runs before the job in ``invoke`` only (the panel's settings). A click
    in a window runs the job modal; everything else runs it at once."""

    def job(self, context: bpy.types.Context) -> Job[Any]:
        raise NotImplementedError

    def prepare(self, context: bpy.types.Context) -> None:
        """What ``invoke`` does before the job (nothing unless the operator says)."""

    def _report(self) -> Report:
        assert isinstance(self, bpy.types.Operator)  # the mixin is put before bpy.types.Operator
        return self.report

    def _make_job(self, context: bpy.types.Context) -> Job[Any] | set[str]:
        try:
            return self.job(context)
        except USER_ERRORS as e:
            self._report()({"ERROR"}, str(e))
            return {"CANCELLED"}

    def execute(self, context: bpy.types.Context) -> set[str]:
        job = self._make_job(context)
        if isinstance(job, set):
            return job
        return run_now(context, job, self._report())

    def invoke(self, context: bpy.types.Context, event: Any) -> set[str]:
        self.prepare(context)
        if "job" in RUNNING:
            self._report()({"ERROR"}, f"{RUNNING['job'].job.title} is still running: wait for it or press Esc")
            return {"CANCELLED"}
        if bpy.app.background or window_of(context) is None:
            return self.execute(context)
        job = self._make_job(context)
        if isinstance(job, set):
            return job
        self._runner = Runner(job, self._report())
        self._runner.start(context)
        window_manager_of(context).modal_handler_add(self)  # pyright: ignore[reportArgumentType]
        return {"RUNNING_MODAL"}

    def modal(self, context: bpy.types.Context, event: Any) -> set[str]:
        runner: Runner | None = getattr(self, "_runner", None)
        if runner is None:
            return {"CANCELLED"}
        result = runner.step(context, event)
        if "RUNNING_MODAL" not in result and "PASS_THROUGH" not in result:
            self._runner = None
        return result

    def cancel(self, context: bpy.types.Context) -> None:
        """Blender ends the operator (the window closes, the file is reloaded): stop the job."""
        runner: Runner | None = getattr(self, "_runner", None)
        if runner is not None:
            runner.stop(context)
            self._runner = None
