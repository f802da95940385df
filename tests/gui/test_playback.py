"""The playback clock: real time by dropping frames, stepping, looping, the float slider helper."""

from __future__ import annotations

import time

import pytest

from motionviewer.gui.controls import FloatSlider, format_metric
from motionviewer.gui.playback import PlaybackClock


def test_clock_keeps_real_time_by_dropping_frames(qtbot):
    clock = PlaybackClock(n_frames=1000, fps=30.0)
    shown = []

    def slow_view(frame):  # a renderer that needs 60 ms a frame: half the clip's rate
        shown.append(frame)
        time.sleep(0.06)

    clock.frame_changed.connect(slow_view)
    t0 = time.perf_counter()
    clock.play()
    qtbot.waitUntil(lambda: time.perf_counter() - t0 > 1.5, timeout=5000)
    clock.pause()
    elapsed = time.perf_counter() - t0
    # the clip advanced with the wall clock, not with the frames drawn
    assert clock.frame >= 0.75 * 30 * elapsed
    assert len(shown) < 0.75 * clock.frame
    assert max(b - a for a, b in zip(shown, shown[1:])) >= 2  # frames were skipped
    assert 5 < clock.achieved_fps < 25


def test_step_seek_and_loop(qtbot):
    clock = PlaybackClock(n_frames=10, fps=30.0)
    seen = []
    clock.frame_changed.connect(seen.append)
    clock.step(-1)
    assert clock.frame == 9  # looping wraps
    clock.loop = False
    clock.step(5)
    assert clock.frame == 9
    clock.seek(-4)
    assert clock.frame == 0
    clock.seek(0)  # no change, no signal
    assert seen == [9, 0]
    clock.seek(8)
    clock.play()
    qtbot.waitUntil(lambda: not clock.playing, timeout=3000)  # stops at the end without loop
    assert clock.frame == 9
    clock.set_length(5, 30.0)
    assert clock.frame == 4


def test_float_slider_maps_both_ways(qtbot):
    s = FloatSlider(0.0, 1.0, 100, 2)
    qtbot.addWidget(s)
    got = []
    s.value_changed.connect(got.append)
    s.set_value(0.37)
    assert s.value() == pytest.approx(0.37) and got == []  # set from code: no signal
    s.slider.setValue(80)
    assert got == [pytest.approx(0.8)] and s.spin.value() == pytest.approx(0.8)
    s.spin.setValue(0.125)  # typed: kept exactly, the slider at the nearest position
    assert got[-1] == pytest.approx(0.125) and s.value() == pytest.approx(0.125) and s.slider.value() in (12, 13)
    s.set_value(7.0)
    assert s.value() == 1.0  # clamped to the range
    assert format_metric(3.14159, "mm") == "3.14 mm" and format_metric(2.0, "x") == "2x"
    assert format_metric(None) == "-" and format_metric(float("nan"), "mm") == "n/a"
    assert format_metric(12) == "12"
