"""Issue 12: the layer list (show/hide, opacity, colour per skeleton), the distance colour bar
in mm, and both kept in the settings; under Xvfb on real clips."""

from __future__ import annotations

import numpy as np
import pytest
from qtpy import QtCore, QtGui, QtWidgets

from motionviewer import viewer as vm
from motionviewer.render.skeleton import values_to_rgb

pytestmark = pytest.mark.timeout(240)


def _settle(n=4):
    for _ in range(n):
        QtWidgets.QApplication.processEvents()


@pytest.fixture
def window(wait_result, make_window, bandai_normal, bandai_old):
    w = make_window(str(bandai_normal), str(bandai_old))
    wait_result(w)
    w.clock.seek(40)
    return w


def _rgb(actor):
    return np.array(actor._joints.point_data["rgb"])


def test_a_row_per_skeleton_hides_fades_and_colours_it(window, monkeypatch):
    w = window
    rows = w.layer_list.rows
    assert list(rows) == list(vm.LAYER_NAMES)
    synth = w.views["synth"]
    skel = synth.stage.skeleton
    before = synth.screenshot()
    rows["synth"].check.click()  # hide the result
    assert not w.model.options.layer("synth").visible and not skel.visible
    assert not any(t.actor.GetVisibility() for t in synth.stage.trails)  # its trails with it
    w.render_all()
    assert np.abs(before.astype(int) - synth.screenshot().astype(int)).sum() > 0
    rows["synth"].check.click()
    assert skel.visible and all(t.actor.GetVisibility() for t in synth.stage.trails)
    rows["synth"].slider.setValue(40)  # opacity: slider and spin box are one value
    assert skel.opacity == pytest.approx(0.4) and rows["synth"].spin.value() == 40
    rows["synth"].spin.setValue(70)
    assert skel.opacity == pytest.approx(0.7) and rows["synth"].slider.value() == 70
    monkeypatch.setattr(QtWidgets.QColorDialog, "getColor", staticmethod(lambda *a, **k: QtGui.QColor(10, 200, 30)))
    rows["synth"].swatch.click()
    assert w.model.options.layer("synth").color == (10, 200, 30)
    assert (_rgb(skel) == (10, 200, 30)).all()
    assert "rgb(10, 200, 30)" in rows["synth"].swatch.styleSheet()
    rows["synth"].swatch.customContextMenuRequested.emit(QtCore.QPoint(1, 1))  # right-click: default
    assert w.model.options.layer("synth").color is None and not (_rgb(skel) == (10, 200, 30)).all()
    assert w.model.options.layer("synth").opacity == 1.0 and skel.opacity == 1.0
    # cancelling the colour dialog changes nothing
    monkeypatch.setattr(QtWidgets.QColorDialog, "getColor", staticmethod(lambda *a, **k: QtGui.QColor()))
    rows["a"].swatch.click()
    assert w.model.options.layer("a").color is None
    # A and B in their own viewports
    rows["b"].check.click()
    assert not w.views["b"].stage.skeleton.visible and w.views["a"].stage.skeleton.visible


def test_ghost_rows_are_the_view_menus_ghosts(window):
    w = window
    rows, stage = w.layer_list.rows, w.views["synth"].stage
    assert not rows["ghost_a"].check.isChecked()
    w.act_ghost_a.trigger()  # the menu checks the row
    assert rows["ghost_a"].check.isChecked()
    actor = stage.ghosts["a"][0]
    assert actor.visible and actor.opacity == pytest.approx(0.3)
    assert (_rgb(actor) == vm.GHOST_COLORS["ghost_a"]).all()
    rows["ghost_b"].check.click()  # the row checks the menu
    assert w.act_ghost_b.isChecked() and w.model.options.ghost_b and stage.ghosts["b"][0].visible
    rows["ghost_a"].spin.setValue(80)
    assert actor.opacity == pytest.approx(0.8)
    w.set_params(alpha=0.9)  # a new result keeps the layers' looks
    assert stage.ghosts["a"][0].opacity == pytest.approx(0.8) and stage.ghosts["b"][0].visible
    rows["ghost_a"].check.click()
    assert not actor.visible and not w.act_ghost_a.isChecked()


