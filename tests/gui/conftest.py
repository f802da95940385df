"""Fixtures for the viewer tests: a window on real clips with settings in a temporary file,
torn down in the order that does not crash (DESIGN.md "Headless"), and a check that every
plotter is closed afterwards."""

from __future__ import annotations

import pytest


@pytest.fixture
def settings_path(tmp_path, monkeypatch):
    """An INI file the window's QSettings use instead of the user's."""
    path = tmp_path / "settings.ini"
    monkeypatch.setenv("MOTIONVIEWER_SETTINGS", str(path))
    return path


@pytest.fixture
def make_window(qapp, settings_path):
    """Factory of main windows; every one is closed (plotters first) at teardown."""
    import pyvista as pv

    from motionviewer.gui.app import teardown
    from motionviewer.gui.main_window import MainWindow

    made = []

    def make(a=None, b=None, show=True, size=(1280, 800), **kwargs):
        w = MainWindow(**kwargs)
        made.append(w)
        if size is not None:
            w.resize(*size)
        if show:
            w.show()
            qapp.processEvents()
        if a is not None:
            assert w.open_pair(a, b, report=False)
        return w

    yield make
    for w in made:
        teardown(w)
    open_plotters = [p for p in pv.plotting.plotter._ALL_PLOTTERS.values() if not getattr(p, "_closed", True)]
    assert not open_plotters, f"{len(open_plotters)} plotters left open"


@pytest.fixture
def dialogs(monkeypatch):
    """Record QMessageBox.critical calls (title, text) instead of blocking on a modal dialog."""
    from qtpy import QtWidgets

    seen = []
    monkeypatch.setattr(QtWidgets.QMessageBox, "critical",
                        staticmethod(lambda parent, title, text, *a, **k: seen.append((title, text))))
    return seen


@pytest.fixture
def wait_result(qtbot):
    """``wait_result(window, **expected)``: wait until the worker is idle and the shown result
    has the ``expected`` parameters; returns the result."""
    return lambda window, timeout=60000, **expected: _wait_result(qtbot, window, timeout, **expected)


def _wait_result(qtbot, window, timeout=60000, **expected):
    def done():
        r = window.result
        assert not window.worker.busy
        assert r is not None
        for k, v in expected.items():
            assert getattr(r.params, k) == v

    qtbot.waitUntil(done, timeout=timeout)
    return window.result
