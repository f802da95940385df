"""The main window's menus, keyboard shortcuts and the dialogs they open (File, View, Help).

Functions of the window rather than methods, so that :mod:`motionviewer.gui.main_window` stays
wiring; each action calls the window or its model.
"""

from __future__ import annotations

import json
import logging
import os
from typing import Any

from qtpy import QtCore, QtGui, QtWidgets

__all__ = ["build", "shortcuts", "refresh_recent", "open_dialog", "open_named_dialog", "known_names"]

log = logging.getLogger(__name__)


def build(w: Any) -> None:
    """File, View and Help menus of window ``w`` (sets ``w.act_*``, ``w.recent_menu``, ``w.demos_menu``)."""
    _file_menu(w, w.menuBar().addMenu("&File"))
    _edit_menu(w, w.menuBar().addMenu("&Edit"))
    view = w.menuBar().addMenu("&View")
    for attr, text, key in (("act_follow", "Cameras &follow the walk", "follow"), ("act_link", "&Link cameras", "link"),
                            ("act_trails", "Foot &trails", "trails"),
                            ("act_ghost_a", "&Ghost of A in the synthesised view", "ghost_a"),
                            ("act_ghost_b", "Ghost of &B (in A's timing) in the synthesised view", "ghost_b"),
                            ("act_dist_a", "Colour the result by &distance from A", "dist_a"),
                            ("act_dist_b", "Colour the result by distance from B", "dist_b")):
        act = view.addAction(text)
        act.setCheckable(True)
        if key.startswith("dist_"):  # one of the two, or neither
            act.toggled.connect(lambda on, k=key[-1]: w.model.set_options(
                distance_from=k if on else (None if w.model.options.distance_from == k else w.model.options.distance_from)))
        else:
            act.setChecked(getattr(w.model.options, key))
            act.toggled.connect(lambda on, k=key: w.model.set_options(**{k: bool(on)}))
        setattr(w, attr, act)
    view.addAction("&Reset cameras", w.model.reset_cameras)
    # Blender's numpad keys: 1 front, 3 side, 7 top (digits typed in a spin box stay the box's)
    for kind, key in (("side", "3"), ("front", "1"), ("top", "7")):
        act = view.addAction(f"{kind.capitalize()} view", lambda k=kind: w.model.camera_preset(k))
        act.setShortcut(QtGui.QKeySequence(key))
        act.setShortcutContext(QtCore.Qt.ShortcutContext.WindowShortcut)
        setattr(w, f"act_{kind}_view", act)
    view.addSeparator()
    for dock in (w.controls_dock, w.metrics_dock, w.inspector_dock, w.style_dock, w.layers_dock, w.demo_dock):
        view.addAction(dock.toggleViewAction())
    help_ = w.menuBar().addMenu("&Help")
    w.demos_menu = help_.addMenu("&Demos")
    for demo in w.demos:
        act = w.demos_menu.addAction(demo.title, lambda d=demo: w.apply_demo(d))
        act.setObjectName(f"demo-{demo.name}")
    w.demos_menu.setEnabled(bool(w.demos))
    help_.addAction("&Metrics", lambda: metrics_help(w))
    help_.addAction("&About", lambda: _about(w))
    refresh_recent(w)


def _file_menu(w, file) -> None:
    w.act_open_a = file.addAction("Open clip &A...", lambda: open_dialog(w, "a"))
    w.act_open_a.setShortcut(QtGui.QKeySequence("Ctrl+O"))
    w.act_open_b = file.addAction("Open clip &B...", lambda: open_dialog(w, "b"))
    w.act_open_b.setShortcut(QtGui.QKeySequence("Ctrl+Shift+O"))
    file.addAction("Open &named clip (demo:/dataset:)...", w.open_named_dialog)
    w.recent_menu = file.addMenu("Open &recent")
    file.addSeparator()
    shot = file.addMenu("Save &screenshot")
    shot.addAction("Whole window...", lambda: w.screenshot_dialog("window"))
    for name, label in (("a", "Viewport A..."), ("b", "Viewport B..."), ("synth", "Synthesised viewport..."),
                        ("plot", "Alignment plot...")):
        shot.addAction(label, lambda n=name: w.screenshot_dialog(n))
    file.addSeparator()
    w.act_export_motion = file.addAction("&Export synthesised motion (BVH, glTF, npz, CSV)...",
                                         w.exports.export_motion_dialog)
    w.act_export_motion.setShortcut(QtGui.QKeySequence("Ctrl+E"))
    w.act_export_video = file.addAction("Export &video (MP4, GIF)...", w.exports.export_video_dialog)
    file.addSeparator()
    file.addAction("&Quit", w.close, QtGui.QKeySequence("Ctrl+Q"))


