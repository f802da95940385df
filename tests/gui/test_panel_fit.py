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
    w.set_params(feet="lock")  # step 1 (a blend-only change)
    spin = w.controls.alpha.spin
    _type(qtbot, spin, "0.7")  # step 2, typed in the box that keeps the focus
    assert w.params.alpha == pytest.approx(0.7) and spin.hasFocus()
    ctrl_z = QtCore.Qt.KeyboardModifier.ControlModifier
    qtbot.keyClick(spin, QtCore.Qt.Key.Key_Z, ctrl_z)
    # the parameter went back (a step of the history, redo possible), and the box shows it
    assert w.params.alpha == pytest.approx(0.5) and w.model.can_redo
    assert spin.value() == pytest.approx(0.5) and spin.hasFocus()
    qtbot.keyClick(spin.lineEdit(), QtCore.Qt.Key.Key_Z, ctrl_z)  # the box's line edit: the same
    assert w.params.feet == "floor"  # the box's text has no such history: this is the window's undo
    qtbot.keyClick(spin, QtCore.Qt.Key.Key_Z, ctrl_z | QtCore.Qt.KeyboardModifier.ShiftModifier)
    assert w.params.feet == "lock" and w.params.alpha == pytest.approx(0.5)
    qtbot.keyClick(spin, QtCore.Qt.Key.Key_Y, ctrl_z)
    assert w.params.alpha == pytest.approx(0.7) and spin.value() == pytest.approx(0.7)
    # nothing left to redo: the key does nothing, it does not fall through to the box's text
    qtbot.keyClick(spin, QtCore.Qt.Key.Key_Y, ctrl_z)
    assert w.params.alpha == pytest.approx(0.7) and spin.text().startswith("0.7")
