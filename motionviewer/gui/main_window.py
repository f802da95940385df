"""The main window: three skeleton viewports, the DTW plot, controls, playback and inspector.

The window holds no maths. Everything it shows comes from a
:class:`motionviewer.core.pipeline.Session`: ``prepared(params)`` gives the canonical 30 fps
clips and the DTW alignment, ``decompose(params)`` the basic motions (slow: run in the worker
thread), ``synthesize(params)`` the result (fast once the decomposition is cached, so run on the
GUI thread; an ``alpha`` change is shown in the same event).

What each view shows, on one clock in A's timing (the synthesised clip follows A's timing):
A's frame ``i``; B's own frame matched to ``i`` by the DTW path (B keeps its own poses, not a
resampled copy); the result's frame ``i``.

Settings (QSettings, organisation and application ``motionviewer``; tests point
``MOTIONVIEWER_SETTINGS`` at an INI file): window geometry and dock layout, splitter sizes, the
last pair opened, the recent files and the parameters. ``motionviewer`` with no arguments still
opens the demo pair, as documented; the last pair is one click away in File > Recent.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import os
import threading

import numpy as np
from qtpy import QtCore, QtGui, QtWidgets

from motionviewer.core.errors import MotionViewerError, ParameterError
from motionviewer.core.io import read_suffixes
from motionviewer.gui.alignment_plot import AlignmentPlot
from motionviewer.gui.controls import ControlsPanel
from motionviewer.gui.inspector import ComponentInspector, joint_values
from motionviewer.gui.playback import PlaybackBar, PlaybackClock
from motionviewer.gui.skeleton_view import ViewportGrid
from motionviewer.gui.workers import Worker

__all__ = ["MainWindow", "make_settings", "VIEW_NAMES", "MOTION_SUFFIXES"]

log = logging.getLogger(__name__)

VIEW_NAMES = ("a", "b", "synth")
MOTION_SUFFIXES = read_suffixes()  # every suffix the reader registry (plugins included) reads
MAX_RECENT = 10
#: Session errors that are not the project's own types still must not crash the window
_FALLBACK_ERRORS = (ValueError, np.linalg.LinAlgError, OSError)


def make_settings() -> QtCore.QSettings:
    """The application's QSettings: ``$MOTIONVIEWER_SETTINGS`` (an INI file) if set, else the
    per-user INI of organisation/application ``motionviewer``."""
    path = os.environ.get("MOTIONVIEWER_SETTINGS")
    if path:
        if os.path.lexists(path):  # a FIFO would block and /dev/zero fill memory (issue 15)
            from motionviewer.core.io.files import MAX_CONFIG_BYTES, check_regular_file

            check_regular_file(path, "settings (INI)", MAX_CONFIG_BYTES)
        return QtCore.QSettings(path, QtCore.QSettings.Format.IniFormat)
    return QtCore.QSettings(QtCore.QSettings.Format.IniFormat, QtCore.QSettings.Scope.UserScope,
                            "motionviewer", "motionviewer")


def _default_params():
    from motionviewer.core.pipeline import Params

    return Params().validate()


def _load_demos():
    """``motionviewer.demos.DEMOS`` as a list, or ``[]`` while that package does not exist."""
    try:
        from motionviewer.demos import DEMOS
    except ImportError:
        return []
    except Exception:  # a broken demo module must not stop the viewer from opening
        log.exception("could not load motionviewer.demos")
        return []
    return list(DEMOS.values()) if isinstance(DEMOS, dict) else list(DEMOS)


def _get(obj, name, default=None):
    if isinstance(obj, dict):
        return obj.get(name, default)
    return getattr(obj, name, default)


class MainWindow(QtWidgets.QMainWindow):
    """The viewer.

    Parameters
    ----------
    settings : QSettings, optional
        Default :func:`make_settings`.
    restore : bool
        Restore geometry and parameters from the settings.

    Signals
    -------
    result_shown(object)
        A new :class:`~motionviewer.core.pipeline.Result` is on screen.
    """

    result_shown = QtCore.Signal(object)

    def __init__(self, settings=None, restore=True, parent=None):
        super().__init__(parent)
        self.setWindowTitle("motionviewer")
        self.settings = make_settings() if settings is None else settings
        self.session = None
        self.prepared = None
        self.result = None
        self.basic_motions = None
        self.specs = {"a": None, "b": None}
        self.motions = {"a": None, "b": None}
        self.params = _default_params()
        #: joint-mapping overrides for every clip opened (``--mapping``), or None
        self.user_mapping = None
        self._pending_params = None
        self._link_cameras = True
        self._closing = False
        self.n_frames_shown = 0
        self._plot_shown_at = 0.0
        self._since_plot = 0
        self.current_demo = None
        self._highlighted = []

        self.grid = ViewportGrid([("a", "A", None), ("b", "B", None),
                                  ("synth", "synthesised", (255, 225, 120))])
        self.views = self.grid.viewports
        for v in self.views.values():
            v.camera_moved.connect(self._on_camera_moved)
        self.plot = AlignmentPlot()
        self.controls = ControlsPanel()
        self.clock = PlaybackClock()
        self.bar = PlaybackBar(self.clock)
        self.inspector = ComponentInspector()
        self.worker = Worker(self)

        self.main_splitter = QtWidgets.QSplitter(QtCore.Qt.Orientation.Vertical)
        self.main_splitter.addWidget(self.grid)
        self.main_splitter.addWidget(self.plot)
        self.main_splitter.setStretchFactor(0, 3)
        self.main_splitter.setStretchFactor(1, 1)
        central = QtWidgets.QWidget()
        lay = QtWidgets.QVBoxLayout(central)
        lay.setContentsMargins(2, 2, 2, 2)
        lay.addWidget(self.main_splitter, 1)
        lay.addWidget(self.bar)
        self.setCentralWidget(central)

        scroll = QtWidgets.QScrollArea()  # the panel is tall: let it scroll rather than set the window's minimum height
        scroll.setWidget(self.controls)
        scroll.setWidgetResizable(True)
        scroll.setFrameShape(QtWidgets.QFrame.Shape.NoFrame)
        self.controls_dock = self._dock("Controls", scroll, QtCore.Qt.DockWidgetArea.RightDockWidgetArea)
        self.inspector_dock = self._dock("Component inspector", self.inspector,
                                         QtCore.Qt.DockWidgetArea.RightDockWidgetArea)
        self.demo_text = QtWidgets.QTextBrowser()
        self.demo_dock = self._dock("Demo", self.demo_text, QtCore.Qt.DockWidgetArea.RightDockWidgetArea)
        self.demo_dock.hide()
        scroll.setMinimumWidth(320)
        # the docks share the right column; the 3D views get the rest of the width
        self.resizeDocks([self.controls_dock], [340], QtCore.Qt.Orientation.Horizontal)
        self.resizeDocks([self.controls_dock, self.inspector_dock], [560, 300], QtCore.Qt.Orientation.Vertical)
        self.statusBar().showMessage("ready")

        self._build_menus()
        self.setAcceptDrops(True)
        self.controls.set_params(self.params)
        self.controls.params_changed.connect(self._on_params_changed)
        self.clock.frame_changed.connect(self._on_frame)
        self.clock.playing_changed.connect(lambda playing: playing or self.show_frame(self.clock.frame))
        self.plot.frame_clicked.connect(self.clock.seek)
        self.inspector.selection_changed.connect(self._on_inspector)
        self.worker.finished.connect(self._on_decomposed)
        self.worker.failed.connect(self._on_decompose_failed)
        self.worker.busy_changed.connect(self._on_busy)
        self._shortcuts()
        self.resize(1500, 950)
        if restore:
            self._restore_settings()

    # -- construction ------------------------------------------------------------------------
    def _dock(self, title, widget, area):
        dock = QtWidgets.QDockWidget(title, self)
        dock.setObjectName(title.replace(" ", "_"))
        dock.setWidget(widget)
        self.addDockWidget(area, dock)
        return dock

    def _build_menus(self):
        mb = self.menuBar()
        file = mb.addMenu("&File")
        self.act_open_a = file.addAction("Open clip &A...", lambda: self.open_dialog("a"))
        self.act_open_a.setShortcut(QtGui.QKeySequence("Ctrl+O"))
        self.act_open_b = file.addAction("Open clip &B...", lambda: self.open_dialog("b"))
        self.act_open_b.setShortcut(QtGui.QKeySequence("Ctrl+Shift+O"))
        file.addAction("Open &named clip (demo:/dataset:)...", self.open_named_dialog)
        self.recent_menu = file.addMenu("Open &recent")
        file.addSeparator()
        shot = file.addMenu("Save &screenshot")
        shot.addAction("Whole window...", lambda: self.screenshot_dialog("window"))
        for name, label in (("a", "Viewport A..."), ("b", "Viewport B..."), ("synth", "Synthesised viewport..."),
                            ("plot", "Alignment plot...")):
            shot.addAction(label, lambda n=name: self.screenshot_dialog(n))
        file.addSeparator()
        self.act_export_motion = file.addAction("&Export synthesised motion (BVH, glTF, npz, CSV)...", self.export_motion_dialog)
        self.act_export_motion.setShortcut(QtGui.QKeySequence("Ctrl+E"))
        self.act_export_video = file.addAction("Export &video (MP4, GIF)...", self.export_video_dialog)
        file.addSeparator()
        file.addAction("&Quit", self.close, QtGui.QKeySequence("Ctrl+Q"))

        view = mb.addMenu("&View")
        self.act_follow = view.addAction("Cameras &follow the walk")
        self.act_follow.setCheckable(True)
        self.act_follow.setChecked(True)
        self.act_follow.toggled.connect(self._on_follow)
        self.act_link = view.addAction("&Link cameras")
        self.act_link.setCheckable(True)
        self.act_link.setChecked(True)
        self.act_link.toggled.connect(self._on_link)
        self.act_trails = view.addAction("Foot &trails")
        self.act_trails.setCheckable(True)
        self.act_trails.setChecked(True)
        self.act_trails.toggled.connect(self._on_trails)
        view.addAction("&Reset cameras", self.reset_cameras)
        view.addSeparator()
        for dock in (self.controls_dock, self.inspector_dock, self.demo_dock):
            view.addAction(dock.toggleViewAction())

        help_ = mb.addMenu("&Help")
        self.demos_menu = help_.addMenu("&Demos")
        self.demos = _load_demos()
        for demo in self.demos:
            title = _get(demo, "title") or _get(demo, "name", "demo")
            act = self.demos_menu.addAction(str(title), lambda d=demo: self.apply_demo(d))
            act.setObjectName(f"demo-{_get(demo, 'name', title)}")
        self.demos_menu.setEnabled(bool(self.demos))
        help_.addAction("&About", self._about)
        self._refresh_recent_menu()

    def _shortcuts(self):
        ctx = QtCore.Qt.ShortcutContext.WindowShortcut
        for key, fn in ((QtCore.Qt.Key.Key_Space, self.clock.toggle),
                        (QtCore.Qt.Key.Key_Right, lambda: self.clock.step(1)),
                        (QtCore.Qt.Key.Key_Left, lambda: self.clock.step(-1)),
                        (QtCore.Qt.Key.Key_Home, lambda: self.clock.seek(0))):
            sc = QtGui.QShortcut(QtGui.QKeySequence(key), self)
            sc.setContext(ctx)
            sc.activated.connect(fn)

    # -- errors ------------------------------------------------------------------------------
    def show_error(self, title: str, text: str) -> None:
        """A modal error dialog (the window stays as it was)."""
        log.warning("%s: %s", title, text)
        self.statusBar().showMessage(f"{title}: {text}", 10000)
        QtWidgets.QMessageBox.critical(self, title, text)

    # -- inputs ------------------------------------------------------------------------------
    def open_pair(self, a, b, params=None, report=True) -> bool:
        """Show clips ``a`` and ``b`` (paths, names or Motions) and synthesise.

        Returns False (after a dialog when ``report``) if either cannot be opened or the pair
        cannot be prepared; the previous clips and parameters are then kept. With
        ``report=False`` the error is raised instead (scripts, ``--screenshot``).
        """
        try:
            p = self.params if params is None else params.validate()

            def load():
                ma, mb = self._open(a), self._open(b)
                return ma, mb, *self._prepare(ma, mb, p)

            ma, mb, session, prepared = self._off_thread("opening the clips...", load)
            self._apply_pair(ma, mb, p, session, prepared)
        except MotionViewerError as exc:
            if not report:
                raise
            self.show_error("Cannot open clips", str(exc))
            return False
        self.specs = {"a": self._spec(a, ma), "b": self._spec(b, mb)}
        for spec in self.specs.values():
            self._add_recent(spec)
        return True

    def open_clip(self, which: str, spec) -> bool:
        """Replace clip ``which`` (``"a"`` or ``"b"``); on failure a dialog, nothing changes."""
        try:
            m = self._off_thread(f"opening clip {which.upper()}...", lambda: self._open(spec))
            pair = dict(self.motions)
            pair[which] = m
            if pair["a"] is None or pair["b"] is None:
                # the other clip is not there yet (the first pair failed to open): show this one
                # as read and wait for the other
                from motionviewer.core.pipeline import canonical_clip

                shown = canonical_clip(m, self.user_mapping)
                self.motions[which] = m
                self.specs[which] = self._spec(spec, m)
                self._add_recent(self.specs[which])
                self.views[which].set_motion(shown, caption=f"{which.upper()}: {m.name}", reset_camera=True)
                self.views[which].render()
                other = "B" if which == "a" else "A"
                self.statusBar().showMessage(f"open clip {other} to synthesise")
                return True
            session, prepared = self._off_thread("preparing the pair...",
                                                 lambda: self._prepare(pair["a"], pair["b"], self.params))
            self._apply_pair(pair["a"], pair["b"], self.params, session, prepared)
        except MotionViewerError as exc:
            self.show_error(f"Cannot open clip {which.upper()}", str(exc))
            return False
        self.specs[which] = self._spec(spec, m)
        self._add_recent(self.specs[which])
        return True

    @staticmethod
    def _spec(spec, motion):
        return motion.source if not isinstance(spec, (str, os.PathLike)) else os.fspath(spec)

    @staticmethod
    def _open(spec):
        from motionviewer.core.motion import Motion

        if isinstance(spec, Motion):
            return spec
        from motionviewer.sources import open_motion

        try:
            return open_motion(spec)
        except MotionViewerError:
            raise
        except _FALLBACK_ERRORS as exc:  # e.g. unreadable bytes: still a reason, not a crash
            raise MotionViewerError(f"{spec}: {exc}") from exc

    def _off_thread(self, label, fn):
        """``fn()`` on a helper thread while the window keeps painting; returns or raises its outcome.

        Reading a 120 fps capture and preparing a pair take 0.2-0.5 s (more under load). The window
        must not freeze meanwhile: it keeps repainting and shows ``label`` with the busy bar, but
        keyboard and mouse input waits until the clip is in, so nothing can change under the load
        (``fn`` must not touch Qt or VTK: it reads files and computes).
        """
        box = {}

        def run():
            try:
                box["value"] = fn()
            except BaseException as exc:  # handed back to the GUI thread below
                box["error"] = exc

        thread = threading.Thread(target=run, name="motionviewer-open", daemon=True)
        thread.start()
        thread.join(0.05)  # most opens are over by now: no flicker of the busy bar
        if thread.is_alive():
            self.controls.set_busy(True, label)
            self.statusBar().showMessage(label)
            app = QtWidgets.QApplication.instance()
            while thread.is_alive():
                app.processEvents(QtCore.QEventLoop.ProcessEventsFlag.ExcludeUserInputEvents, 30)
                thread.join(0.02)
            self._on_busy(self.worker.busy)
        if "error" in box:
            raise box["error"]
        return box["value"]

    def _prepare(self, ma, mb, params):
        """A new session and its prepared pair (no Qt: runs on the helper thread)."""
        from motionviewer.core.pipeline import Session

        try:
            session = Session(ma, mb, user_mapping=self.user_mapping)
            return session, session.prepared(params)
        except _FALLBACK_ERRORS as exc:
            raise MotionViewerError(str(exc)) from exc

    def _apply_pair(self, ma, mb, params, session, prepared):
        """Show a prepared pair (called only once preparing it succeeded: until then nothing changes)."""
        self.worker.cancel()
        self.session, self.prepared, self.params = session, prepared, params
        self.motions = {"a": ma, "b": mb}
        self.result = None
        self.basic_motions = None
        self.inspector.set_decomposition(None)
        self.controls.set_params(params)
        self.views["a"].set_motion(prepared.a, caption=f"A: {ma.name}", reset_camera=True)
        self.views["b"].set_motion(prepared.b, caption=f"B: {mb.name}", reset_camera=True)
        self.plot.set_alignment(prepared.alignment)
        self.clock.set_length(prepared.a.n_frames, prepared.a.fps)
        self.bar.sync()
        self.setWindowTitle(f"motionviewer - {ma.name} / {mb.name}")
        self.request_synthesis()
        self.show_frame(self.clock.frame)

    # -- parameters and synthesis ------------------------------------------------------------
    def set_params(self, params=None, **changes) -> bool:
        """Apply parameters (a Params, or field changes); an impossible value gets a dialog and
        the previous parameters stay."""
        new = (self.params if params is None else params)
        try:
            new = new.replace(**changes).validate() if changes else new.validate()
            if self.session is not None and changes.keys() & {"dtw_joint", "dtw_window"}:
                self.prepared = self.session.prepared(new)
                self.plot.set_alignment(self.prepared.alignment)
        except (MotionViewerError, TypeError) as exc:
            self.show_error("Impossible parameter", str(exc))
            self.controls.set_params(self.params)
            return False
        self.params = new
        self.controls.set_params(new)
        self.request_synthesis()
        return True

    def _on_params_changed(self, changes):
        if changes.get("mode") == "exchange" and self.params.mode != "exchange":
            # as on the command line: an exchange swaps the basic motion (alpha 1) unless told otherwise
            changes = {**changes, "alpha": 1.0}
        self.set_params(**changes)

    def request_synthesis(self) -> None:
        """Synthesise now if the decomposition is cached, else decompose in the worker first.

        The last result stays on screen until the new one arrives.
        """
        if self.session is None:
            return
        params = self.params
        try:
            cached = self.session.has_decomposition(params)
        except MotionViewerError as exc:
            self.show_error("Cannot synthesise", str(exc))
            return
        if cached:
            self.worker.cancel()  # an older k/f still running must not overwrite this
            self._synthesize(params)
            return
        session = self.session
        self._pending_params = params
        self.worker.submit(lambda: session.decompose(params))

    def _synthesize(self, params) -> bool:
        try:
            result = self.session.synthesize(params)
        except (MotionViewerError,) + _FALLBACK_ERRORS as exc:
            self.show_error("Cannot synthesise", str(exc))
            return False
        self._show_result(result)
        return True

    def _show_result(self, result):
        self.result = result
        self.views["synth"].set_motion(result.motion, caption=self._synth_caption(result.params))
        self.controls.set_metrics(result.metrics, result.timings_ms)
        pair = result.basic_motions
        if pair is not self.basic_motions:
            self.basic_motions = pair
            self.inspector.set_matching(result.metrics.get("matching"))
            self.inspector.set_decomposition(pair, result.prepared.joint_names)
        # only the synthesised view changed: pose and render it alone (an alpha change must be
        # on screen within a frame)
        synth = self.views["synth"]
        synth.show_frame(self.clock.frame)
        synth.render()
        self.result_shown.emit(result)

    @staticmethod
    def _synth_caption(p):
        if p.mode == "blend":
            return f"synthesised\nblend alpha={p.alpha:.2f}  k={p.k}  f={p.f:.2f}"
        return f"synthesised\nexchange {p.level + 1}/{p.levels} alpha={p.alpha:.2f}  k={p.k}  f={p.f:.2f}"

    def _on_decomposed(self, generation, _pair):
        params = self._pending_params
        if params is None or self.session is None:
            return
        if params != self.params:  # the user moved on while it ran; the newer request follows
            return
        self._synthesize(params)

    def _on_decompose_failed(self, generation, message):
        self.show_error("Decomposition failed", message)

    def _on_busy(self, busy):
        self.controls.set_busy(busy, "decomposing..." if busy else "")
        self.statusBar().showMessage("decomposing..." if busy else "ready")

    # -- frames ------------------------------------------------------------------------------
    #: during playback the 2D plots' markers move at most this often (seconds), and at most on
    #: one shown frame in PLOT_EVERY; see show_frame
    PLOT_INTERVAL_S = 0.1
    PLOT_EVERY = 3

    def show_frame(self, frame: int, playing: bool = False) -> None:
        """Pose every view at ``frame`` of A's timing and render each once.

        While playing, the DTW plot's and the inspector's frame markers are moved at most every
        :attr:`PLOT_INTERVAL_S` (10 times a second) and on at most one shown frame in
        :attr:`PLOT_EVERY`, not every frame: measured here, repainting the two pyqtgraph
        widgets costs 15-40 ms on the software renderer, as much as the three 3D views
        together. (The frame count matters on a slow machine: with the time limit alone, frames
        slower than 0.1 s would repaint the plots every time and get slower still.) Paused,
        seeking or stepping, they follow every frame.
        """
        import time

        frame = int(frame)
        self.views["a"].show_frame(frame)
        self.views["b"].show_frame(self.plot.matched_frame(frame))
        self.views["synth"].show_frame(frame)
        now = time.perf_counter()
        self._since_plot += 1
        if not playing or (now - self._plot_shown_at >= self.PLOT_INTERVAL_S and self._since_plot >= self.PLOT_EVERY):
            self.plot.set_frame(frame)
            self.inspector.set_frame(frame)
            self._plot_shown_at = now
            self._since_plot = 0
        self.grid.render()  # the three viewports in one pass
        self.n_frames_shown += 1

    def _on_frame(self, frame):
        self.show_frame(frame, playing=self.clock.playing)

    def render_all(self) -> None:
        self.grid.render()

    # -- cameras, trails ---------------------------------------------------------------------
    def _on_camera_moved(self, name):
        if not self._link_cameras:
            return
        offset, up = self.views[name].camera_offset()
        for other, v in self.views.items():
            if other != name:
                v.set_camera_offset(offset, up)
        self.grid.render()

    def _on_link(self, on):
        self._link_cameras = bool(on)
        if on:
            self._on_camera_moved("a")

    def _on_follow(self, on):
        for v in self.views.values():
            v.set_follow(on)
        self.show_frame(self.clock.frame)

    def _on_trails(self, on):
        for v in self.views.values():
            v.set_trails_visible(on)
        self.render_all()

    def reset_cameras(self):
        for v in self.views.values():
            v.reset_camera()
        self.grid.render()

    # -- inspector ---------------------------------------------------------------------------
    def _on_inspector(self):
        sel = self.inspector.selection()
        for name in ("a", "b"):
            v = self.views[name]
            if v.stage is None:
                continue
            if sel is not None and sel[0] == name:
                bm = self.inspector.basic_motions()
                v.stage.set_joint_colors(joint_values(bm, self.inspector.joint_names, sel[1], sel[2],
                                                      v.motion.joint_names))
            else:
                v.stage.reset_colors()
        self.render_all()

    # -- demos -------------------------------------------------------------------------------
    def apply_demo(self, demo) -> bool:
        """Open a guided demo (:mod:`motionviewer.demos`): its clips and parameters, its paragraph
        with the numbers measured live on those clips, and what it asks to look at highlighted.

        Accepts a :class:`motionviewer.demos.Demo` or a parameter preset of
        :mod:`motionviewer.core.gait` (``a``, ``b``, ``params_dict()``, ``description``).
        """
        from motionviewer.core.pipeline import Params

        try:
            if hasattr(demo, "make_params"):
                params = demo.make_params()
            elif hasattr(demo, "params_dict"):
                params = Params(**demo.params_dict()).validate()
            else:
                raw = _get(demo, "params") or {}
                params = raw.validate() if isinstance(raw, Params) else Params(**dict(raw)).validate()
        except (MotionViewerError, TypeError) as exc:
            self.show_error("Cannot apply demo", str(exc))
            return False
        a, b = _get(demo, "a"), _get(demo, "b")
        if a and b and (a, b) != (self.specs["a"], self.specs["b"]):
            if not self.open_pair(a, b, params):
                return False
        elif not self.set_params(params):
            return False
        title = _get(demo, "title") or _get(demo, "name", "")
        text = _get(demo, "text") or _get(demo, "description") or ""
        if hasattr(demo, "make_params"):
            QtWidgets.QApplication.setOverrideCursor(QtCore.Qt.CursorShape.WaitCursor)
            try:
                from motionviewer.demos import explain

                _, text, _ = explain(demo.name, session=self.session)
            except (MotionViewerError, KeyError, IndexError, ValueError) as exc:
                log.warning("demo %s: could not measure its numbers: %s", demo.name, exc)
            finally:
                QtWidgets.QApplication.restoreOverrideCursor()
        highlight = _get(demo, "highlight")
        html = f"<h3>{title}</h3><p>{text}</p>"
        if highlight:
            try:
                from motionviewer.demos import HIGHLIGHTS

                where = HIGHLIGHTS.get(highlight, highlight)
            except ImportError:
                where = highlight
            html += f"<p><b>Look at:</b> {where}</p>"
        self.demo_text.setHtml(html)
        self.demo_dock.show()
        self.demo_dock.raise_()
        self.highlight(highlight, _get(demo, "options") or {})
        self.current_demo = demo
        return True

    #: colour of a highlighted widget (Help > Demos)
    HIGHLIGHT_STYLE = "background-color: #fff1a8;"

    def highlight(self, key, options=None) -> list:
        """Point at the widgets a demo names (a key of ``motionviewer.demos.HIGHLIGHTS``).

        Returns the highlighted widgets (earlier highlights are cleared first).
        """
        for w in self._highlighted:
            w.setStyleSheet("")
        options = options or {}
        c = self.controls
        widgets = {
            "alignment": [self.plot],
            "component": [self.inspector],
            "sparsity": [c.f, c.metric_labels["rmse_mm"], c.metric_labels["ratio_to_svd_bound"]],
            "alpha": [c.alpha],
            "level": [c.mode, c.levels, c.level],
            "bones": [c.metric_labels[k] for k in ("bone_error_before_mm", "bone_error_after_mm", "foot_skate_mm")],
        }.get(key, [])
        for w in widgets:
            w.setStyleSheet(self.HIGHLIGHT_STYLE if w is not self.plot else "border: 3px solid #fff1a8;")
        if key == "component":
            self.inspector_dock.show()
            self.inspector_dock.raise_()
            self.inspector.select("a", options.get("component"))
            self.inspector.enabled.setChecked(True)
        self._highlighted = widgets
        return widgets

    def _about(self):
        QtWidgets.QMessageBox.about(
            self, "About motionviewer",
            "motionviewer: motion style extraction by sparse coding decomposition "
            "(Nguyen, Le, Yu, SIGGRAPH Asia 2017).\n\nSpace: play/pause; arrows: step; "
            "drag .bvh/.amc files onto the window to open them.")

    # -- dialogs -----------------------------------------------------------------------------
    def open_dialog(self, which: str) -> None:
        start = self.settings.value("last_dir", "", type=str) or os.getcwd()
        path, _ = QtWidgets.QFileDialog.getOpenFileName(
            self, f"Open clip {which.upper()}", start, "Motion files (" + " ".join("*" + s for s in MOTION_SUFFIXES if s != ".asf") + ");;All files (*)")
        if path:
            self.settings.setValue("last_dir", os.path.dirname(path))
            self.open_clip(which, path)

    def open_named_dialog(self) -> None:
        names = self._known_names()
        text, ok = QtWidgets.QInputDialog.getItem(
            self, "Open named clip", "demo:<style> or <dataset>:<clip> (for A; B is asked next):",
            names, 0, True)
        if not ok or not text.strip():
            return
        text_b, ok = QtWidgets.QInputDialog.getItem(self, "Open named clip", "clip B:", names, 0, True)
        if not ok or not text_b.strip():
            self.open_clip("a", text.strip())
            return
        self.open_pair(text.strip(), text_b.strip())

    @staticmethod
    def _known_names():
        names = []
        try:
            from motionviewer.core import gait

            styles = getattr(gait, "STYLES", None) or getattr(gait, "DEMO_STYLES", None) or ()
            names += [f"demo:{s}" for s in styles]
        except ImportError:
            pass
        try:
            from motionviewer import datasets

            for ds in getattr(datasets, "DATASETS", {}).values():
                names += [f"{ds.name}:{clip}" for clip in ds.clips]
        except Exception:  # the dataset registry only fills this list; never fail the dialog over it
            log.debug("no dataset names", exc_info=True)
        return names or ["demo:neutral", "demo:limp-left"]

    def screenshot_dialog(self, what="window") -> None:
        start = os.path.join(self.settings.value("last_dir", "", type=str) or os.getcwd(), f"motionviewer-{what}.png")
        path, _ = QtWidgets.QFileDialog.getSaveFileName(self, "Save screenshot", start, "PNG image (*.png)")
        if path:
            if not path.lower().endswith(".png"):
                path += ".png"
            try:
                self.save_screenshot(path, what)
            except (MotionViewerError, OSError) as exc:
                self.show_error("Cannot save screenshot", str(exc))
            else:
                self.statusBar().showMessage(f"saved {path}", 5000)

    # -- exports -----------------------------------------------------------------------------
    def _save_path(self, title, default_name, filters):
        start = os.path.join(self.settings.value("last_dir", "", type=str) or os.getcwd(), default_name)
        path, chosen = QtWidgets.QFileDialog.getSaveFileName(self, title, start, filters)
        return path, chosen

    def _result_or_error(self, what):
        if self.result is None:
            self.show_error(f"Cannot export {what}", "there is no synthesised motion yet (open two clips first)")
        return self.result

    def export_motion_dialog(self) -> None:
        if self._result_or_error("the motion") is None:
            return
        path, chosen = self._save_path("Export synthesised motion", "synthesised.bvh",
                                       "BVH (*.bvh);;glTF binary (*.glb);;NumPy positions (*.npz);;CSV positions (*.csv)")
        if not path:
            return
        if not os.path.splitext(path)[1]:
            path += "." + ("npz" if "npz" in chosen else "csv" if "csv" in chosen else "glb" if "glb" in chosen else "bvh")
        try:
            self.export_motion(path)
        except (MotionViewerError, OSError) as exc:
            self.show_error("Cannot export the motion", str(exc))
        else:
            self.statusBar().showMessage(f"saved {path} (+ {os.path.basename(path)}.json)", 5000)

    def export_motion(self, path) -> str:
        """Write the current synthesised motion (.bvh, .npz or .csv) and its JSON sidecar, atomically.

        The sidecar holds every parameter and metric and both inputs, so
        ``motionviewer synth --params <path>.json`` reproduces the file.
        """
        from motionviewer.core.io.export import result_record, save_motion

        if self.result is None:
            raise MotionViewerError("there is no synthesised motion yet")
        rec = result_record(self.result, {"a": self.specs.get("a"), "b": self.specs.get("b")})
        return save_motion(self.result.motion, path, sidecar=rec)

    def export_video_dialog(self) -> None:
        if self._result_or_error("a video") is None:
            return
        path, chosen = self._save_path("Export video", "motionviewer.mp4", "MP4 video (*.mp4);;GIF animation (*.gif)")
        if not path:
            return
        if not os.path.splitext(path)[1]:
            path += ".gif" if "gif" in chosen else ".mp4"
        self.export_video(path)

    def export_video(self, path, size=(1200, 450), fps=None, frames=None) -> bool:
        """Render A, B and the result side by side into ``path`` (.mp4/.gif) with a cancellable
        progress dialog. Returns True when written; False when cancelled or failed (a dialog says
        why). Nothing partial is ever left: the writer is atomic.

        Rendering runs on the GUI thread (VTK off-screen rendering next to the live viewports is
        not safe from a worker thread); the progress callback keeps the window responsive.
        """
        from motionviewer.export.video import ExportCancelled, synthesis_video

        if self.result is None:
            self.show_error("Cannot export a video", "there is no synthesised motion yet")
            return False
        self.clock.pause()
        dialog = QtWidgets.QProgressDialog("Rendering video...", "Cancel", 0, 100, self)
        dialog.setWindowTitle("Export video")
        dialog.setWindowModality(QtCore.Qt.WindowModality.WindowModal)
        dialog.setMinimumDuration(0)
        self.export_dialog = dialog  # tests reach it here

        def progress(done, total):
            dialog.setMaximum(max(total, 1))
            dialog.setValue(done)
            QtWidgets.QApplication.processEvents()
            return not dialog.wasCanceled()

        try:
            info = synthesis_video(path, self.result, size=size, fps=fps, frames=frames, progress=progress)
        except ExportCancelled:
            self.statusBar().showMessage("video export cancelled; nothing written", 5000)
            return False
        except (MotionViewerError, OSError) as exc:
            self.show_error("Cannot export the video", str(exc))
            return False
        finally:
            dialog.reset()
            dialog.close()
            self.render_all()
        self.statusBar().showMessage(f"saved {path} ({info['n_frames']} frames)", 5000)
        return True

    def save_screenshot(self, path, what="window") -> np.ndarray:
        """Write a PNG (atomically) of the whole window or one viewport; returns the RGB image.

        Parameters
        ----------
        path : str or path-like
        what : {"window", "a", "b", "synth", "plot"}

        Returns
        -------
        ndarray of uint8, shape (height, width, 3)
        """
        from motionviewer.render import write_png

        if what not in ("window", "plot") + VIEW_NAMES:
            raise ParameterError(f"viewport must be one of window, a, b, synth, plot; got {what!r}")
        folder = os.path.dirname(os.path.abspath(os.fspath(path)))
        if not os.path.isdir(folder):
            raise MotionViewerError(f"folder does not exist: {folder}")
        if what in VIEW_NAMES:
            img = self.views[what].screenshot()
        else:
            self.render_all()
            QtWidgets.QApplication.processEvents()
            widget = self if what == "window" else self.plot
            img = qimage_to_rgb(widget.grab().toImage())
        write_png(path, img)
        return img

    # -- drag and drop -----------------------------------------------------------------------
    @staticmethod
    def _dropped_paths(mime):
        if not mime.hasUrls():
            return []
        return [u.toLocalFile() for u in mime.urls()
                if u.isLocalFile() and u.toLocalFile().lower().endswith(MOTION_SUFFIXES)]

    def dragEnterEvent(self, event):  # noqa: N802 - Qt API
        if self._dropped_paths(event.mimeData()):
            event.acceptProposedAction()
        else:
            event.ignore()

    def dropEvent(self, event):  # noqa: N802 - Qt API
        paths = self._dropped_paths(event.mimeData())
        if not paths:
            event.ignore()
            return
        event.acceptProposedAction()
        if len(paths) >= 2:
            self.open_pair(paths[0], paths[1])
            return
        pos = event.position().toPoint() if hasattr(event, "position") else event.pos()
        self.open_clip(self.view_at(self.mapTo(self, pos)), paths[0])

    def viewport_rect(self, name) -> QtCore.QRect:
        """Rectangle of viewport ``name`` in window coordinates."""
        r = self.views[name].rect()
        return r.translated(self.grid.mapTo(self, QtCore.QPoint(0, 0)))

    def view_at(self, pos) -> str:
        """``"b"`` when ``pos`` (window coordinates) is over viewport B, else ``"a"``."""
        return "b" if self.viewport_rect("b").contains(pos) else "a"

    # -- recent files and settings -----------------------------------------------------------
    def recent(self) -> list:
        raw = self.settings.value("recent", "[]", type=str)
        try:
            items = json.loads(raw)
        except ValueError:
            items = []
        return [str(x) for x in items if isinstance(x, str)][:MAX_RECENT]

    def _add_recent(self, spec):
        if not spec:
            return
        items = [spec] + [s for s in self.recent() if s != spec]
        self.settings.setValue("recent", json.dumps(items[:MAX_RECENT]))
        self._refresh_recent_menu()

    def _refresh_recent_menu(self):
        # QMenu.clear() deletes the actions but not the sub-menus they point to: delete those too
        for sub in self.recent_menu.findChildren(QtWidgets.QMenu):
            sub.deleteLater()
        self.recent_menu.clear()
        last = self.settings.value("last_pair", "", type=str)
        if last:
            try:
                a, b = json.loads(last)
                self.recent_menu.addAction(f"Last pair: {a} / {b}", lambda: self.open_pair(a, b))
                self.recent_menu.addSeparator()
            except (ValueError, TypeError):
                pass
        for spec in self.recent():
            sub = self.recent_menu.addMenu(spec)
            sub.addAction("as clip A", lambda s=spec: self.open_clip("a", s))
            sub.addAction("as clip B", lambda s=spec: self.open_clip("b", s))
        self.recent_menu.setEnabled(bool(self.recent_menu.actions()))

    def save_settings(self) -> None:
        s = self.settings
        s.setValue("geometry", self.saveGeometry())
        s.setValue("state", self.saveState())
        s.setValue("main_splitter", self.main_splitter.saveState())
        s.setValue("params", json.dumps(dataclasses.asdict(self.params)))
        if self.specs["a"] and self.specs["b"]:
            s.setValue("last_pair", json.dumps([self.specs["a"], self.specs["b"]]))
        s.setValue("follow", self.act_follow.isChecked())
        s.setValue("link", self.act_link.isChecked())
        s.setValue("trails", self.act_trails.isChecked())
        s.sync()

    def saved_params(self):
        """The parameters stored in the settings, or None (unreadable ones are ignored)."""
        from motionviewer.core.pipeline import Params

        raw = self.settings.value("params", "", type=str)
        if not raw:
            return None
        try:
            fields = {f.name for f in dataclasses.fields(Params)}
            data = {k: v for k, v in json.loads(raw).items() if k in fields}
            return Params(**data).validate()
        except (ValueError, TypeError, MotionViewerError) as exc:
            log.warning("ignoring saved parameters: %s", exc)
            return None

    def _restore_settings(self):
        s = self.settings
        geo = s.value("geometry")
        if geo is not None:
            self.restoreGeometry(geo)
        state = s.value("state")
        if state is not None:
            self.restoreState(state)
        v = s.value("main_splitter")
        if v is not None:
            self.main_splitter.restoreState(v)
        for key, act in (("follow", self.act_follow), ("link", self.act_link), ("trails", self.act_trails)):
            act.setChecked(s.value(key, True, type=bool))
        p = self.saved_params()
        if p is not None:
            self.params = p
            self.controls.set_params(p)

    # -- teardown ----------------------------------------------------------------------------
    def closeEvent(self, event):  # noqa: N802 - Qt API
        if not self._closing:
            self._closing = True
            self.clock.pause()
            self.save_settings()
            self.worker.wait(10000)
            self.grid.close_plotter()
        super().closeEvent(event)


def qimage_to_rgb(image) -> np.ndarray:
    """A QImage as an (height, width, 3) uint8 array."""
    img = image.convertToFormat(QtGui.QImage.Format.Format_RGB888)
    w, h, bpl = img.width(), img.height(), img.bytesPerLine()
    buf = np.frombuffer(img.constBits(), dtype=np.uint8, count=bpl * h).reshape(h, bpl)
    return buf[:, : 3 * w].reshape(h, w, 3).copy()
