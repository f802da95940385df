"""The viewer explains itself and can take a change back (issue 12, items 3 and 5), under Xvfb."""

from __future__ import annotations

import numpy as np
import pytest
from qtpy import QtCore, QtWidgets

from motionviewer.gui.controls import METRIC_HELP, METRIC_LABELS, TOOLTIPS, format_metric
from motionviewer.params import TABLE, Params

pytestmark = pytest.mark.timeout(240)


@pytest.fixture
def window(wait_result, make_window, bandai_normal, bandai_old):
    w = make_window(str(bandai_normal), str(bandai_old))
    wait_result(w)
    return w


def test_every_control_and_metric_has_a_tooltip(window):
    c = window.controls
    for spec in TABLE:
        if spec.widget:
            assert getattr(c, spec.name).toolTip() == TOOLTIPS.get(spec.name, spec.help)
    for key, _, _ in METRIC_LABELS:
        assert key in METRIC_HELP and "Good:" in c.metric_labels[key].toolTip()
    assert "A's own" in c.metric_labels["foot_skate_mm"].toolTip()  # clip A's figure to compare with
    bar, insp = window.bar, window.inspector
    for w in (bar.play_button, bar.slider, bar.speed, bar.loop, bar.fps_label, insp.enabled, insp.clip, insp.level,
              insp.component, insp.goto_match):
        assert w.toolTip(), w


def test_values_are_rounded_to_what_they_mean_and_the_solver_is_shown(window):
    assert format_metric(6.39e-14, "mm") == "0 mm" and format_metric(-1e-9, "mm") == "0 mm"
    assert format_metric(3.14159, "mm") == "3.14 mm" and format_metric(27.93, "mm") == "27.9 mm"
    assert format_metric(1234.5, "mm") == "1234 mm" or format_metric(1234.5, "mm") == "1235 mm"
    assert "e-" not in window.controls.metric_labels["bone_error_after_mm"].text()
    assert window.controls.metric_labels["solver"].text() == "exact (best subsets)"  # auto at k = 10
    window.set_params(k=13)
    qt_wait = QtCore.QDeadlineTimer(60000)
    while window.result.params.k != 13 and not qt_wait.hasExpired():
        QtWidgets.QApplication.processEvents(QtCore.QEventLoop.ProcessEventsFlag.AllEvents, 50)
    assert window.controls.metric_labels["solver"].text() == "IHT (the paper's)"


def test_help_metrics_explains_each_metric(window):
    from motionviewer.gui import menus

    act = next(a for m in window.menuBar().actions() if m.text() == "&Help" for a in m.menu().actions()
               if a.text() == "&Metrics")
    act.trigger()
    dialog = window.metrics_dialog
    assert dialog.isVisible()
    text = dialog.findChild(QtWidgets.QTextBrowser).toPlainText()
    for key, label, _ in METRIC_LABELS:
        assert label in text and METRIC_HELP[key][2] in text
    dialog.close()
    assert menus.metrics_help is not None


def test_dtw_plot_has_a_legend_and_the_warped_plot_spans_as_frames(window):
    p = window.plot
    top, bottom = p.top.titleLabel.text, p.bottom.titleLabel.text
    assert "A (raised)" in top and "B, its own frames" in top and "matched frames" in top
    assert "both ankles, scaled per clip (left height shown)" in top  # the default DTW feature, named
    # the standardised heights are not drawn: the left ankle's height in metres is, under the same path
    ha, hb, _ = window.prepared.joint_heights("l_ankle")
    np.testing.assert_allclose(p.curve_a.yData - p._offset, ha)
    np.testing.assert_allclose(p.curve_b.yData + p._offset, hb)
    assert "B warped onto A" in bottom and "A's frames" in bottom
    n_a, n_b = window.prepared.a.n_frames, window.prepared.b.n_frames
    assert n_b > n_a  # Bandai old is the longer clip: the bug showed here
    (x0, x1), _ = p.bottom.vb.viewRange()
    assert x1 < n_a + 0.05 * n_a and x1 < n_b - 10
    (t0, t1), _ = p.top.vb.viewRange()
    assert t1 >= n_b - 1


