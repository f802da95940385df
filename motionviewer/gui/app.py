"""Starting the viewer: the QApplication, an X display for headless screenshots, ``run_viewer``.

Qt viewports need an X server with OpenGL (pyvistaqt draws through a ``QOpenGLWidget``; Qt's
``offscreen`` platform has no OpenGL). For ``--screenshot`` on a machine without ``DISPLAY``,
:func:`ensure_display` starts a private ``Xvfb`` (24-bit, 1920x1080) for the life of the process
when the binary is installed, so scripts and CI need no ``xvfb-run`` wrapper; the interactive
viewer without a display is an error that says what to do.
"""

from __future__ import annotations

import atexit
import logging
import os
import shutil
import subprocess
import sys
import threading
import time
from typing import Any

from motionviewer.core.errors import MotionViewerError, ParameterError

__all__ = ["make_app", "run_viewer", "ensure_display", "DEMO_PAIR", "VIEWPORTS"]

log = logging.getLogger(__name__)

#: the paper's demo: a normal walk against a one-leg-hurt walk
DEMO_PAIR = ("demo:neutral", "demo:limp-left")
VIEWPORTS = ("window", "a", "b", "synth", "plot")
_XVFB = None


def ensure_display(start_xvfb: bool = True) -> None:
    """Make sure Qt can open an X display with OpenGL.

    Parameters
    ----------
    start_xvfb : bool
        Without ``DISPLAY``, start ``Xvfb -displayfd`` (a free display number chosen by the
        server) and point ``DISPLAY`` at it; it is terminated at exit.

    Raises
    ------
    MotionViewerError
        No display and no Xvfb.
    """
    global _XVFB
    platform = os.environ.get("QT_QPA_PLATFORM", "")
    if platform.split(":")[0] in ("offscreen", "minimal", "vnc"):
        raise MotionViewerError(f"QT_QPA_PLATFORM={platform} has no OpenGL for the 3D views: unset it "
                                "(for --screenshot without a display the viewer starts its own Xvfb)")
    if os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"):
        return
    xvfb = shutil.which("Xvfb")
    if not start_xvfb or xvfb is None:
        raise MotionViewerError("the viewer needs a display: no DISPLAY is set "
                                "(run it under xvfb-run -a -s \"-screen 0 1920x1080x24\" on a headless machine)")
    r, w = os.pipe()
    proc = subprocess.Popen([xvfb, "-displayfd", str(w), "-screen", "0", "1920x1080x24", "-nolisten", "tcp"],
                            pass_fds=(w,), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    os.close(w)
    with os.fdopen(r) as fh:
        number = fh.readline().strip()
    if not number:
        proc.kill()
        raise MotionViewerError("could not start Xvfb for the headless screenshot")
    _XVFB = proc
    os.environ["DISPLAY"] = f":{number}"
    os.environ.setdefault("QT_QPA_PLATFORM", "xcb")
    atexit.register(_stop_xvfb)
    log.info("started Xvfb on :%s", number)


def _stop_xvfb():
    global _XVFB
    if _XVFB is not None:
        _XVFB.terminate()
        try:
            _XVFB.wait(5)
        except subprocess.TimeoutExpired:
            _XVFB.kill()
        _XVFB = None


def make_app() -> Any:
    """The QApplication (created once), with the organisation/application names QSettings uses."""
    from qtpy import QtWidgets

    app = QtWidgets.QApplication.instance()
    if app is None:
        app = QtWidgets.QApplication(sys.argv[:1])
    app.setOrganizationName("motionviewer")
    app.setApplicationName("motionviewer")
    return app


class _SlotErrors:
    """``sys.excepthook`` while the viewer runs: an exception escaping a Qt slot (a bug) is
    logged and shown as a dialog instead of a traceback on stderr, and the window stays up.
    In screenshot mode it is kept and re-raised as an error once rendering is done."""

    def __init__(self, interactive):
        self.interactive = interactive
        self.errors = []
        self._previous = sys.excepthook

    def __call__(self, etype, value, tb):
        log.error("unexpected error in the viewer", exc_info=(etype, value, tb))
        self.errors.append(value)
        if self.interactive:
            from qtpy import QtWidgets

            QtWidgets.QMessageBox.critical(None, "Unexpected error", f"{etype.__name__}: {value}")

    def __enter__(self):
        sys.excepthook = self
        return self

    def __exit__(self, *exc):
        sys.excepthook = self._previous

    def check(self):
        if self.errors:
            e = self.errors[0]
            raise MotionViewerError(f"viewer failed: {type(e).__name__}: {e}")


def _wait_idle(window, timeout_s=120.0):
    """Process events until the worker has delivered the newest result."""
    import time

    from qtpy import QtWidgets

    t0 = time.perf_counter()
    while window.worker.busy or (window.session is not None and window.result is None):
        QtWidgets.QApplication.processEvents()
        if time.perf_counter() - t0 > timeout_s:
            raise MotionViewerError(f"synthesis did not finish within {timeout_s:.0f} s")
        time.sleep(0.005)


class _FirstPaint:
    """Calls ``then()`` once, on the first paint event of a widget (an event filter)."""

    def __init__(self, widget, then):
        from qtpy import QtCore

        class Filter(QtCore.QObject):
            def eventFilter(inner, obj, event):  # noqa: N802,N805 (Qt's name; inner is the filter)
                if event.type() == QtCore.QEvent.Type.Paint and not self.done:
                    self.done = True
                    then()
                return False

        self.done = False
        self.filter = Filter(widget)
        widget.installEventFilter(self.filter)


def boot_window(app: Any, size: tuple | None = None, user_mapping: dict | None = None, restore: bool = True) -> tuple:
    """The interactive start: a splash painted first, then the 3D imports and the main window.

    The splash needs only qtpy, so it is on screen well within a second of the process start;
    pyvista/VTK are imported (the ~2 s floor) and the viewports built while it says so, and the
    main window replaces it as soon as it is painted. The clips are not opened here: the caller
    opens them once the window is live.

    Returns
    -------
    (MainWindow, Splash)
        The window, shown and painted; the splash, closed. ``splash.painted_before_window`` is
        True when the splash had painted before the window was built (tests read it).
    """
    from qtpy import QtCore, QtWidgets

    from motionviewer.gui.splash import Splash, log_event

    # the viewer model's numpy/scipy imports need no Qt: on a second core they load while this
    # thread imports VTK (the window imports them next and waits for the rest, if any)
    threading.Thread(target=_preimport, name="preimport", daemon=True).start()
    splash = Splash(n_steps=3)
    splash.show_now()
    splash.step("loading the 3D engine (pyvista, VTK)...")
    from motionviewer.gui.main_window import MainWindow  # the heavy import, with the splash up

    log_event("imported")
    splash.step("building the viewports...")
    splash.painted_before_window = splash.painted
    window = MainWindow(restore=restore, defer_plots=True)
    window.user_mapping = user_mapping
    if size is not None:
        window.resize(int(size[0]), int(size[1]))
    log_event("built")
    splash.step("opening the clips...")
    painted = _FirstPaint(window, lambda: log_event("live"))
    window.show()
    t0 = time.perf_counter()
    while not painted.done and time.perf_counter() - t0 < 5.0:
        QtWidgets.QApplication.processEvents(QtCore.QEventLoop.ProcessEventsFlag.AllEvents, 20)
    window.grid.render()
    splash.close()
    window.plot.build()  # the 2D plots (pyqtgraph), before the clips need them
    window.inspector.build()
    log_event("plots")
    if os.environ.get("MOTIONVIEWER_STARTUP_QUIT"):  # benchmarks/startup.py: stop once the clips are shown
        def clips_shown(_result: Any) -> None:
            log_event("clips")
            QtCore.QTimer.singleShot(0, app.quit)

        window.result_shown.connect(clips_shown)
    return window, splash


def _preimport():
    try:
        import motionviewer.viewer  # noqa: F401
    except Exception:  # noqa: BLE001 (the main thread's import reports any error)
        pass


def _open_first(window, a, b, params, demo):
    """Open the first pair in the live window (saved parameters unless given), then the demo."""
    saved = window.saved_params() if params is None else None
    ok = window.open_pair(a, b, params if params is not None else saved)
    if ok and demo is not None:
        window.apply_demo(demo)
    if not ok:
        log.warning("starting without clips")


def teardown(window: Any) -> None:
    """Close the window and its plotters in the order that does not crash (see DESIGN.md)."""
    import pyvista as pv
    from qtpy import QtCore, QtWidgets

    window.close()
    for _ in range(2):
        QtWidgets.QApplication.processEvents()
        QtWidgets.QApplication.sendPostedEvents(None, QtCore.QEvent.Type.DeferredDelete)
    pv.close_all()


def run_viewer(a: Any = None, b: Any = None, params: Any = None, screenshot: Any = None, frame: int | None = None,
               viewport: str | None = None, size: tuple | None = None, user_mapping: dict | None = None,
               demo: Any = None) -> int:
    """Open the viewer on clips ``a`` and ``b`` (the demo pair when both are None).

    Parameters
    ----------
    a, b : str, path-like or Motion, optional
    params : motionviewer.core.pipeline.Params, optional
        Default: interactively, the parameters saved in the settings, else ``Params()``; for a
        screenshot always ``Params()`` (saved settings are not read, so scripts get the same
        image on every machine).
    screenshot : path-like, optional
        Render and write this PNG, then exit without showing a window on screen.
    frame : int, optional
        Frame (of A's 30 fps timing) for the screenshot; default 0.
    viewport : {"window", "a", "b", "synth", "plot"}, optional
        What the screenshot shows (default the whole window).
    size : (int, int), optional
        Window size in pixels (default: saved geometry, else 1500x950).
    user_mapping : dict, optional
        Joint-mapping overrides for every clip the window opens
        (:func:`motionviewer.core.skeleton.load_mapping_file`).
    demo : motionviewer.demos.Demo, optional
        A guided demo to apply once the window is open (its clips, parameters and paragraph);
        ``a``/``b``/``params`` default to the demo's.

    Returns
    -------
    int
        Exit status (0).

    Raises
    ------
    MotionViewerError
        In screenshot mode, for clips that cannot be opened (interactively: a dialog instead).
    """
    if demo is not None and a is None:
        a, b = demo.a, demo.b
        params = demo.make_params() if params is None else params
    if (a is None) != (b is None):
        raise ParameterError("give two clips (A and B) or none for the demo pair")
    if a is None:
        a, b = DEMO_PAIR
    viewport = viewport or "window"
    if viewport not in VIEWPORTS:
        raise ParameterError(f"--viewport must be one of {', '.join(VIEWPORTS)}; got {viewport!r}")
    if frame is not None and int(frame) < 0:
        raise ParameterError(f"--frame must be >= 0, got {frame}")
    headless = screenshot is not None
    if headless:
        suffix = os.path.splitext(os.fspath(screenshot))[1].lower()
        if suffix != ".png":  # refused before any work: a PNG under a .jpg name would mislead
            raise ParameterError(f"--screenshot writes PNG images: name the file .png, got {suffix or 'no suffix'!r}")
        folder = os.path.dirname(os.path.abspath(os.fspath(screenshot)))
        if not os.path.isdir(folder):
            raise MotionViewerError(f"folder does not exist: {folder}")
    ensure_display(start_xvfb=headless)
    app = make_app()
    from qtpy import QtCore

    if not headless:
        with _SlotErrors(interactive=True):
            window, _splash = boot_window(app, size=size, user_mapping=user_mapping)
            # the clips are read with the window live (open_pair keeps painting while it waits)
            QtCore.QTimer.singleShot(0, lambda: _open_first(window, a, b, params, demo))
            return int(app.exec())
    from motionviewer.gui.main_window import MainWindow

    window = MainWindow(restore=False)
    window.user_mapping = user_mapping
    if size is not None:
        window.resize(int(size[0]), int(size[1]))
    errors = _SlotErrors(interactive=False)
    try:
        errors.__enter__()
        # rendered and grabbed but never mapped on a screen
        window.setAttribute(QtCore.Qt.WidgetAttribute.WA_DontShowOnScreen, True)
        window.show()
        app.processEvents()
        window.open_pair(a, b, params, report=False)
        if demo is not None:
            window.apply_demo(demo)
        _wait_idle(window)
        n = window.clock.n_frames
        f = 0 if frame is None else int(frame)
        if f >= n:
            raise ParameterError(f"--frame {f} is past the last frame ({n - 1}) of the clip")
        window.clock.seek(f)
        window.show_frame(f)
        for _ in range(3):
            app.processEvents()
        errors.check()
        window.save_screenshot(screenshot, viewport)
        log.info("wrote %s (%s, frame %d)", screenshot, viewport, f)
    finally:
        teardown(window)
        errors.__exit__()
    return 0
