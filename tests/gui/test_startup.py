"""Issue 12, item 7: the viewer paints a splash before the 3D imports and the viewports, and the
main window replaces it (the start-up's times are measured by benchmarks/startup.py, not here)."""

from __future__ import annotations

import pytest


@pytest.fixture
def startup_log(tmp_path, monkeypatch):
    path = tmp_path / "startup.log"
    monkeypatch.setenv("MOTIONVIEWER_STARTUP_LOG", str(path))
    return path


def _events(path):
    return [line.split()[0] for line in path.read_text().splitlines()]


def test_splash_is_painted_before_the_viewports_exist_and_gives_way_to_them(qapp, settings_path, startup_log):
    from motionviewer.gui.app import boot_window, teardown

    window, splash = boot_window(qapp, size=(1280, 720), restore=False)
    try:
        assert splash.painted_before_window  # painted while the window did not exist yet
        assert splash.steps[:2] == ["loading the 3D engine (pyvista, VTK)...", "building the viewports..."]
        assert not splash.isVisible()
        assert window.isVisible()
        assert set(window.views) == {"a", "b", "synth"}
        assert window.grid.plotter is not None
        # the log a benchmark reads: the splash's paint first, then the window's
        assert _events(startup_log) == ["first_paint", "imported", "built", "live", "plots"]
        # the 2D plots, left as placeholders while the viewports came up, are built before the clips
        assert window.plot.widget is not None and window.inspector.plot is not None
    finally:
        teardown(window)


def test_the_first_pair_opens_in_the_live_window(qapp, settings_path, startup_log, wait_result):
    from motionviewer.gui.app import _open_first, boot_window, teardown

    window, _ = boot_window(qapp, size=(1280, 720), restore=False)
    try:
        assert window.result is None  # nothing read yet: the window came first
        _open_first(window, "demo:neutral", "demo:limp-left", None, None)
        r = wait_result(window)
        assert window.views["synth"].motion is not None
        assert r.motion.n_frames == window.clock.n_frames
    finally:
        teardown(window)


def test_deferred_plots_are_placeholders_until_built(make_window):
    w = make_window(defer_plots=True, size=(1280, 720))
    assert w.plot.widget is None and w.inspector.plot is None
    assert w.plot._placeholder.isVisible()
    w.plot.build()
    w.inspector.build()
    w.plot.build()  # once only
    assert w.plot.widget is not None and w.plot.widget.isVisible()
    assert w.inspector.plot is not None
