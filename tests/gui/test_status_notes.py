"""The viewer's status bar keeps the notes a user would otherwise not see (issue 24): the slow numpy
path where the compiled kernels are not built, and solver auto's switch to IHT above k = 12."""

from __future__ import annotations

import pytest

pytestmark = pytest.mark.timeout(240)


def test_status_bar_says_the_slow_path_and_the_solver_switch(make_window, wait_result, monkeypatch):
    from motionviewer.core import kernels
    from motionviewer.gui.app import DEMO_PAIR

    w = make_window(*DEMO_PAIR)
    wait_result(w)
    assert not kernels.missing() and w.status_note.isHidden()  # built here: nothing to say at k = 10
    w.model.update(k=13)
    wait_result(w, k=13)
    assert "k 13 > 12: solver auto runs the paper's IHT" in w.status_note.text()
    assert "2^k subsets" in w.status_note.toolTip() and not w.status_note.isHidden()
    monkeypatch.setattr(kernels, "_missing", ("_dtw", "_sparse"))  # as an install without a compiler
    w.model.update(k=12)
    wait_result(w, k=12)
    assert w.status_note.text().startswith("slow path: compiled kernels not built") and "IHT" not in w.status_note.text()
    assert "pip install --force-reinstall" in w.status_note.toolTip()