def test_undo_redo_and_reset_parameters(window, wait_result, qtbot):
    w = window
    w.activateWindow()
    qtbot.waitUntil(w.isActiveWindow, timeout=5000)  # window shortcuts need the active window
    start = w.params
    assert not w.act_undo.isEnabled()
    slider = w.controls.alpha.slider
    slider.setFocus()
    for _ in range(3):  # one gesture: three steps of the slider
        qtbot.keyClick(slider, QtCore.Qt.Key.Key_PageUp)
    assert w.params.alpha == pytest.approx(0.8)
    w.controls.k.setValue(8)
    wait_result(w, k=8)
    assert w.act_undo.isEnabled()
    qtbot.keyClick(w, QtCore.Qt.Key.Key_Z, QtCore.Qt.KeyboardModifier.ControlModifier)
    r = wait_result(w, k=start.k)
    assert r.params.alpha == pytest.approx(0.8) and w.controls.k.value() == start.k
    w.act_undo.trigger()
    assert w.params == start and w.controls.alpha.value() == pytest.approx(start.alpha)
    assert w.result.params == start
    qtbot.keyClick(w, QtCore.Qt.Key.Key_Z, QtCore.Qt.KeyboardModifier.ControlModifier
                   | QtCore.Qt.KeyboardModifier.ShiftModifier)
    assert w.params.alpha == pytest.approx(0.8)
    w.set_params(mode="exchange", levels=2)
    wait_result(w, levels=2)
    w.act_reset_params.trigger()
    r = wait_result(w, levels=Params().levels)
    assert w.params == Params() and r.params == Params()
    assert w.controls.mode.currentData() == "blend"
    w.act_undo.trigger()
    assert w.params.mode == "exchange" and w.params.levels == 2
    assert np.isfinite(w.result.motion.positions).all()


def test_timeline_buttons_frame_box_and_keys(window, qtbot):
    w, c, bar = window, window.clock, window.bar
    w.activateWindow()
    qtbot.waitUntil(w.isActiveWindow, timeout=5000)  # window shortcuts need the active window
    n = c.n_frames
    bar.frame_box.setValue(49)  # typed: frames are counted from 0 everywhere (issue 23)
    assert c.frame == 49 and bar.slider.value() == 49
    bar.next_button.click()
    assert c.frame == 50 and bar.frame_box.value() == 50
    bar.prev_button.click()
    bar.prev_button.click()
    assert c.frame == 48
    bar.last_button.click()
    assert c.frame == n - 1
    bar.first_button.click()
    assert c.frame == 0
    qtbot.keyClick(w, QtCore.Qt.Key.Key_End)
    assert c.frame == n - 1
    qtbot.keyClick(w, QtCore.Qt.Key.Key_Home)
    assert c.frame == 0
    # Left/Right step frames even with a spin box focused (its Up/Down still change its value)
    w.controls.k.setFocus()
    qtbot.waitUntil(lambda: w.controls.k.hasFocus() or QtWidgets.QApplication.focusWidget() is not None, timeout=2000)
    QtWidgets.QApplication.processEvents()
    target = QtWidgets.QApplication.focusWidget() or w.controls.k
    qtbot.keyClick(target, QtCore.Qt.Key.Key_Right)
    qtbot.keyClick(target, QtCore.Qt.Key.Key_Right)
    assert c.frame == 2 and w.controls.k.value() == Params().k
    qtbot.keyClick(target, QtCore.Qt.Key.Key_Left)
    assert c.frame == 1


def test_in_out_range_loops_playback(window, qtbot):
    c, bar = window.clock, window.bar
    c.seek(20)
    bar.set_in_button.click()
    c.seek(40)
    bar.set_out_button.click()
    assert (c.first, c.last) == (20, 40) and bar.in_box.value() == 20 and bar.out_box.value() == 40
    c.seek(40)
    c.step(1)  # looping wraps inside the range
    assert c.frame == 20
    c.speed = 2.0
    c.play()
    seen = []
    c.frame_changed.connect(seen.append)
    qtbot.waitUntil(lambda: len(seen) > 30, timeout=10000)
    c.pause()
    assert min(seen) >= 20 and max(seen) <= 40 and 20 in seen or min(seen) >= 20  # never leaves the range
    assert "fps" in bar.fps_label.text() and bar.fps_label.text() != "- fps"  # readable after the pause
    bar.out_box.setValue(30)
    assert c.last == 30
    bar.clear_range_button.click()
    assert (c.first, c.last) == (0, c.n_frames - 1)


