"""The demo panel: a guided demo's paragraph, and the widgets it asks to look at highlighted.

What a demo sets (clips, parameters, view and inspector settings) is the model's business
(:meth:`motionviewer.viewer.ViewerModel.apply_scene`); this panel only shows the scene's text and
points at widgets.
"""

from __future__ import annotations

import html
from typing import Any, Callable

from qtpy import QtCore, QtWidgets

from motionviewer.demos import HIGHLIGHTS

__all__ = ["DemoPanel", "highlight_targets", "HIGHLIGHT_STYLE", "PLOT_HIGHLIGHT_STYLE"]

#: colour of a highlighted widget (Help > Demos)
HIGHLIGHT_STYLE = "background-color: #fff1a8;"
#: the plot is drawn by pyqtgraph: a frame shows there where a background would not
PLOT_HIGHLIGHT_STYLE = "border: 3px solid #fff1a8;"


def highlight_targets(window: Any, key: str | None) -> list:
    """The widgets of ``window`` that a :data:`~motionviewer.demos.HIGHLIGHTS` key names."""
    c = window.controls
    return {
        "alignment": [window.plot],
        "component": [window.inspector],
        "sparsity": [c.f, c.metric_labels["rmse_mm"], c.metric_labels["ratio_to_svd_bound"]],
        "alpha": [c.alpha],
        "level": [c.mode, c.levels, c.level],
        "bones": [c.metric_labels[k] for k in ("bone_error_before_mm", "bone_error_after_mm", "foot_skate_mm")],
    }.get(key or "", [])


class DemoPanel(QtWidgets.QTextBrowser):
    """The demo's title, paragraph and "Look at:" line.

    Parameters
    ----------
    targets : callable
        ``targets(key)`` returns the widgets a :data:`~motionviewer.demos.HIGHLIGHTS` key names.
    """

    def __init__(self, targets: Callable[[str | None], list], parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent)
        self._targets = targets
        self.highlighted_widgets: list = []

    def show_scene(self, scene: Any) -> None:
        """Show a :class:`~motionviewer.viewer.DemoScene` and highlight what it names."""
        text = f"<h3>{html.escape(scene.title)}</h3><p>{html.escape(scene.text)}</p>"
        if scene.highlight:
            text += f"<p><b>Look at:</b> {html.escape(HIGHLIGHTS.get(scene.highlight, scene.highlight))}</p>"
        self.setHtml(text)
        self.highlight(scene.highlight)

    def fitting_height(self, width: int) -> int:
        """Pixels a dock needs to show the whole paragraph at ``width`` pixels wide (its title bar included)."""
        doc = self.document().clone()
        bar = self.style().pixelMetric(QtWidgets.QStyle.PixelMetric.PM_ScrollBarExtent)
        doc.setTextWidth(max(100, width - 2 * self.frameWidth() - bar - 8))  # room for a scroll bar, margins
        title_bar = self.fontMetrics().height() + 12
        return int(doc.size().height()) + 2 * self.frameWidth() + 8 + title_bar

    def highlight(self, key: str | None) -> list:
        """Point at the widgets ``key`` names (earlier highlights are cleared first); returns them."""
        for w in self.highlighted_widgets:
            w.setStyleSheet("")
        widgets = list(self._targets(key)) if key else []
        for w in widgets:
            w.setStyleSheet(PLOT_HIGHLIGHT_STYLE if hasattr(w, "matched_frame") else HIGHLIGHT_STYLE)
        # a highlighted widget in the scrolled controls panel is scrolled into view
        for w in widgets[:1]:
            dock = w.parent()  # a tabbed dock (metrics, inspector) comes to the front
            while dock is not None and not isinstance(dock, QtWidgets.QDockWidget):
                dock = dock.parent()
            if dock is not None:
                dock.raise_()
            scroll = w.parent()
            while scroll is not None and not isinstance(scroll, QtWidgets.QScrollArea):
                scroll = scroll.parent()
            if scroll is not None:
                # once the docks have settled (the demo dock showing shrinks the controls')
                QtCore.QTimer.singleShot(0, lambda s=scroll, x=w: s.ensureWidgetVisible(x, 10, 10))
        self.highlighted_widgets = widgets
        return widgets
