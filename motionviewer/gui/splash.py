"""The start-up splash: painted before the heavy 3D imports, so the viewer answers within a second.

Importing pyvista, VTK and pyvistaqt takes about two seconds on a quiet machine (much more under
load) and building the viewports and the demo pair more; a window that stays blank all that time
looks broken. :class:`Splash` needs only qtpy (already imported for the QApplication), so it is
on screen a few hundred milliseconds after the process starts and says what is being loaded;
:func:`motionviewer.gui.app.run_viewer` replaces it by the main window as soon as the viewports
exist, and the clips are read after that, with the window live.

``MOTIONVIEWER_STARTUP_LOG=path`` appends ``<event> <epoch seconds>`` lines (``first_paint``
when the splash first paints, ``live`` when the main window with its viewports is painted) so
``benchmarks/startup.py`` measures what a user sees, not when a function returned.
"""

from __future__ import annotations

import os
import time
from typing import Any

from qtpy import QtCore, QtGui, QtWidgets

__all__ = ["Splash", "log_event", "STARTUP_LOG_ENV"]

STARTUP_LOG_ENV = "MOTIONVIEWER_STARTUP_LOG"


def log_event(name: str) -> None:
    """Append ``name`` and the wall-clock time to the file named by ``MOTIONVIEWER_STARTUP_LOG``."""
    path = os.environ.get(STARTUP_LOG_ENV)
    if path:
        with open(path, "a", encoding="utf-8") as fh:
            fh.write(f"{name} {time.time():.6f}\n")


class Splash(QtWidgets.QWidget):
    """A small frameless window: the name, what is loading, and a progress bar.

    Attributes
    ----------
    painted : bool
        True once a paint event reached it (what the user sees, not just ``show()``).
    steps : list of str
        The steps shown so far (tests read them).
    """

    def __init__(self, n_steps: int = 3, parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent, QtCore.Qt.WindowType.SplashScreen | QtCore.Qt.WindowType.FramelessWindowHint)
        self.setObjectName("startup_splash")
        self.setWindowTitle("motionviewer")
        self.painted = False
        #: the splash had painted before the main window was built (set by boot_window; tests read it)
        self.painted_before_window = False
        self.steps: list = []
        self.setStyleSheet("QWidget#startup_splash { background: #262a33; } QLabel { color: #e8e8e8; }")
        lay = QtWidgets.QVBoxLayout(self)
        lay.setContentsMargins(28, 24, 28, 24)
        title = QtWidgets.QLabel("motionviewer")
        font = title.font()
        font.setPointSize(font.pointSize() * 2)
        font.setBold(True)
        title.setFont(font)
        lay.addWidget(title)
        lay.addWidget(QtWidgets.QLabel("style synthesis of walking motions"))
        lay.addStretch(1)
        self.label = QtWidgets.QLabel("starting...")
        lay.addWidget(self.label)
        self.bar = QtWidgets.QProgressBar()
        self.bar.setRange(0, n_steps)
        self.bar.setTextVisible(False)
        lay.addWidget(self.bar)
        self.setFixedSize(460, 220)

    def paintEvent(self, event: Any) -> None:  # noqa: N802 (Qt's name)
        super().paintEvent(event)
        if not self.painted:
            self.painted = True
            log_event("first_paint")

    def show_now(self, timeout_s: float = 2.0) -> None:
        """Show, centred on the screen, and process events until the first paint (or the timeout)."""
        screen = QtGui.QGuiApplication.primaryScreen()
        if screen is not None:
            self.move(screen.availableGeometry().center() - self.rect().center())
        self.show()
        self.raise_()
        t0 = time.perf_counter()
        while not self.painted and time.perf_counter() - t0 < timeout_s:
            QtWidgets.QApplication.processEvents(QtCore.QEventLoop.ProcessEventsFlag.AllEvents, 20)
            if not self.painted:
                time.sleep(0.005)

    def step(self, text: str) -> None:
        """Say what is loading now and advance the bar; painted at once (the loop is blocked next)."""
        self.steps.append(text)
        self.label.setText(text)
        self.bar.setValue(min(len(self.steps), self.bar.maximum()))
        self.repaint()
        QtWidgets.QApplication.processEvents()
