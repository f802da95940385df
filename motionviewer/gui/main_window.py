"""The main window: three skeleton viewports, the DTW plot, controls, playback and inspector.

The window is wiring. Its state and rules (the clips, the parameters, the Session, the result,
which stages re-run, the camera policy, what a demo resets) are the Qt-free
:class:`motionviewer.viewer.ViewerModel`; the window subscribes to the model's events and turns
them into widget updates, and turns the widgets' signals into calls on the model. Exports live
in :mod:`motionviewer.gui.exports`, the demo panel in :mod:`motionviewer.gui.demo_panel`.

What each view shows, on one clock in A's timing (the synthesised clip follows A's timing):
A's frame ``i``; B's own frame matched to ``i`` by the DTW path (B keeps its own poses, not a
resampled copy); the result's frame ``i``. What is kept between sessions: gui/settings.py.
"""

from __future__ import annotations

import logging
import time
from typing import Any

from qtpy import QtCore, QtGui, QtWidgets

from motionviewer import viewer as vm
from motionviewer.core.errors import MotionViewerError
from motionviewer.core.motion import Motion
from motionviewer.demos import DEMOS
from motionviewer.gui import menus, settings, window_layout
from motionviewer.gui.alignment_plot import AlignmentPlot
from motionviewer.gui.controls import ControlsPanel, StatusNote
from motionviewer.gui.demo_panel import DemoPanel, highlight_targets
from motionviewer.gui.exports import Exports, qimage_to_rgb
from motionviewer.gui.inspector import ComponentInspector, colour_skeletons
from motionviewer.gui.layers import LayerList, apply_options, draw_layers, energy_legend
from motionviewer.gui.playback import PlaybackBar, PlaybackClock, drop_note
from motionviewer.gui.settings import MOTION_SUFFIXES, make_settings
from motionviewer.gui.skeleton_view import ViewportGrid
from motionviewer.gui.style_meter import StyleMeter
from motionviewer.gui.style_panel import install_style_panel
from motionviewer.gui.workers import Worker, run_off_thread
from motionviewer.params import Params, solver_used
from motionviewer.sources import open_motion

__all__ = ["MainWindow", "make_settings", "VIEW_NAMES", "MOTION_SUFFIXES", "qimage_to_rgb"]

log = logging.getLogger(__name__)

VIEW_NAMES = vm.VIEW_NAMES


