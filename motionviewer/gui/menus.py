"""The main window's menus, keyboard shortcuts and the dialogs they open (File, View, Help).

Functions of the window rather than methods, so that :mod:`motionviewer.gui.main_window` stays
wiring; each action calls the window or its model.
"""

from __future__ import annotations

import json
import logging
import os

from qtpy import QtCore, QtGui, QtWidgets

__all__ = ["build", "shortcuts", "refresh_recent", "open_dialog", "open_named_dialog", "known_names"]

log = logging.getLogger(__name__)


def build(w) -> None:
    """File, View and Help menus of window ``w`` (sets ``w.act_*``, ``w.recent_menu``, ``w.demos_menu``)."""
    _file_menu(w, w.menuBar().addMenu("&File"))
    view = w.menuBar().addMenu("&View")
    for attr, text, key in (("act_follow", "Cameras &follow the walk", "follow"), ("act_link", "&Link cameras", "link"),
                            ("act_trails", "Foot &trails", "trails")):
        act = view.addAction(text)
        act.setCheckable(True)
        act.setChecked(getattr(w.model.options, key))
        act.toggled.connect(lambda on, k=key: w.model.set_options(**{k: bool(on)}))
        setattr(w, attr, act)
    view.addAction("&Reset cameras", w.reset_cameras)
    view.addSeparator()
    for dock in (w.controls_dock, w.inspector_dock, w.demo_dock):
        view.addAction(dock.toggleViewAction())
    help_ = w.menuBar().addMenu("&Help")
    w.demos_menu = help_.addMenu("&Demos")
    for demo in w.demos:
        act = w.demos_menu.addAction(demo.title, lambda d=demo: w.apply_demo(d))
        act.setObjectName(f"demo-{demo.name}")
    w.demos_menu.setEnabled(bool(w.demos))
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


def shortcuts(w) -> None:
    """Space plays/pauses, the arrows step, Home goes to the first frame (anywhere in the window)."""
    for key, fn in ((QtCore.Qt.Key.Key_Space, w.clock.toggle),
                    (QtCore.Qt.Key.Key_Right, lambda: w.clock.step(1)),
                    (QtCore.Qt.Key.Key_Left, lambda: w.clock.step(-1)),
                    (QtCore.Qt.Key.Key_Home, lambda: w.clock.seek(0))):
        sc = QtGui.QShortcut(QtGui.QKeySequence(key), w)
        sc.setContext(QtCore.Qt.ShortcutContext.WindowShortcut)
        sc.activated.connect(fn)


def refresh_recent(w) -> None:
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


def _about(w) -> None:
    QtWidgets.QMessageBox.about(
        w, "About motionviewer",
        "motionviewer: motion style extraction by sparse coding decomposition "
        "(Nguyen, Le, Yu, SIGGRAPH Asia 2017).\n\nSpace: play/pause; arrows: step; "
        "drag .bvh/.amc files onto the window to open them.")


def open_dialog(w, which: str) -> None:
    """File > Open clip A/B."""
    start = w.settings.value("last_dir", "", type=str) or os.getcwd()
    from motionviewer.gui.settings import MOTION_SUFFIXES

    patterns = " ".join("*" + s for s in MOTION_SUFFIXES if s != ".asf")
    path, _ = QtWidgets.QFileDialog.getOpenFileName(
        w, f"Open clip {which.upper()}", start, f"Motion files ({patterns});;All files (*)")
    if path:
        w.settings.setValue("last_dir", os.path.dirname(path))
        w.open_clip(which, path)


def open_named_dialog(w) -> None:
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
