"""Issue 23: the viewer as a teacher needs it (demos that show what they say, undo per edit,
an honest style meter, one frame numbering, readable colours, the layout at 1280 x 720)."""

from __future__ import annotations

import re

import pytest
from qtpy import QtCore, QtWidgets

from motionviewer.demos import DEMOS


def _settle(n=6):
    for _ in range(n):
        QtWidgets.QApplication.processEvents()


@pytest.fixture
def window(make_window, wait_result):
    w = make_window("demo:neutral", "demo:limp-left", size=(1280, 720))
    wait_result(w)
    return w


# -- undo: one step per edit -----------------------------------------------------------------
def test_a_drag_is_one_undo_step_and_a_second_drag_another(window):
    w, slider = window, window.controls.alpha.slider
    start = w.params.alpha
    for drag in ((60, 65, 70), (80, 85)):
        slider.setSliderDown(True)  # what a press on the handle does
        slider.sliderPressed.emit()
        for v in drag:
            slider.setValue(v)
        slider.setSliderDown(False)
    assert w.params.alpha == pytest.approx(0.85)
    assert w.model.undo() and w.params.alpha == pytest.approx(0.70)  # the second drag, whole
    assert w.model.undo() and w.params.alpha == pytest.approx(start)
    assert slider.value() == round(start * 100)


def test_spin_steps_merge_until_a_pause_and_a_typed_value_is_its_own(window, qtbot, monkeypatch):
    from motionviewer.gui import controls

    w = window
    spin = w.controls.alpha.spin
    start = w.params.alpha
    clock = [1000.0]
    monkeypatch.setattr(controls.time, "monotonic", lambda: clock[0])
    for _ in range(3):  # three clicks on the arrow in quick succession: one edit
        spin.stepBy(1)
        clock[0] += 0.1
    after_run = w.params.alpha
    assert after_run == pytest.approx(start + 0.03)
    clock[0] += 2 * controls.PAUSE_S  # a pause
    spin.stepBy(1)  # a step after the pause: an edit of its own
    spin.lineEdit().setText("0.200")  # a typed value: another
    qtbot.keyClick(spin.lineEdit(), QtCore.Qt.Key.Key_Return)
    assert w.params.alpha == pytest.approx(0.2)
    assert w.model.undo() and w.params.alpha == pytest.approx(after_run + 0.01)
    assert w.model.undo() and w.params.alpha == pytest.approx(after_run)
    assert w.model.undo() and w.params.alpha == pytest.approx(start)


def test_integer_spin_box_steps_and_typed_values_are_separate_edits(window, wait_result, monkeypatch):
    from motionviewer.gui import controls

    w = window
    levels = w.controls.levels
    clock = [50.0]
    monkeypatch.setattr(controls.time, "monotonic", lambda: clock[0])
    start = w.params.levels
    levels.stepBy(1)
    clock[0] += 0.2
    levels.stepBy(1)  # the same run
    wait_result(w, levels=start + 2)
    clock[0] += 1.0
    levels.stepBy(-1)  # after a pause
    wait_result(w, levels=start + 1)
    assert w.model.undo() and w.params.levels == start + 2
    assert w.model.undo() and w.params.levels == start
