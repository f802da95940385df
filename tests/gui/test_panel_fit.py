"""Issue 12, the rest: Ctrl+Z in a spin box, the panel at 1280 x 720, the DTW plot's ticks."""

from __future__ import annotations

import itertools

import pytest
from qtpy import QtCore, QtGui, QtWidgets

pytestmark = pytest.mark.timeout(240)


def _settle(n=4):
    for _ in range(n):
        QtWidgets.QApplication.processEvents()


@pytest.fixture
def window(wait_result, make_window):
    w = make_window("demo:neutral", "demo:limp-left", size=(1280, 720))
    wait_result(w)
    _settle()
    return w


def _type(qtbot, spin, text):
    spin.setFocus()
    spin.selectAll()
    qtbot.keyClicks(spin, text)
    qtbot.keyClick(spin, QtCore.Qt.Key.Key_Return)


def test_ctrl_z_in_a_spin_box_undoes_the_parameter_change(window, qtbot):
    w = window
    w.activateWindow()
    qtbot.waitUntil(w.isActiveWindow, timeout=5000)
    w.set_params(feet="floor")  # step 1 (a blend-only change, away from the default "lock")
    spin = w.controls.alpha.spin
    _type(qtbot, spin, "0.7")  # step 2, typed in the box that keeps the focus
    assert w.params.alpha == pytest.approx(0.7) and spin.hasFocus()
    ctrl_z = QtCore.Qt.KeyboardModifier.ControlModifier
    qtbot.keyClick(spin, QtCore.Qt.Key.Key_Z, ctrl_z)
    # the parameter went back (a step of the history, redo possible), and the box shows it
    assert w.params.alpha == pytest.approx(0.5) and w.model.can_redo
    assert spin.value() == pytest.approx(0.5) and spin.hasFocus()
    qtbot.keyClick(spin.lineEdit(), QtCore.Qt.Key.Key_Z, ctrl_z)  # the box's line edit: the same
    assert w.params.feet == "lock"  # the box's text has no such history: this is the window's undo
    qtbot.keyClick(spin, QtCore.Qt.Key.Key_Z, ctrl_z | QtCore.Qt.KeyboardModifier.ShiftModifier)
    assert w.params.feet == "floor" and w.params.alpha == pytest.approx(0.5)
    qtbot.keyClick(spin, QtCore.Qt.Key.Key_Y, ctrl_z)
    assert w.params.alpha == pytest.approx(0.7) and spin.value() == pytest.approx(0.7)
    # nothing left to redo: the key does nothing, it does not fall through to the box's text
    qtbot.keyClick(spin, QtCore.Qt.Key.Key_Y, ctrl_z)
    assert w.params.alpha == pytest.approx(0.7) and spin.text().startswith("0.7")


def _inside_viewport(widget, scroll):
    """The whole widget lies inside the scroll area's viewport as it is (no scrolling)."""
    top_left = widget.mapTo(scroll.viewport(), QtCore.QPoint(0, 0))
    return widget.isVisible() and scroll.viewport().rect().contains(QtCore.QRect(top_left, widget.size()))


def test_essential_controls_in_view_at_1280x720_without_scrolling(window, qtbot):
    w = window
    assert (w.width(), w.height()) == (1280, 720)
    scroll = w.controls_dock.widget()
    assert scroll.verticalScrollBar().value() == 0
    assert scroll.verticalScrollBar().maximum() == 0, "the parameter panel scrolls at 1280 x 720"
    c = w.controls
    for name in ("mode", "alpha", "k", "f", "levels", "level"):
        assert _inside_viewport(getattr(c, name), scroll), name
        assert not getattr(c, name).visibleRegion().isEmpty(), name
    # the layer list is a tab of its own (issue 23: in the panel it scrolled away with Advanced open)
    w.layers_dock.raise_()
    _settle()
    layers_scroll = w.layers_dock.widget()
    for row in w.layer_list.rows.values():
        assert all(_inside_viewport(x, layers_scroll) for x in row.widgets())
    # the timeline's play button and frame box, in the window
    for x in (w.bar.play_button, w.bar.slider):
        top_left = x.mapTo(w, QtCore.QPoint(0, 0))
        assert x.isVisible() and w.rect().contains(QtCore.QRect(top_left, x.size()))
    # a decomposition's busy bar has its room kept: the panel does not grow and scroll meanwhile
    w.set_params(k=12)
    assert w.worker.busy and c.busy.isVisible()
    _settle()
    assert scroll.verticalScrollBar().maximum() == 0 and _inside_viewport(c.k, scroll)
    qtbot.waitUntil(lambda: not w.worker.busy and w.result.params.k == 12, timeout=60000)
    # the method's other choices fold away, and unfold on demand (then the panel may scroll)
    assert not c.synthesis.isVisible() and not c.advanced_open
    c.advanced_button.click()
    _settle()
    assert c.advanced_open and c.synthesis.isVisible() and c.dtw_open.isVisible()
    assert _inside_viewport(c.alpha, scroll)  # the essentials stay where they were


def test_advanced_state_is_kept_in_the_settings(make_window, settings_path):
    w = make_window(size=(1280, 720))
    w.controls.set_advanced_open(True)
    w.close()
    w2 = make_window(size=None)
    assert w2.controls.advanced_open and w2.controls.synthesis.isVisible()


def _tick_rects(plot_widget):
    """Every tick label's rectangle of every axis of the DTW plot, in the plot widget's pixels."""
    image = QtGui.QImage(10, 10, QtGui.QImage.Format.Format_RGB32)
    painter = QtGui.QPainter(image)
    rects = []
    try:
        for plot in (plot_widget.top, plot_widget.bottom):
            for side in ("left", "bottom"):
                axis = plot.getAxis(side)
                if not axis.isVisible():
                    continue
                painter.setFont(axis.style["tickFont"] or axis.font())
                specs = axis.generateDrawSpecs(painter)
                if specs is None:
                    continue
                for rect, _flags, text in specs[2]:
                    scene_rect = axis.mapRectToScene(rect)
                    view_rect = plot_widget.widget.mapFromScene(scene_rect).boundingRect()
                    rects.append((f"{side}:{text}", QtCore.QRectF(view_rect)))
    finally:
        painter.end()
    return rects


@pytest.mark.parametrize("pair", ["demo", "bandai"])
def test_dtw_plot_tick_labels_do_not_overlap_at_1280x720(make_window, wait_result, bandai_normal, bandai_old, pair):
    # on the Bandai walks the heights span 0.1-0.28 m: in the ~30 px tall lower plot pyqtgraph
    # put 0.15, 0.20 and 0.25 on top of each other
    clips = ("demo:neutral", "demo:limp-left") if pair == "demo" else (str(bandai_normal), str(bandai_old))
    w = make_window(*clips, size=(1280, 720))
    wait_result(w)
    _settle()
    rects = _tick_rects(w.plot)
    assert len(rects) >= 8  # both plots' frame axes are labelled
    assert any(t.startswith("left:") for t, _ in rects), "the heights lost every label"
    overlapping = [(a, b) for (a, ra), (b, rb) in itertools.combinations(rects, 2) if ra.intersects(rb)]
    assert not overlapping, overlapping
    area = QtCore.QRectF(w.plot.widget.rect())
    assert all(area.contains(r) for _, r in rects), [t for t, r in rects if not area.contains(r)]
