"""Background computation for the window: one worker thread, newest request wins.

A decomposition (changing ``k``, ``f`` or ``m``) runs in a ``QThreadPool`` of **one** thread: the
second core stays with the renderer, and two decompositions at once would only slow each other
(BLAS and the GIL). Requests are numbered (a generation counter): while one runs, a newer one
replaces any waiting one (the waiting one is dropped unrun), and a result whose generation is
not the newest is dropped when it arrives. So when the user keeps dragging, at most one stale
job finishes and nothing stale reaches the screen.
"""

from __future__ import annotations

import logging
import threading
from typing import Any, Callable

from qtpy import QtCore, QtWidgets

from motionviewer.core.errors import MotionViewerError

__all__ = ["Worker", "run_off_thread"]

log = logging.getLogger(__name__)


class _Signals(QtCore.QObject):
    finished = QtCore.Signal(int, object)
    failed = QtCore.Signal(int, str)


class _Task(QtCore.QRunnable):
    def __init__(self, generation, fn):
        super().__init__()
        self.generation = generation
        self.fn = fn
        self.signals = _Signals()

    def run(self):
        fn, self.fn = self.fn, None  # PySide keeps finished tasks alive: do not keep the closure's Session too
        try:
            result = fn()
        except MotionViewerError as exc:
            self.signals.failed.emit(self.generation, str(exc))
        except Exception as exc:  # a bug must not kill the worker thread silently
            log.exception("background task failed")
            self.signals.failed.emit(self.generation, f"{type(exc).__name__}: {exc}")
        else:
            self.signals.finished.emit(self.generation, result)
        finally:
            del fn


class Worker(QtCore.QObject):
    """Runs callables off the GUI thread; only the newest request's outcome is delivered.

    Signals
    -------
    finished(int, object)
        Generation and return value of the newest request.
    failed(int, str)
        Generation and message when the newest request raised.
    busy_changed(bool)
    """

    finished = QtCore.Signal(int, object)
    failed = QtCore.Signal(int, str)
    busy_changed = QtCore.Signal(bool)

    def __init__(self, parent: QtCore.QObject | None = None) -> None:
        super().__init__(parent)
        self.pool = QtCore.QThreadPool(self)
        self.pool.setMaxThreadCount(1)
        self.generation = 0
        self._running = None
        self._pending = None
        self.n_dropped = 0

    @property
    def busy(self) -> bool:
        return self._running is not None or self._pending is not None

    def submit(self, fn: Callable[[], Any]) -> int:
        """Queue ``fn()``; returns its generation. An older waiting request is dropped."""
        self.generation += 1
        task = _Task(self.generation, fn)
        task.signals.finished.connect(self._on_finished, QtCore.Qt.ConnectionType.QueuedConnection)
        task.signals.failed.connect(self._on_failed, QtCore.Qt.ConnectionType.QueuedConnection)
        was_busy = self.busy
        if self._running is None:
            self._start(task)
        else:
            if self._pending is not None:
                self.n_dropped += 1
            self._pending = task
        if not was_busy:
            self.busy_changed.emit(True)
        return self.generation

    def cancel(self) -> None:
        """Forget everything queued or running (results still arriving are dropped)."""
        self.generation += 1
        self._pending = None

    def _start(self, task):
        self._running = task
        task.setAutoDelete(False)  # we keep the reference until its signals arrive
        self.pool.start(task)

    def _next(self):
        self._running = None
        if self._pending is not None:
            task, self._pending = self._pending, None
            self._start(task)
        if not self.busy:
            self.busy_changed.emit(False)

    def _on_finished(self, generation, result):
        stale = generation != self.generation
        self._next()
        if stale:
            self.n_dropped += 1
            log.debug("dropped stale result of generation %d", generation)
            return
        self.finished.emit(generation, result)

    def _on_failed(self, generation, message):
        stale = generation != self.generation
        self._next()
        if not stale:
            self.failed.emit(generation, message)

    def wait(self, msecs: int = 5000) -> bool:
        """Block until the running task ends (used on close)."""
        self._pending = None
        return self.pool.waitForDone(int(msecs))


def run_off_thread(fn: Callable[[], Any], waiting: Callable[[], None] | None = None,
                   label: str = "motionviewer-open") -> Any:
    """``fn()`` on a helper thread while the GUI keeps painting; returns or raises its outcome.

    Reading a 120 fps capture and preparing a pair take 0.2-0.5 s (more under load). The window
    must not freeze meanwhile: it keeps repainting (``waiting()`` is called once if ``fn`` is
    not done within 50 ms, to show a busy bar), but keyboard and mouse input waits until ``fn``
    is done, so nothing can change under it (``fn`` must not touch Qt or VTK: it reads files and
    computes).
    """
    box = {}

    def run():
        try:
            box["value"] = fn()
        except BaseException as exc:  # handed back to the GUI thread below
            box["error"] = exc

    thread = threading.Thread(target=run, name=label, daemon=True)
    thread.start()
    thread.join(0.05)  # most opens are over by now: no flicker of the busy bar
    if thread.is_alive():
        if waiting is not None:
            waiting()
        app = QtWidgets.QApplication.instance()
        while thread.is_alive() and app is not None:
            app.processEvents(QtCore.QEventLoop.ProcessEventsFlag.ExcludeUserInputEvents, 30)
            thread.join(0.02)
    if "error" in box:
        raise box["error"]
    return box["value"]
