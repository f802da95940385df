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

__all__ = ["DemoPanel", "highlight_targets", "bring_into_view", "on_screen", "screen_texts", "HIGHLIGHT_STYLE",
           "PLOT_HIGHLIGHT_STYLE"]

#: colour of a highlighted widget (Help > Demos)
HIGHLIGHT_STYLE = "background-color: #fff1a8;"
#: the plot is drawn by pyqtgraph: a frame shows there where a background would not
PLOT_HIGHLIGHT_STYLE = "border: 3px solid #fff1a8;"


def highlight_targets(window: Any, key: str | None) -> list:
    """The widgets of ``window`` that a :data:`~motionviewer.demos.HIGHLIGHTS` key names: every
    widget whose numbers or state the demo's paragraph talks about."""
    c = window.controls
    metric = c.metric_labels
    return {
        "alignment": [window.plot],
        "component": [window.inspector],
        "sparsity": [c.f, metric["rmse_mm"], metric["svd_bound_mm"], metric["ratio_to_svd_bound"]],
        "alpha": [c.alpha, window.style_meter],
        "level": [c.mode, c.levels, c.level, window.style_meter],
        "bones": [metric[k] for k in ("bone_error_before_mm", "bone_error_after_mm", "restore_mean_mm",
                                      "foot_skate_mm", "foot_skate_before_mm")],
    }.get(key or "", [])


def bring_into_view(widget: QtWidgets.QWidget) -> None:
    """Show ``widget``: its dock shown and raised (a tabbed dock becomes the current tab), a folded
    group it sits in opened (a hidden ancestor with a ``set_advanced_open`` owner, the controls'
    *Advanced*), and the scroll area it is in scrolled to it once the layout has settled."""
    w: Any = widget.parent()
    while w is not None:
        if isinstance(w, QtWidgets.QDockWidget):
            w.show()
            w.raise_()
        folded = getattr(w, "advanced", None)
        if hasattr(w, "set_advanced_open") and isinstance(folded, QtWidgets.QWidget) and folded.isAncestorOf(widget):
            w.set_advanced_open(True)
        w = w.parent()
    scroll: Any = widget.parent()
    while scroll is not None and not isinstance(scroll, QtWidgets.QScrollArea):
        scroll = scroll.parent()
    if scroll is not None:
        # once the docks have settled (the demo dock showing shrinks the controls')
        QtCore.QTimer.singleShot(0, lambda s=scroll, x=widget: s.ensureWidgetVisible(x, 10, 10))


def on_screen(widget: QtWidgets.QWidget) -> bool:
    """True when ``widget`` is painted where its window shows it: visible, and its centre not
    covered by another tab, scrolled away or clipped (the window's widget at that point is it or
    one of its children)."""
    if not widget.isVisible() or widget.visibleRegion().isEmpty():
        return False
    window = widget.window()
    centre = widget.visibleRegion().boundingRect().center()
    hit = window.childAt(widget.mapTo(window, centre))
    return hit is not None and (hit is widget or widget.isAncestorOf(hit))


def screen_texts(window: Any) -> list:
    """Every text the window shows now, outside the demo panel: labels, buttons, spin boxes and
    combo boxes on screen, the style meter's rows, the plot's titles and the viewports' captions
    (what a demo's numbers are checked against: a number the paragraph quotes must be here)."""
    out = []
    for w in window.findChildren(QtWidgets.QWidget):
        if window.demo_text.isAncestorOf(w) or w is window.demo_text or not on_screen(w):
            continue
        if isinstance(w, (QtWidgets.QLabel, QtWidgets.QAbstractButton)):
            out.append(w.text())
        elif isinstance(w, QtWidgets.QAbstractSpinBox):
            out.append(w.text())
        elif isinstance(w, QtWidgets.QComboBox):
            out.append(w.currentText())
    if on_screen(window.style_meter):
        out += window.style_meter.texts()
    if on_screen(window.plot):
        out += window.plot.titles()
    out += [v.stage._caption_text or "" for v in window.views.values() if v.stage is not None]
    return [html.unescape(t) for t in out if t]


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
        title = scene.title
        if title == scene.name and scene.text:  # a preset has an id, not a title: its description's first clause
            title = f"Preset {scene.name}: " + scene.text.split(":")[0].split(".")[0].strip()
        text = f"<p><b>{html.escape(title)}</b></p><p>{html.escape(scene.text)}</p>"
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
        """Point at the widgets ``key`` names (earlier highlights are cleared first) and bring every
        one of them into view (:func:`bring_into_view`: not only the first one's dock, which left
        the metrics behind the inspector's tab in the sparsity demo); returns them."""
        for w in self.highlighted_widgets:
            w.setStyleSheet("")
        widgets = list(self._targets(key)) if key else []
        for w in widgets:
            w.setStyleSheet(PLOT_HIGHLIGHT_STYLE if hasattr(w, "matched_frame") else HIGHLIGHT_STYLE)
            bring_into_view(w)
        self.highlighted_widgets = widgets
        return widgets
