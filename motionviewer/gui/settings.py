"""What the window keeps between sessions (QSettings), its recent files, and dropped files.

Settings (organisation and application ``motionviewer``; tests point ``MOTIONVIEWER_SETTINGS``
at an INI file): window geometry and dock layout, splitter sizes, the last pair opened, the
recent files, the view options (ghosts, distance colouring, the layer list), whether *Advanced*
is open, and the parameters (as :meth:`Params.as_record`, so the level
convention is marked; settings saved before it are read as meant).
"""

from __future__ import annotations

import json
import logging
import os
from typing import Any

from qtpy import QtCore, QtGui

from motionviewer.core.errors import MotionViewerError
from motionviewer.core.io import read_suffixes
from motionviewer.params import Params
from motionviewer.viewer import ViewOptions, push_recent

__all__ = ["make_settings", "recent", "add_recent", "save", "restore", "saved_params", "drag_enter", "drop", "saved_options",
           "MOTION_SUFFIXES", "MAX_RECENT"]

log = logging.getLogger(__name__)

MOTION_SUFFIXES = read_suffixes()  # every suffix the reader registry (plugins included) reads
MAX_RECENT = 10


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


def _text(settings: QtCore.QSettings, key: str) -> str:
    """A text value of the settings ("" when absent)."""
    return str(settings.value(key, "", type=str) or "")


def recent(settings: QtCore.QSettings) -> list:
    """The recent clips, newest first."""
    try:
        items = json.loads(_text(settings, "recent") or "[]")
    except ValueError:
        items = []
    return [str(x) for x in items if isinstance(x, str)][:MAX_RECENT]


def add_recent(w: Any, spec: str | None) -> None:
    if spec:
        from motionviewer.gui import menus

        # re-read first and write at once: another viewer on the same file may have added its own
        # since this one started, and a list from the stale cache would drop them (issue 15); all
        # under one lock, as a write between the two syncs was lost too (one in three of the
        # writes of two busy viewers, benchmarks/long_session.py --two-viewers); never waits long
        lock = QtCore.QLockFile(w.settings.fileName() + ".recent-lock")
        locked = lock.tryLock(10_000)  # 2 s ran out on a loaded machine, and the write went unlocked
        try:
            w.settings.sync()
            w.settings.setValue("recent", json.dumps(push_recent(recent(w.settings), spec, MAX_RECENT)))
            w.settings.sync()
            if locked:
                _outlast_timestamp(w.settings.fileName())
        finally:
            lock.unlock()
        menus.refresh_recent(w)


#: the coarsest file time stamp tick to wait out (Linux stamps files from a clock of 1-10 ms ticks)
_STAMP_TICK_NS = 25_000_000


def _outlast_timestamp(path: str) -> None:
    """Hold the lock until a write after ours gets a later time stamp than ours.

    Why: ``QSettings.sync`` re-reads the file only when its size or its time stamp (to the
    millisecond) differ from what that process last saw. Two viewers' lists of recent files often
    have the same size, so a write landing in the same time stamp tick as the other's last one
    went unseen, and the next write put back the stale list (issue 22: two entries lost under load).
    """
    import time

    try:
        stamp = os.stat(path).st_mtime_ns
    except OSError:
        return
    while time.time_ns() < stamp + _STAMP_TICK_NS:
        time.sleep(0.002)


def save(w: Any) -> None:
    """Window layout, parameters, last pair and view options of window ``w``."""
    s = w.settings
    s.setValue("geometry", w.saveGeometry())
    s.setValue("state", w.saveState())
    s.setValue("main_splitter", w.main_splitter.saveState())
    s.setValue("params", json.dumps(w.model.params.as_record()))
    specs = w.model.specs
    if specs["a"] and specs["b"]:
        s.setValue("last_pair", json.dumps([specs["a"], specs["b"]]))
    # every view option: the ghosts, the distance colouring and the layer list's looks too
    s.setValue("view_options", json.dumps(w.model.options.as_record()))
    s.setValue("advanced_open", bool(w.controls.advanced_open))
    s.sync()


def saved_params(settings: QtCore.QSettings) -> Params | None:
    """The parameters stored in the settings, or None (unreadable ones are ignored)."""
    raw = _text(settings, "params")
    if not raw:
        return None
    try:
        data = json.loads(raw)
        # unknown names (a parameter since removed) are dropped; an old level is read as meant
        return Params.from_record({k: v for k, v in data.items()
                                   if k in Params.__dataclass_fields__ or k == "level_base"})
    except (ValueError, TypeError, AttributeError, MotionViewerError) as exc:
        log.warning("ignoring saved parameters: %s", exc)
        return None


def saved_options(settings: QtCore.QSettings) -> ViewOptions:
    """The view options stored in the settings (:meth:`ViewOptions.as_record`); settings of a
    viewer that kept only follow/link/trails give those; anything unreadable its default."""
    raw = _text(settings, "view_options")
    if raw:
        try:
            return ViewOptions.from_record(json.loads(raw))
        except ValueError as exc:
            log.warning("ignoring saved view options: %s", exc)
            return ViewOptions()
    follow, link, trails = (bool(settings.value(k, True, type=bool)) for k in ("follow", "link", "trails"))
    return ViewOptions(follow=follow, link=link, trails=trails)


def restore(w: Any) -> None:
    s = w.settings
    for key, apply in (("geometry", w.restoreGeometry), ("state", w.restoreState),
                       ("main_splitter", w.main_splitter.restoreState)):
        v = s.value(key)
        if v is not None:
            apply(v)
    w.model.replace_options(saved_options(s))
    w.controls.set_advanced_open(s.value("advanced_open", False, type=bool))
    p = saved_params(s)
    if p is not None:
        w.model.update(p)


def _dropped_paths(mime) -> list:
    if not mime.hasUrls():
        return []
    return [u.toLocalFile() for u in mime.urls()
            if u.isLocalFile() and u.toLocalFile().lower().endswith(MOTION_SUFFIXES)]


def drag_enter(w: Any, event: QtGui.QDragEnterEvent) -> None:
    if _dropped_paths(event.mimeData()):
        event.acceptProposedAction()
    else:
        event.ignore()


def drop(w: Any, event: QtGui.QDropEvent) -> None:
    """Two motion files open as a pair; one replaces the clip of the viewport it is dropped on."""
    paths = _dropped_paths(event.mimeData())
    if not paths:
        event.ignore()
        return
    event.acceptProposedAction()
    if len(paths) >= 2:
        w.open_pair(paths[0], paths[1])
        return
    pos = event.position().toPoint() if hasattr(event, "position") else event.pos()
    w.open_clip(w.view_at(w.mapTo(w, pos)), paths[0])