def test_distance_colour_bar_in_mm_follows_alpha(window):
    w = window
    synth = w.views["synth"]
    w.act_dist_a.trigger()
    bar = synth.stage.colour_bar
    assert bar.visible and bar.title == "mm"
    d = w.model.joint_distances_mm("a")
    top = bar.clim[1]
    assert bar.clim[0] == 0 and top >= np.percentile(d, 95) and top < 2 * np.percentile(d, 95) + 1
    labels = bar.labels()
    steps = np.diff(labels)
    assert 3 <= len(labels) <= 6 and np.allclose(steps, steps[0])
    assert all(float(v).is_integer() or v * 4 == round(v * 4) for v in labels)  # round numbers
    # the joints' colours are the bar's: the joint farthest from A at this frame is the brightest
    f = synth.stage.frame
    expected = values_to_rgb(d[f], cmap="distance", clim=bar.clim)
    assert (_rgb(synth.stage.skeleton) == expected).all()
    # drawn: the bar's brightest colour is on screen in the viewport's right part
    img = synth.screenshot()
    right = img[:, int(img.shape[1] * 0.8):].reshape(-1, 3).astype(int)
    top_colour = tuple(int(c) for c in values_to_rgb([1.0], cmap="distance", clim=(0, 1))[0])
    assert (np.abs(right - top_colour).sum(axis=1) < 30).sum() > 20
    w.set_params(alpha=0.0)  # live: at alpha 0 the result is A, the bar shrinks to its floor of a few mm
    assert bar.clim == (0.0, vm.nice_ceiling([0.0])[0]) and bar.clim[1] >= vm.DISTANCE_FLOOR_MM
    w.set_params(alpha=1.0)
    assert bar.clim[1] > top
    w.act_dist_b.trigger()
    assert bar.visible and "distance from B" in synth.stage._caption_text
    w.act_dist_b.trigger()
    assert not bar.visible


def test_layers_ghosts_and_colouring_are_kept_in_the_settings(make_window, wait_result):
    w = make_window("demo:neutral", "demo:limp-left")
    wait_result(w)
    w.model.set_options(ghost_b=True, distance_from="a", trails=False)
    w.model.set_layer("ghost_b", opacity=0.55, color=(200, 30, 200))
    w.model.set_layer("a", visible=False)
    saved = w.model.options
    w.close()
    w2 = make_window("demo:neutral", "demo:limp-left")
    wait_result(w2)
    assert w2.model.options == saved
    assert w2.act_ghost_b.isChecked() and w2.act_dist_a.isChecked() and not w2.act_trails.isChecked()
    row = w2.layer_list.rows["ghost_b"]
    assert row.check.isChecked() and row.spin.value() == 55 and "rgb(200, 30, 200)" in row.swatch.styleSheet()
    assert not w2.layer_list.rows["a"].check.isChecked() and not w2.views["a"].stage.skeleton.visible
    ghost = w2.views["synth"].stage.ghosts["b"][0]
    assert ghost.visible and ghost.opacity == pytest.approx(0.55)
    assert w2.views["synth"].stage.colour_bar.visible


def test_unreadable_saved_view_options_fall_back_to_defaults(make_window, settings_path):
    settings_path.write_text('[General]\nview_options="{\\"ghost_a\\": 3, \\"layers\\": {\\"synth\\": '
                             '{\\"opacity\\": 7}, \\"b\\": {\\"color\\": [1, 2, 3]}}}"\n')
    w = make_window(size=None)
    o = w.model.options
    assert not o.ghost_a and o.layer("synth").opacity == 1.0 and o.layer("b").color == (1, 2, 3)