def _read(spec) -> Motion:
    """A clip from a path, a name or a Motion (no Qt: runs on the helper thread)."""
    if isinstance(spec, Motion):
        return spec
    try:
        return open_motion(spec)
    except MotionViewerError:
        raise
    except vm.FALLBACK_ERRORS as exc:  # e.g. unreadable bytes: still a reason, not a crash
        raise MotionViewerError(f"{spec}: {exc}") from exc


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

    # made by motionviewer.gui.window_layout.build (for the type checker)
    demo_dock: QtWidgets.QDockWidget
    controls_dock: QtWidgets.QDockWidget
    metrics_dock: QtWidgets.QDockWidget
    inspector_dock: QtWidgets.QDockWidget
    style_dock: QtWidgets.QDockWidget
    layers_dock: QtWidgets.QDockWidget
    main_splitter: QtWidgets.QSplitter
    bottom_splitter: QtWidgets.QSplitter

    #: during playback the 2D plots' markers move at most this often (seconds), and at most on
    #: one shown frame in PLOT_EVERY; see show_frame
    PLOT_INTERVAL_S = 0.1
    PLOT_EVERY = 3

    def __init__(self, settings: QtCore.QSettings | None = None, restore: bool = True, parent: QtWidgets.QWidget | None = None,
                 defer_plots: bool = False) -> None:
        super().__init__(parent)
        self.defer_plots = defer_plots  # the start-up's: pyqtgraph's plots built after the viewports
        self.setWindowTitle("motionviewer")
        self.settings = make_settings() if settings is None else settings
        self._closing = False
        self.n_frames_shown = 0
        self._plot_shown_at = 0.0
        self._since_plot = 0
        self.worker = Worker(self)
        self.model = vm.ViewerModel(submit=lambda job, params: self.worker.submit(job), cancel=self.worker.cancel)
        self.demos = list(DEMOS)
        self._build_widgets()
        menus.build(self)
        menus.shortcuts(self)
        self._connect()
        self.style_panel = install_style_panel(self)  # its dock, worker and subscriptions (gui/style_panel.py)
        self.controls.set_params(self.model.params)
        self.resize(1500, 950)
        if restore:
            self._restore_settings()

    # -- construction ------------------------------------------------------------------------
    def _build_widgets(self):
        self.grid = ViewportGrid([("a", "A", None), ("b", "B", None), ("synth", "synthesised", (255, 225, 120))])
        self.views = self.grid.viewports
        self.plot = AlignmentPlot(defer=self.defer_plots)
        self.controls = ControlsPanel()
        self.layer_list = LayerList()
        self.clock = PlaybackClock()
        self.bar = PlaybackBar(self.clock)
        self.inspector = ComponentInspector(defer=self.defer_plots)
        self.exports = Exports(self)
        self.demo_text = DemoPanel(lambda key: highlight_targets(self, key))
        self.style_meter = StyleMeter()
        window_layout.build(self)  # the views over the plot and the demo, the right column's docks
        self.statusBar().showMessage("ready")
        self.status_note = StatusNote(self.statusBar())  # lasting notes, right of the passing messages
        self.setAcceptDrops(True)

    def fit_right_column(self) -> None:
        """The controls' dock as tall as its rows, the tabs the rest (:mod:`motionviewer.gui.window_layout`)."""
        window_layout.fit_right_column(self)

    def resizeEvent(self, event: QtGui.QResizeEvent) -> None:  # noqa: N802 - Qt API
        super().resizeEvent(event)
        QtCore.QTimer.singleShot(0, self.fit_right_column)
        if self.demo_dock.isVisible():
            QtCore.QTimer.singleShot(0, lambda: window_layout.fit_demo(self))

    def _connect(self):
        m = self.model
        m.subscribe(self._on_pair, vm.PairOpened)
        m.subscribe(lambda e: self.controls.set_params(e.params), vm.ParamsChanged)
        m.subscribe(lambda e: self._show_alignment(e.prepared), vm.AlignmentChanged)
        m.subscribe(self._on_result, vm.ResultReady)
        m.subscribe(self._on_cameras_reset, vm.CamerasReset)
        m.subscribe(lambda e: self.grid.camera_preset(e.kind, e.views), vm.CameraPreset)
        m.subscribe(self._on_options, vm.OptionsChanged)
        m.subscribe(lambda e: self._sync_inspector_widget(), vm.InspectorChanged)
        m.subscribe(self._on_demo, vm.DemoApplied)
        m.subscribe(lambda e: menus.history_changed(self, e), vm.HistoryChanged)
        m.subscribe(lambda e: self.show_error(e.title, e.text), vm.Failed)
        self.controls.params_changed.connect(lambda changes: m.update(edit=self.controls.edit, **changes))
        self.layer_list.layer_changed.connect(lambda name, changes: m.set_layer(name, **changes))
        self.layer_list.layer_reset.connect(m.reset_layer)
        for v in self.views.values():
            v.camera_moved.connect(self._on_camera_moved)
        self.clock.frame_changed.connect(lambda f: self.show_frame(f, playing=self.clock.playing))
        self.clock.playing_changed.connect(lambda playing: None if playing else self.show_frame(self.clock.frame))
        self.plot.frame_clicked.connect(self.clock.seek)
        self.clock.fps_measured.connect(lambda _: self._note_dropped())
        self.inspector.selection_changed.connect(self._on_inspector_widget)
        self.worker.finished.connect(lambda generation, _pair: m.decomposed())
        self.worker.failed.connect(lambda generation, message: m.decomposition_failed(message))
        self.worker.busy_changed.connect(self._on_busy)

    # -- the model's state, as the window's attributes (scripts and tests read these) --------
    result = property(lambda self: self.model.result)
    params = property(lambda self: self.model.params)
    prepared = property(lambda self: self.model.prepared)
    session = property(lambda self: self.model.session)
    motions = property(lambda self: self.model.motions)
    specs = property(lambda self: self.model.specs)

    @property
    def user_mapping(self) -> dict | None:
        """Joint-mapping overrides for every clip opened (``--mapping``), or None."""
        return self.model.user_mapping

    @user_mapping.setter
    def user_mapping(self, mapping: dict | None) -> None:
        self.model.user_mapping = mapping

    # -- errors ------------------------------------------------------------------------------
    def show_error(self, title: str, text: str) -> None:
        """A modal error dialog (the window stays as it was)."""
        self.statusBar().showMessage(f"{title}: {text}", 10000)
        QtWidgets.QMessageBox.critical(self, title, text)

    # -- inputs ------------------------------------------------------------------------------
    def _off_thread(self, label, fn):
        """``fn()`` on a helper thread while the window keeps painting (see :func:`run_off_thread`)."""
        def waiting():
            self.controls.set_busy(True, label)
            self.statusBar().showMessage(label)

        try:
            return run_off_thread(fn, waiting)
        finally:
            self._on_busy(self.worker.busy)

    def open_pair(self, a: Any, b: Any, params: Params | None = None, report: bool = True) -> bool:
        """Show clips ``a`` and ``b`` (paths, names or Motions) and synthesise.

        Returns False (after a dialog when ``report``) if either cannot be opened or the pair
        cannot be prepared; the previous clips and parameters are then kept. With
        ``report=False`` the error is raised instead (scripts, ``--screenshot``).
        """
        m = self.model
        try:
            p = (m.params if params is None else params).validate()

            def load():
                ma, mb = _read(a), _read(b)
                return (ma, mb) + vm.prepare_pair(ma, mb, p, m.user_mapping)

            ma, mb, session, prepared = self._off_thread("opening the clips...", load)
        except MotionViewerError as exc:
            if not report:
                raise
            self.show_error("Cannot open clips", str(exc))
            return False
        m.set_pair(ma, mb, session, prepared, p, {"a": vm._spec(a, ma), "b": vm._spec(b, mb)})
        for spec in m.specs.values():
            self._add_recent(spec)
        return True

    def open_clip(self, which: str, spec: Any) -> bool:
        """Replace clip ``which`` (``"a"`` or ``"b"``); on failure a dialog, nothing changes."""
        m = self.model
        try:
            motion = self._off_thread(f"opening clip {which.upper()}...", lambda: _read(spec))
            pair = dict(m.motions, **{which: motion})
            if pair["a"] is None or pair["b"] is None:
                # the other clip is not there yet (the first pair failed to open): show this one
                # as read and wait for the other
                from motionviewer.core.pipeline import canonical_clip

                m.motions[which] = motion
                m.specs[which] = vm._spec(spec, motion)
                self._add_recent(m.specs[which])
                shown = canonical_clip(motion, m.user_mapping)
                self.views[which].set_motion(shown, caption=f"{which.upper()}: {motion.name}", reset_camera=True)
                self.views[which].render()
                self.statusBar().showMessage(f"open clip {'B' if which == 'a' else 'A'} to synthesise")
                return True
            session, prepared = self._off_thread("preparing the pair...", lambda: vm.prepare_pair(
                pair["a"], pair["b"], m.params, m.user_mapping))
        except MotionViewerError as exc:
            self.show_error(f"Cannot open clip {which.upper()}", str(exc))
            return False
        specs = dict(m.specs, **{which: vm._spec(spec, motion)})
        m.set_pair(pair["a"], pair["b"], session, prepared, m.params, specs)
        self._add_recent(specs[which])
        return True

    # -- parameters --------------------------------------------------------------------------
    def set_params(self, params: Params | None = None, **changes: Any) -> bool:
        """Apply parameters (a Params, or field changes); an impossible value gets a dialog and
        the previous parameters stay."""
        return self.model.update(params, **changes)

    def open_named_dialog(self) -> None:
        menus.open_named_dialog(self)

    # -- the model's events ------------------------------------------------------------------
    def _on_pair(self, e: vm.PairOpened):
        self.inspector.set_decomposition(None)
        for name, motion, title in (("a", e.prepared.a, e.names[0]), ("b", e.prepared.b, e.names[1])):
            self.views[name].set_motion(motion, caption=f"{name.upper()}: {title}\n{motion.n_frames} frames",
                                        reset_camera=True)
        self._show_alignment(e.prepared)
        self.clock.set_length(e.prepared.a.n_frames, e.prepared.a.fps)
        self.bar.sync()
        self.setWindowTitle(f"motionviewer - {e.names[0]} / {e.names[1]}")
        self.show_frame(self.clock.frame)

    def _show_alignment(self, prepared):
        p = self.model.params
        # neither the pose's principal axes nor standardised heights read: draw a height in metres
        joint = "l_ankle" if p.dtw_feature == "feet-z" else p.dtw_joint
        shown = prepared.joint_heights(joint) if p.dtw_feature in ("pose", "feet-z") and joint in prepared.joint_names else None
        self.plot.set_alignment(prepared.alignment, feature=p.dtw_feature, joint=p.dtw_joint, shown=shown,
                                fps=prepared.a.fps)

    def _on_result(self, e: vm.ResultReady):
        r = e.result
        synth = self.views["synth"]
        synth.set_motion(r.motion, caption=e.caption, reset_camera=e.reset_camera)
        draw_layers(self)  # ghosts, layers and the distance colouring (its colour bar) for this result
        if e.reset_camera and self.model.options.link:
            self._follow_camera("a")
        self.controls.set_metrics(r.metrics, r.timings_ms, solver_used(r.params))
        self.status_note.show_notes(r.params)
        sc = r.metrics.get("style_components")  # the style's own basic motions, where it has them
        shares = [lv["energy_share"] for lv in sc["levels"]] if sc else r.metrics.get("energy_share")
        self.style_meter.set_style(r.metrics.get("style"), shares,
                                   (r.metrics.get("distance_to_a_mm"), r.metrics.get("distance_to_b_mm")),
                                   "the style's basic motions" if sc else "A's basic motions")
        if e.new_decomposition:
            self.inspector.set_matching(r.metrics.get("matching"))
            self.inspector.set_decomposition(r.basic_motions, r.prepared.joint_names, self.model.style_basic_motions())
            self._sync_inspector_widget()
        colour_skeletons(self.inspector, self.views)  # draw_layers gave the skeletons their layer's colours
        # only the synthesised view changed: pose and render it alone (an alpha change must be
        # on screen within a frame)
        synth.show_frame(self.clock.frame)
        synth.render()
        self.result_shown.emit(r)

    def _on_busy(self, busy):
        self.controls.set_busy(busy, "decomposing..." if busy else "")
        self.statusBar().showMessage("decomposing..." if busy else "ready")

    def _on_cameras_reset(self, e: vm.CamerasReset):
        for name in e.views:
            self.views[name].reset_camera()
        self.grid.render()

    def _on_options(self, e: vm.OptionsChanged):
        apply_options(self, e.options)  # menus' checks, cameras, trails, layers (gui/layers.py)
        colour_skeletons(self.inspector, self.views)  # a layer's new look must not drop the energy colours
        energy_legend(self)
        if e.options.link:
            self._follow_camera("a")
        self.show_frame(self.clock.frame)

    def _on_demo(self, e: vm.DemoApplied):
        # the paragraph first, then what it names: every highlighted widget brought into view
        # (raising the inspector for a scene that lights joints hid the metrics a text talks about)
        self.demo_dock.show()
        self.demo_text.show_scene(e.scene)
        window_layout.fit_demo(self)

    # -- frames ------------------------------------------------------------------------------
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
        frame = int(frame)
        self.views["a"].show_frame(frame)
        self.views["b"].show_frame(self.model.matched_frame(frame))
        self.views["synth"].show_frame(frame)
        now = time.perf_counter()
        self._since_plot += 1
        if not playing or (now - self._plot_shown_at >= self.PLOT_INTERVAL_S and self._since_plot >= self.PLOT_EVERY):
            self.plot.set_frame(frame)
            self.inspector.set_frame(self.model.inspector_frame(frame))
            self._plot_shown_at = now
            self._since_plot = 0
        self.grid.render()  # the three viewports in one pass
        self.n_frames_shown += 1

    def drop_note(self) -> str:
        """What the status bar says while playback drops frames (:func:`motionviewer.gui.playback.drop_note`)."""
        return drop_note(self.clock)

    def _note_dropped(self):
        note = self.drop_note()
        if note:
            self.statusBar().showMessage(note, 2000)

    def render_all(self) -> None:
        self.grid.render()

    # -- cameras -----------------------------------------------------------------------------
    def _follow_camera(self, name):
        offset, up = self.views[name].camera_offset()
        for other in self.model.camera_followers(name):
            self.views[other].set_camera_offset(offset, up)

    def _on_camera_moved(self, name):
        if self.model.camera_followers(name):
            self._follow_camera(name)
            self.grid.render()

    # -- inspector (the model holds its state; gui/inspector.py draws it) ---------------------
    def _on_inspector_widget(self):
        """The user changed the inspector: tell the model, then colour the skeletons."""
        self.model.set_inspector(**self.inspector.state())
        self._colour_skeletons()

    def _sync_inspector_widget(self):
        self.inspector.show_state(self.model.inspector, self.model.weight_frames())
        self._colour_skeletons()

    def _colour_skeletons(self):
        self.inspector.set_frame_axis(self.model.weight_frames())
        self.inspector.set_frame(self.model.inspector_frame(self.clock.frame))
        colour_skeletons(self.inspector, self.views)
        energy_legend(self)
        self.render_all()

    # -- demos -------------------------------------------------------------------------------
    def apply_demo(self, demo: Any) -> bool:
        """Open a guided demo (:mod:`motionviewer.demos`) or a preset: its clips and parameters,
        everything else at its default, its paragraph with the numbers measured live on those
        clips, and what it asks to look at highlighted."""
        try:
            scene = vm.scene_of(demo)
        except MotionViewerError as exc:
            self.show_error("Cannot apply demo", str(exc))
            return False
        if self.model.needs_pair(scene) and not self.open_pair(scene.a, scene.b, scene.params):
            return False
        QtWidgets.QApplication.setOverrideCursor(QtCore.Qt.CursorShape.WaitCursor)
        try:
            return self.model.apply_scene(scene)
        finally:
            QtWidgets.QApplication.restoreOverrideCursor()

    # -- exports (File menu; gui/exports.py) -------------------------------------------------
    save_screenshot = property(lambda self: self.exports.save_screenshot)
    screenshot_dialog = property(lambda self: self.exports.screenshot_dialog)
    export_motion = property(lambda self: self.exports.export_motion)
    export_video = property(lambda self: self.exports.export_video)

    # -- drag and drop, recent files, settings (gui/settings.py) ---------------------------
    def dragEnterEvent(self, event: QtGui.QDragEnterEvent) -> None:  # noqa: N802 - Qt API
        settings.drag_enter(self, event)

    def dropEvent(self, event: QtGui.QDropEvent) -> None:  # noqa: N802 - Qt API
        settings.drop(self, event)

    def viewport_rect(self, name: str) -> QtCore.QRect:
        """Rectangle of viewport ``name`` in window coordinates."""
        return self.views[name].rect().translated(self.grid.mapTo(self, QtCore.QPoint(0, 0)))

    def view_at(self, pos: QtCore.QPoint) -> str:
        """``"b"`` when ``pos`` (window coordinates) is over viewport B, else ``"a"``."""
        return "b" if self.viewport_rect("b").contains(pos) else "a"

    def recent(self) -> list:
        return settings.recent(self.settings)

    def _add_recent(self, spec):
        settings.add_recent(self, spec)

    def save_settings(self) -> None:
        settings.save(self)

    def saved_params(self) -> Params | None:
        """The parameters stored in the settings, or None (unreadable ones are ignored)."""
        return settings.saved_params(self.settings)

    def _restore_settings(self):
        settings.restore(self)

    # -- teardown ----------------------------------------------------------------------------
    def closeEvent(self, event: QtGui.QCloseEvent) -> None:  # noqa: N802 - Qt API
        if not self._closing:
            self._closing = True
            self.clock.pause()
            self.save_settings()
            self.worker.wait(10000)
            self.style_panel.worker.wait(10000)
            self.grid.close_plotter()
        super().closeEvent(event)