def _edit_menu(w, edit) -> None:
    """Undo/redo of parameter changes (the model's history) and Reset parameters."""
    w.act_undo = edit.addAction("&Undo parameter change", w.model.undo)
    w.act_undo.setShortcut(QtGui.QKeySequence("Ctrl+Z"))
    w.act_redo = edit.addAction("&Redo parameter change", w.model.redo)
    w.act_redo.setShortcuts([QtGui.QKeySequence("Ctrl+Shift+Z"), QtGui.QKeySequence("Ctrl+Y")])
    for act in (w.act_undo, w.act_redo):
        # the window's, even when a spin box (which has an undo of its own text) has the focus
        act.setShortcutContext(QtCore.Qt.ShortcutContext.WindowShortcut)
        act.setEnabled(False)
    edit.addSeparator()
    w.act_reset_params = edit.addAction("Reset &parameters", w.model.reset_params)
    w.act_reset_params.setToolTip("every parameter back to its default (Undo brings them back)")


def history_changed(w: Any, e: Any) -> None:
    """Enable Undo/Redo as the model's history allows."""
    w.act_undo.setEnabled(e.can_undo)
    w.act_redo.setEnabled(e.can_redo)


class _StepKeys(QtCore.QObject):
    """Keys a focused spin box would keep for its text, given to the window instead.

    - Left/Right step frames (the text cursor gives them up: a number's digits are typed or
      changed with Up/Down). A focused slider keeps them, since moving is what a slider's
      arrows do.
    - Ctrl+Z / Ctrl+Shift+Z (Ctrl+Y) are Edit > Undo/Redo of the parameters. A spin box's line
      edit claims the Undo sequence in its ShortcutOverride, so the window's shortcut never fired
      and Ctrl+Z undid the box's text. An application event filter (not a shortcut context:
      ApplicationShortcut loses to ShortcutOverride the same way) ignores that override, so the
      window's action triggers, and eats the key press, so the box's own text undo never runs.
    """

    def __init__(self, window: Any) -> None:
        super().__init__(window)
        self.window = window

    def _spin_focused(self) -> bool:
        focus = QtWidgets.QApplication.focusWidget()
        if focus is None or focus.window() is not self.window:
            return False
        spin = focus if isinstance(focus, QtWidgets.QAbstractSpinBox) else focus.parent()
        return isinstance(spin, QtWidgets.QAbstractSpinBox)

    def eventFilter(self, obj: QtCore.QObject, event: QtCore.QEvent) -> bool:  # noqa: N802 - Qt API
        kind = event.type()
        if kind not in (QtCore.QEvent.Type.KeyPress, QtCore.QEvent.Type.ShortcutOverride) \
                or not isinstance(event, QtGui.QKeyEvent):
            return False
        if _is_history_key(event):
            if not self._spin_focused():
                return False
            if kind == QtCore.QEvent.Type.ShortcutOverride:
                event.ignore()  # not the box's: the window's Undo/Redo shortcut takes it
            return True
        if kind != QtCore.QEvent.Type.KeyPress or event.modifiers() not in (
                QtCore.Qt.KeyboardModifier.NoModifier, QtCore.Qt.KeyboardModifier.KeypadModifier):
            return False
        step = {int(QtCore.Qt.Key.Key_Left): -1, int(QtCore.Qt.Key.Key_Right): 1}.get(int(event.key()))
        if step is None or not self._spin_focused():
            return False
        self.window.clock.step(step)
        return True


def _is_history_key(event: QtGui.QKeyEvent) -> bool:
    """True for the Undo and Redo key sequences (Ctrl+Z, Ctrl+Shift+Z, Ctrl+Y)."""
    return any(event.matches(k) for k in (QtGui.QKeySequence.StandardKey.Undo, QtGui.QKeySequence.StandardKey.Redo)) \
        or (event.key() == QtCore.Qt.Key.Key_Y and event.modifiers() == QtCore.Qt.KeyboardModifier.ControlModifier)