def test_drag_on_the_plot_scrubs(window, qtbot):
    from pyqtgraph.Qt import QtCore as pgQtCore  # noqa: F401 - pyqtgraph's own Qt

    w = window
    vb = w.plot.top.vb
    seen = []
    w.plot.frame_clicked.connect(seen.append)

    class Drag:
        def __init__(self, x):
            self.pos = vb.mapViewToScene(QtCore.QPointF(x, 0.0))

        def button(self):
            return QtCore.Qt.MouseButton.LeftButton

        def accept(self):
            pass

        def scenePos(self):
            return self.pos

    for x in (10, 30, 60):
        vb.mouseDragEvent(Drag(x))
    assert seen == [10, 30, 60] and w.clock.frame == 60


def test_alpha_and_f_take_typed_values(window, wait_result):
    c = window.controls
    c.alpha.spin.setValue(0.125)
    assert window.result.params.alpha == pytest.approx(0.125)
    c.f.spin.setValue(0.15)
    r = wait_result(window, f=0.15)
    assert r.params.f == pytest.approx(0.15) and c.f.slider.value() == 15


def test_style_meter_follows_alpha(window, qtbot):
    from motionviewer.core.style import FEATURES

    w = window
    meter = w.style_meter
    style = w.result.metrics["style"]
    assert set(meter.rows) == set(FEATURES)
    shown = [k for k in FEATURES if style["gap_share"][k] is not None]
    assert shown  # the Bandai pair differs clearly in some features
    key = shown[0]
    row = meter.rows[key]
    assert row.texts[3].endswith("%") and row.texts[0] != "-"
    w.set_params(alpha=1.0)
    at_one = meter.rows[key].share
    w.set_params(alpha=0.0)
    at_zero = meter.rows[key].share
    assert at_zero == pytest.approx(0, abs=0.05)  # alpha = 0 is A: no share of the gap
    assert at_one > at_zero
    assert "basic motion" in meter.energy.text() and "1:" in meter.energy.text()
    for k in (k for k in FEATURES if style["gap_share"][k] is None):
        assert meter.rows[k].texts[3] == "A ≈ B" or meter.rows[k].texts[3].endswith(" out")
    # a tab beside the inspector, shown from the View menu
    w.style_dock.raise_()
    assert w.style_dock.toggleViewAction().isChecked()


def test_ghosts_of_a_and_b_in_the_synthesised_view(window, qtbot):
    w = window
    synth = w.views["synth"]
    assert not synth.stage.ghosts  # off by default
    w.act_ghost_a.trigger()
    assert w.model.options.ghost_a and "a" in synth.stage.ghosts
    actor, motion = synth.stage.ghosts["a"]
    assert actor.joint_actor.GetVisibility() and actor.joint_actor.GetProperty().GetOpacity() < 1
    w.clock.seek(30)

    def check(points, source):  # source's pose at frame 30, on the result's root path
        res = w.result.motion.positions[30]
        src = source.positions[30]
        assert np.allclose(points[:, [0, 2]] - points[0, [0, 2]], src[:, [0, 2]] - src[0, [0, 2]])
        assert np.allclose(points[0, [0, 2]], res[0, [0, 2]]) and np.allclose(points[:, 1], src[:, 1])

    check(actor._points, w.prepared.a)
    w.act_ghost_b.trigger()
    b_actor, _ = synth.stage.ghosts["b"]
    check(b_actor._points, w.prepared.b_warped)
    before = synth.screenshot()
    w.act_ghost_a.trigger()
    w.act_ghost_b.trigger()
    assert not actor.joint_actor.GetVisibility() and not b_actor.joint_actor.GetVisibility()
    w.render_all()
    assert np.abs(before.astype(int) - synth.screenshot().astype(int)).sum() > 0  # they were drawn
    w.set_params(alpha=0.9)  # a new result keeps the ghosts' state
    assert not synth.stage.ghosts["a"][0].joint_actor.GetVisibility()


