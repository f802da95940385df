"""The style panel (issue 26, item 2): the style's basic motions, a tick per level to carry it,
the k plot, and the inspector's *style (B - A)* choice; under Xvfb on the demo pair and on real
motion capture, every number checked against core's own Session."""

from __future__ import annotations

import numpy as np
import pytest
from qtpy import QtCore, QtWidgets

from motionviewer import viewer as vm
from motionviewer.core.difference import CANCEL_LIMIT
from motionviewer.core.pipeline import Params, Session
from motionviewer.gui.inspector import joint_values
from motionviewer.gui.style_meter import LABELS
from motionviewer.gui.style_panel import bones_text, features_text, share_text
from motionviewer.render import values_to_rgb
from motionviewer.sources import open_motion

pytestmark = pytest.mark.timeout(240)


def _settle(n=3):
    for _ in range(n):
        QtWidgets.QApplication.processEvents()


def _click(qtbot, box):
    """Click a check box on its indicator, as a user does (its middle may be past its text)."""
    assert box.isVisible()
    qtbot.mouseClick(box, QtCore.Qt.MouseButton.LeftButton, pos=QtCore.QPoint(8, box.height() // 2))


def _wait_curve(qtbot, w):
    qtbot.waitUntil(lambda: w.model.curve is not None and w.style_panel.curve is w.model.curve, timeout=60000)
    return w.model.curve


@pytest.fixture
def window(wait_result, make_window):
    w = make_window("demo:neutral", "demo:limp-left", size=(1280, 720))
    wait_result(w)
    w.style_panel_dock.raise_()  # its tab in front, as a user clicks it
    _settle()
    return w


def test_panel_lists_one_row_per_basic_motion_with_cores_numbers(window, wait_result):
    w = window
    panel, r = w.style_panel, w.result
    block = r.metrics["style_components"]
    assert panel.tree.topLevelItemCount() == len(panel.boxes) == r.params.levels == len(block["levels"])
    for i, row in enumerate(block["levels"]):
        item = panel.tree.topLevelItem(i)
        assert item.text(1) == share_text(row["energy_share"])
        assert item.text(2) == features_text(row["feature_shares"])
        assert item.childCount() == len(row["components"])
        assert item.child(0).text(2) == bones_text(row["components"][0]["joints"], short=True)
    assert all(b.isChecked() and b.isEnabled() for b in panel.boxes)
    assert f"{100 * block['captured']:.1f}%" in panel.summary.text()
    # fewer basic motions: as many rows, and carry back to all of them
    w.set_params(levels=3)
    wait_result(w, levels=3)
    assert panel.tree.topLevelItemCount() == len(panel.boxes) == 3
    assert w.params.carry == "all"


def test_a_tick_carries_a_level_reruns_the_blend_only_and_undo_restores_it(window, qtbot):
    w = window
    before = w.result
    d0 = before.metrics["distance_to_a_mm"]
    stages = []
    w.model.subscribe(lambda e: stages.append(e.stages), vm.ParamsChanged)
    box = w.style_panel.boxes[0]
    _click(qtbot, box)  # untick basic motion 1, as a user would
    r = w.result
    assert w.params.carry == "2,3,4,5,6,7" and r.params.carried == (2, 3, 4, 5, 6, 7)
    assert stages[-1] == frozenset({"blend", "alpha"})  # no decomposition re-ran
    assert r.basic_motions is before.basic_motions
    # the result moved toward A (the largest basic motion is no longer carried), as core computes it
    assert abs(r.metrics["distance_to_a_mm"] - d0) > 2.0
    s = Session(open_motion("demo:neutral"), open_motion("demo:limp-left"))
    assert np.allclose(r.motion.positions, s.synthesize(r.params).motion.positions)
    assert "carry 2,3,4,5,6,7" in w.views["synth"].stage._caption_text
    # a second tick is a step of its own
    _click(qtbot, w.style_panel.boxes[1])
    assert w.params.carry == "3,4,5,6,7"
    w.model.undo()
    assert w.params.carry == "2,3,4,5,6,7" and w.style_panel.boxes[1].isChecked()
    w.model.undo()
    assert w.params.carry == "all" and box.isChecked()
    assert w.result.metrics["distance_to_a_mm"] == pytest.approx(d0)


def test_exchange_mode_is_one_case_of_the_ticks(window, qtbot):
    w = window
    panel = w.style_panel
    w.set_params(mode="exchange", level=2)
    assert [b.isChecked() for b in panel.boxes] == [i == 2 for i in range(1, 8)]
    assert not any(b.isEnabled() for b in panel.boxes)
    assert panel.exchange.isVisible() and "basic motion 2 alone" in panel.exchange.text()
    assert w.result.metrics["style_components"]["carried"] == [2]
    # the exchange of 2 is the blend carrying 2 alone (at the same alpha)
    exchanged = w.result.motion.positions
    w.set_params(mode="blend")
    assert all(b.isEnabled() for b in panel.boxes) and not panel.exchange.isVisible()
    w.set_params(alpha=1.0, carry="2")
    assert np.allclose(w.result.motion.positions, exchanged)


def test_k_plot_has_one_point_per_k_from_cores_decompositions(window, qtbot, wait_result):
    w = window
    curve = _wait_curve(qtbot, w)
    x, y = w.style_panel.energy_curve.getData()
    assert list(x) == list(vm.CURVE_KS) and len(y) == len(vm.CURVE_KS)
    xf, yf = w.style_panel.feature_curve.getData()
    assert len(xf) == len(vm.CURVE_KS)
    s = Session(open_motion("demo:neutral"), open_motion("demo:limp-left"))
    for kk, share in zip(vm.CURVE_KS, y):
        assert share == pytest.approx(100 * s.style_difference(Params(k=kk)).captured())
    assert curve.captured[0] < curve.captured[-1]  # more components reproduce more of the style
    assert w.style_panel.k_line.value() == w.params.k and w.style_panel.k_line.isVisible()
    # another k: no new plot (cached per pair and f, levels), the mark moves
    w.set_params(k=2)
    wait_result(w, k=2)
    assert w.model.curve is curve and w.style_panel.k_line.value() == 2
    # another f: a new plot
    w.set_params(f=0.6)
    wait_result(w, f=0.6)
    new = _wait_curve(qtbot, w)
    assert new is not curve and new.key.f == 0.6
    assert w.style_panel.energy_curve.getData()[1][0] == pytest.approx(100 * new.captured[0])


def test_selecting_a_level_lights_its_bones_on_the_result(window, qtbot):
    w = window
    panel = w.style_panel
    stage = w.views["synth"].stage
    rgb = lambda: np.array(stage.skeleton._joints.point_data["rgb"])  # noqa: E731
    plain = rgb()
    panel.tree.setCurrentItem(panel.tree.topLevelItem(0))
    st = w.model.inspector
    assert st.enabled and st.clip == "style" and st.level == 1 and st.component is None
    assert w.inspector.view_name == "style" and w.inspector.lit_synth
    bm = w.model.style_basic_motions()
    names = w.result.prepared.joint_names
    values = joint_values(bm, names, 0, None, stage.motion.joint_names, 10.0, True)
    assert np.array_equal(rgb(), values_to_rgb(values, clim=(-0.5 * values.max(), values.max())))
    # the brightest bones are ones core says this basic motion moves
    lit = [stage.motion.joint_names[i] for i in np.argsort(-values)[:2]]
    assert set(lit) <= set(w.result.metrics["style_components"]["levels"][0]["joints"])
    assert "moves" in panel.details.text()
    # the inspector's weights are the style's, over A's frames
    _, y = w.inspector.curve.getData()
    assert np.allclose(y, np.asarray(bm.levels[0].W).sum(1))
    # an alpha change keeps the bones lit (the layer's colours are drawn, then the lighting again)
    w.set_params(alpha=0.8)
    assert w.inspector.lit_synth and panel.tree.currentItem() is panel.tree.topLevelItem(0)
    assert np.array_equal(rgb(), values_to_rgb(values, clim=(-0.5 * values.max(), values.max())))
    # the distance colouring takes the result over, and gives the lit bones back when it is off
    w.model.set_options(distance_from="a")
    assert not w.inspector.lit_synth
    w.model.set_options(distance_from=None)
    assert w.inspector.lit_synth
    assert np.array_equal(rgb(), values_to_rgb(values, clim=(-0.5 * values.max(), values.max())))
    # back to clip A in the inspector: the result gets its own colours back, the selection clears
    w.inspector.clip.setCurrentIndex(w.inspector.clip.findData("a"))
    assert not w.inspector.lit_synth and panel.tree.currentItem() is None
    assert np.array_equal(rgb(), plain)


def test_inspector_style_choice_is_off_for_forms_without_basic_motions_of_the_style(window, wait_result):
    w = window
    ins = w.inspector
    item = ins.clip.model().item(ins.clip.findData("style"))
    assert item.isEnabled()
    ins.clip.setCurrentIndex(ins.clip.findData("style"))
    w.set_params(synthesis="interpolate")
    wait_result(w, synthesis="interpolate")
    assert not item.isEnabled() and ins.view_name == "a"
    assert w.style_panel.tree.topLevelItemCount() == 0 and "interpolate" in w.style_panel.summary.text()
    assert w.model.curve is None


def test_a_cancelling_block_is_said_in_the_panel_and_the_status_bar(window):
    """Core's block where its components cancel (the defaults keep out of that region, and a
    pair that cancels depends on the decomposition's version: the block is core's own, marked)."""
    import dataclasses

    from motionviewer.gui import style_panel

    w = window
    block = dict(w.result.metrics["style_components"], cancelling=True, cancellation=23.3,
                 note="the components cancel each other (their energies add up to 23.3x the energy of their sum, "
                      "over 3x): single components and levels mean little here; lower k or levels")
    r = dataclasses.replace(w.result, metrics=dict(w.result.metrics, style_components=block))
    style_panel._on_result(w, w.style_panel, vm.ResultReady(r, "", False, False))
    assert w.style_panel.note.isVisible() and w.style_panel.note.text() == block["note"]
    assert "cancel each other" in w.statusBar().currentMessage()
    style_panel._on_result(w, w.style_panel, vm.ResultReady(w.result, "", False, False))
    assert not w.style_panel.note.isVisible()


def test_cancelling_components_are_said_in_the_panel_and_the_status_bar(make_window, wait_result):
    # the built-in happy/sad pair at the defaults: the first level's components cancel at every start
    # (5.8-11x) and no fit with fewer components comes within 10% of its input (docs/method.md)
    params = Params()
    cancelling = Session(open_motion("demo:happy"), open_motion("demo:sad")).style_components(params)
    assert cancelling["cancelling"] and cancelling["cancellation"] > CANCEL_LIMIT
    w = make_window()
    assert w.open_pair("demo:happy", "demo:sad", params, report=False)
    wait_result(w)
    assert w.style_panel.note.isVisible() and w.style_panel.note.text() == cancelling["note"]
    assert "cancel each other" in w.statusBar().currentMessage()


def test_model_rules_without_a_window():
    m = vm.ViewerModel()
    assert m.open_pair("demo:neutral", "demo:limp-left")
    assert m.curve is not None and len(m.curve.ks) == len(vm.CURVE_KS)  # computed at once without a worker
    assert m.set_carry(3, False) and m.params.carry == "1,2,4,5,6,7"
    m.update(levels=4)
    assert m.params.carry == "all" and m.params.carried == (1, 2, 3, 4)
    m.update(mode="exchange", level=2)
    assert m.params.carried == (2,)
    assert not m.set_carry(1, True)  # exchange mode carries its level alone
    assert m.params.carried == (2,)


def test_bones_and_features_read_as_words():
    assert bones_text(["hips", "l_knee", "r_knee", "l_ankle"]) == "pelvis (height and step), knees, left ankle"
    assert features_text({"knee_range_l": 0.96, "pelvis_bob": -0.2, "arm_swing": None, "step_width": 0.1}) == \
        f"{LABELS['knee_range_l']} 96%, {LABELS['pelvis_bob']} -20%"
    assert [share_text(s) for s in (0.827, 0.003, 0.0)] == ["83%", "0.3%", "0%"]