def shortcuts(w: Any) -> None:
    """Space plays/pauses, the arrows step, Home/End go to the in/out points (anywhere in the window)."""
    c = w.clock
    for key, fn in ((QtCore.Qt.Key.Key_Space, c.toggle),
                    (QtCore.Qt.Key.Key_Right, lambda: c.step(1)),
                    (QtCore.Qt.Key.Key_Left, lambda: c.step(-1)),
                    (QtCore.Qt.Key.Key_Home, lambda: c.seek(c.first)),
                    (QtCore.Qt.Key.Key_End, lambda: c.seek(c.last))):
        sc = QtGui.QShortcut(QtGui.QKeySequence(key), w)
        sc.setContext(QtCore.Qt.ShortcutContext.WindowShortcut)
        sc.activated.connect(fn)
    w.step_keys = _StepKeys(w)
    app = QtWidgets.QApplication.instance()
    if app is not None:  # a window always has its application; the checker cannot know it
        app.installEventFilter(w.step_keys)


def refresh_recent(w: Any) -> None:
    """Rebuild File > Open recent from the settings."""
    # QMenu.clear() deletes the actions but not the sub-menus they point to: delete those too
    for sub in w.recent_menu.findChildren(QtWidgets.QMenu):
        sub.deleteLater()
    w.recent_menu.clear()
    last = w.settings.value("last_pair", "", type=str)
    if last:
        try:
            a, b = json.loads(last)
            w.recent_menu.addAction(f"Last pair: {a} / {b}", lambda: w.open_pair(a, b))
            w.recent_menu.addSeparator()
        except (ValueError, TypeError):
            pass
    for spec in w.recent():
        sub = w.recent_menu.addMenu(spec)
        sub.addAction("as clip A", lambda s=spec: w.open_clip("a", s))
        sub.addAction("as clip B", lambda s=spec: w.open_clip("b", s))
    w.recent_menu.setEnabled(bool(w.recent_menu.actions()))


def metrics_help(w: Any) -> QtWidgets.QDialog:
    """Help > Metrics: what each number under Metrics is, its unit and what a good value is."""
    from motionviewer.gui.controls import metrics_help_html

    dialog = QtWidgets.QDialog(w)
    dialog.setWindowTitle("Metrics")
    lay = QtWidgets.QVBoxLayout(dialog)
    text = QtWidgets.QTextBrowser()
    text.setHtml(metrics_help_html())
    lay.addWidget(text)
    buttons = QtWidgets.QDialogButtonBox(QtWidgets.QDialogButtonBox.StandardButton.Close)
    buttons.rejected.connect(dialog.close)
    lay.addWidget(buttons)
    dialog.resize(760, 520)
    w.metrics_dialog = dialog  # tests reach it here
    dialog.show()
    return dialog


def _about(w) -> None:
    QtWidgets.QMessageBox.about(
        w, "About motionviewer",
        "motionviewer: motion style extraction by sparse coding decomposition "
        "(Nguyen, Le, Yu, SIGGRAPH Asia 2017).\n\nSpace: play/pause; arrows: step; "
        "drag .bvh/.amc files onto the window to open them.")


def open_dialog(w: Any, which: str) -> None:
    """File > Open clip A/B."""
    start = w.settings.value("last_dir", "", type=str) or os.getcwd()
    from motionviewer.gui.settings import MOTION_SUFFIXES

    patterns = " ".join("*" + s for s in MOTION_SUFFIXES if s != ".asf")
    path, _ = QtWidgets.QFileDialog.getOpenFileName(
        w, f"Open clip {which.upper()}", start, f"Motion files ({patterns});;All files (*)")
    if path:
        w.settings.setValue("last_dir", os.path.dirname(path))
        w.open_clip(which, path)


def open_named_dialog(w: Any) -> None:
    """File > Open named clip: A, then B (cancelling B replaces A alone)."""
    names = known_names()
    text, ok = QtWidgets.QInputDialog.getItem(
        w, "Open named clip", "demo:<style> or <dataset>:<clip> (for A; B is asked next):", names, 0, True)
    if not ok or not text.strip():
        return
    text_b, ok = QtWidgets.QInputDialog.getItem(w, "Open named clip", "clip B:", names, 0, True)
    if not ok or not text_b.strip():
        w.open_clip("a", text.strip())
        return
    w.open_pair(text.strip(), text_b.strip())


def known_names() -> list:
    """``demo:<style>`` for every built-in walk and ``<dataset>:<clip>`` for every registered clip."""
    from motionviewer import datasets
    from motionviewer.core.gait import STYLES

    names = [f"demo:{s}" for s in STYLES]
    for ds in datasets.DATASETS.values():
        names += [f"{ds.name}:{clip}" for clip in ds.clips]
    return names