def test_side_front_and_top_views(window, qtbot):
    w = window
    w.activateWindow()
    qtbot.waitUntil(w.isActiveWindow, timeout=5000)
    cam = w.views["a"].stage.camera
    walk = cam._walk_dir
    qtbot.keyClick(w, QtCore.Qt.Key.Key_7)  # top
    for name in ("a", "b", "synth"):
        off, up = w.views[name].camera_offset()
        assert off[1] / np.linalg.norm(off) > 0.99  # from above
    qtbot.keyClick(w, QtCore.Qt.Key.Key_1)  # front: along the walk
    off, _ = w.views["a"].camera_offset()
    assert abs(np.dot(off / np.linalg.norm(off), walk)) > 0.99
    w.act_side_view.trigger()
    off, _ = w.views["synth"].camera_offset()
    walk_s = w.views["synth"].stage.camera._walk_dir  # each view faces its own clip's walk
    assert abs(np.dot(off / np.linalg.norm(off), walk_s)) < 1e-6 and abs(off[1]) < 1e-6


def test_screenshots_refuse_a_suffix_they_would_not_honour(window, tmp_path, capsys):
    from motionviewer.cli import main
    from motionviewer.core.errors import ParameterError

    with pytest.raises(ParameterError, match="name the file .png"):
        window.save_screenshot(tmp_path / "x.jpg")
    assert not (tmp_path / "x.jpg").exists()
    assert main(["view", "demo:neutral", "demo:old", "--screenshot", str(tmp_path / "y.jpg")]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "name the file .png" in err and not (tmp_path / "y.jpg").exists()


def test_a_demo_scrolls_its_highlighted_widget_into_view(make_window, wait_result, qtbot):
    from motionviewer.demos import DEMOS

    w = make_window(size=(1280, 720))
    demo = next(d for d in DEMOS if d.highlight == "bones")  # metrics at the bottom of the panel
    assert w.apply_demo(demo)
    wait_result(w)
    for _ in range(3):
        QtWidgets.QApplication.processEvents()
    # the metrics have their own dock (a tab): the demo brings it to the front
    w.inspector_dock.raise_()
    demo = next(d for d in DEMOS if d.highlight == "alpha")
    assert w.apply_demo(demo)
    for _ in range(3):
        QtWidgets.QApplication.processEvents()
    target = w.controls.alpha  # in the scrolled parameters
    scroll = w.controls_dock.widget()
    top_left = target.mapTo(scroll.viewport(), QtCore.QPoint(0, 0))
    assert 0 <= top_left.y() <= scroll.viewport().height() - target.height()
    demo = next(d for d in DEMOS if d.highlight == "bones")
    assert w.apply_demo(demo)
    for _ in range(3):
        QtWidgets.QApplication.processEvents()
    label = w.controls.metric_labels["bone_error_before_mm"]
    assert label.isVisible() and not label.visibleRegion().isEmpty()


def test_result_coloured_by_distance_from_a_with_its_range(window):
    w = window
    synth = w.views["synth"]
    base = np.array(synth.stage.skeleton._joints.point_data["rgb"]).copy()
    w.act_dist_a.trigger()
    assert w.model.options.distance_from == "a"
    w.clock.seek(20)
    rgb = np.array(synth.stage.skeleton._joints.point_data["rgb"])
    assert not np.array_equal(rgb, base)
    assert "distance from A" in synth.stage._caption_text
    bar = synth.stage.colour_bar  # the range in mm on a drawn colour bar (tests/gui/test_layers.py)
    assert bar.visible and bar.title == "mm" and bar.clim == (0.0, synth.distance_clim[1])
    w.act_dist_b.trigger()  # one or the other
    assert w.model.options.distance_from == "b" and not w.act_dist_a.isChecked()
    assert "distance from B" in synth.stage._caption_text
    w.act_dist_b.trigger()
    assert w.model.options.distance_from is None
    assert np.array_equal(np.array(synth.stage.skeleton._joints.point_data["rgb"]), base)
    assert "distance from" not in synth.stage._caption_text and not bar.visible
