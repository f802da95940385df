"""Where the main window's parts sit, and how they share its room (issue 23: the layout at
1280 x 720 with a demo open or *Advanced* unfolded, at 1024 px wide and at 1920 x 1080).

- The three views over a row of the DTW plot and, when a guided demo runs, its paragraph beside
  the plot: as a dock under everything the paragraph left the views 280 px tall at 1280 x 720;
  beside the plot they keep at least :data:`MIN_VIEW_HEIGHT`.
- The right column: the controls' dock, then the metrics, inspector, style meter and layer list
  as tabs. The layer list became a tab: inside the parameters' panel it scrolled away when
  *Advanced* opened. :func:`fit_right_column` gives the controls the height their rows need and
  the tabs the rest (a fixed split left a blank gap at 1920 x 1080).
"""

from __future__ import annotations

from typing import Any

from qtpy import QtCore, QtWidgets

from motionviewer.gui.controls import in_scroll_area

__all__ = ["build", "fit_right_column", "fit_demo", "MIN_VIEW_HEIGHT", "MIN_WIDTH"]

#: with a demo's paragraph open, the 3D views keep at least this height (px) when the window has it
MIN_VIEW_HEIGHT = 362
#: the window can be made this narrow (px): the timeline and the right column fit it
MIN_WIDTH = 1024


def _dock(w: Any, title: str, widget: QtWidgets.QWidget, area: Any) -> QtWidgets.QDockWidget:
    dock = QtWidgets.QDockWidget(title, w)
    dock.setObjectName(title.replace(" ", "_"))
    dock.setWidget(widget)
    w.addDockWidget(area, dock)
    return dock


def _central(w: Any) -> None:
    """The views over the plot and the demo's paragraph, and the timeline (sets ``w.demo_dock``,
    ``w.bottom_splitter``, ``w.main_splitter``)."""
    w.demo_dock = QtWidgets.QDockWidget("Demo")  # in the row, not in a dock area: closable only
    w.demo_dock.setObjectName("Demo")
    w.demo_dock.setFeatures(QtWidgets.QDockWidget.DockWidgetFeature.DockWidgetClosable)
    w.demo_dock.setWidget(w.demo_text)
    w.bottom_splitter = QtWidgets.QSplitter(QtCore.Qt.Orientation.Horizontal)
    w.bottom_splitter.addWidget(w.plot)
    w.bottom_splitter.addWidget(w.demo_dock)
    w.bottom_splitter.setChildrenCollapsible(False)
    w.main_splitter = QtWidgets.QSplitter(QtCore.Qt.Orientation.Vertical)
    w.main_splitter.addWidget(w.grid)
    w.main_splitter.addWidget(w.bottom_splitter)
    w.main_splitter.setStretchFactor(0, 3)
    w.main_splitter.setStretchFactor(1, 1)
    w.main_splitter.setChildrenCollapsible(False)
    central = QtWidgets.QWidget()
    lay = QtWidgets.QVBoxLayout(central)
    lay.setContentsMargins(2, 2, 2, 2)
    lay.addWidget(w.main_splitter, 1)
    lay.addWidget(w.bar)
    w.setCentralWidget(central)
    w.demo_dock.hide()


def build(w: Any) -> None:
    """Lay out window ``w``'s widgets (made by its ``_build_widgets``) and make its docks
    (``w.controls_dock``, ``metrics_dock``, ``inspector_dock``, ``style_dock``, ``layers_dock``)."""
    _central(w)
    right = QtCore.Qt.DockWidgetArea.RightDockWidgetArea
    w.controls_dock = _dock(w, "Controls", in_scroll_area(w.controls), right)
    w.metrics_dock = _dock(w, "Metrics", w.controls.metrics_box, right)
    # short titles: four tabs share the 340 px column at 1280 x 720 (longer ones were elided)
    w.inspector_dock = _dock(w, "Inspector", w.inspector, right)
    w.style_dock = _dock(w, "Style", w.style_meter, right)
    w.layers_dock = _dock(w, "Layers", in_scroll_area(w.layer_list, 0), right)
    for dock in (w.inspector_dock, w.style_dock, w.layers_dock):  # tabs beside the metrics
        w.tabifyDockWidget(w.metrics_dock, dock)
    w.metrics_dock.raise_()
    w.setCorner(QtCore.Qt.Corner.BottomRightCorner, right)
    # the docks share the right column; the 3D views get the rest of the width
    w.resizeDocks([w.controls_dock], [340], QtCore.Qt.Orientation.Horizontal)
    w.controls.advanced_changed.connect(lambda _: QtCore.QTimer.singleShot(0, w.fit_right_column))
    w.setMinimumWidth(MIN_WIDTH)


def fit_right_column(w: Any) -> None:
    """Give the controls' dock the height its parameters need and the tabs below the rest (at
    least their own minimum, else the parameters scroll)."""
    if w.controls_dock.isFloating() or w.metrics_dock.isFloating():
        return
    title = w.controls_dock.fontMetrics().height() + 8
    want = w.controls.sizeHint().height() + title
    tabs = w.metrics_dock.minimumSizeHint().height() + 30  # the tab bar under them
    room = w.controls_dock.height() + w.metrics_dock.height()
    if room > 0:
        top = max(min(want, room - tabs), min(want, room // 2))
        w.resizeDocks([w.controls_dock, w.metrics_dock], [top, room - top], QtCore.Qt.Orientation.Vertical)


def fit_demo(w: Any) -> None:
    """The demo's paragraph beside the plot: half the row (360 to 600 px) and as tall as it needs
    without scrolling, the views keeping :data:`MIN_VIEW_HEIGHT` when the window has it."""
    row = w.bottom_splitter.width()
    text_w = max(360, min(int(row * 0.5), 600))
    w.bottom_splitter.setSizes([max(row - text_w, 1), text_w])
    need = w.demo_text.fitting_height(text_w)
    total = w.main_splitter.height()
    bottom = max(need, w.plot.minimumHeight())
    if total - bottom < MIN_VIEW_HEIGHT:  # a small window: the views first, then the paragraph scrolls
        bottom = max(w.plot.minimumHeight(), min(bottom, total - MIN_VIEW_HEIGHT))
    w.main_splitter.setSizes([max(total - bottom, 1), bottom])
