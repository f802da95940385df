"""Issue 12, item 6: at 1280 x 720 nothing essential is hidden."""

from __future__ import annotations

import pytest
from qtpy import QtCore, QtWidgets


def _settle():
    for _ in range(4):
        QtWidgets.QApplication.processEvents()


def _on_screen(widget, window):
    """True when the whole widget is painted inside the window (not scrolled or clipped away)."""
    if not widget.isVisible():
        return False
    region = widget.visibleRegion()
    whole = region.boundingRect().size() == widget.size()
    top_left = widget.mapTo(window, QtCore.QPoint(0, 0))
    inside = window.rect().contains(QtCore.QRect(top_left, widget.size()))
    return whole and inside


def test_every_metric_is_in_view_at_1280x720(make_window, wait_result):
    w = make_window("demo:neutral", "demo:limp-left", size=(1280, 720))
    wait_result(w)
    _settle()
    hidden = [k for k, label in w.controls.metric_labels.items() if not _on_screen(label, w)]
    assert not hidden, f"metrics out of view: {hidden}"
    assert _on_screen(w.controls.timing, w)
    # not inside the scrolled parameter panel any more
    assert not w.controls_dock.widget().isAncestorOf(w.controls.metric_labels["rmse_mm"])


@pytest.mark.parametrize("name", ["dtw", "component", "sparsity", "blend", "exchange", "bones"])
def test_a_demo_paragraph_is_fully_visible_at_1280x720(make_window, wait_result, name):
    from motionviewer.demos import DEMOS

    w = make_window(size=(1280, 720))
    demo = next(d for d in DEMOS if d.name == name)
    assert w.apply_demo(demo)
    wait_result(w)
    _settle()
    text = w.demo_text
    assert text.isVisible()
    assert text.verticalScrollBar().maximum() == 0, "the paragraph needs scrolling"
    assert _on_screen(text, w)
    # the 3D views and the DTW plot keep room to be read
    assert w.plot.height() >= w.plot.minimumHeight() > 0
    assert w.grid.height() > 150
