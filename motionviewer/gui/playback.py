"""One playback clock that every view follows, and its timeline.

The clock keeps real time: each tick computes the frame from the time elapsed since play
started (``frame = start + elapsed * fps * speed``), so when rendering is slower than the clip,
frames are dropped rather than the motion slowing down. It emits ``frame_changed(i)`` only when
the frame changes, and counts the frames actually shown per second (``achieved_fps``). Playback
and looping stay inside an in/out range (the whole clip by default), as in Blender or Maya.

The timeline (:class:`PlaybackBar`): play/pause, first/previous/next/last buttons, a frame box
to type a frame, the slider (drag to scrub; the DTW plot scrubs too), in and out points, speed,
loop and the frame rate achieved (the last measured value stays readable after a pause).
Frames are counted from 0 everywhere: in the frame box, the in/out boxes, the DTW plot's axis,
the time readout (frame ``i`` is at ``i / fps`` seconds), ``view --frame`` and the exports (issue
23: the box counted from 1 and everything else from 0, so ``--frame 40`` showed 41); the label
beside the box says how many frames the clip has (the last is that count minus one).
"""

from __future__ import annotations

import logging
import time

from qtpy import QtCore, QtWidgets

__all__ = ["PlaybackClock", "PlaybackBar", "SPEEDS", "drop_note", "DROPPED_NOTE"]

log = logging.getLogger(__name__)

SPEEDS = (0.25, 0.5, 1.0, 1.5, 2.0)
#: a share of dropped frames above this is said on screen (below it, the timer's own jitter)
DROPPED_NOTE = 0.05


def drop_note(clock: "PlaybackClock") -> str:
    """What the window's status bar says while playback drops frames to keep real time ("" when
    it does not): the share dropped and the rate the machine draws."""
    if clock.dropped_share <= DROPPED_NOTE:
        return ""
    return (f"playback keeps real time by dropping {clock.dropped_share:.0%} of the frames: this machine draws "
            f"{clock.achieved_fps:.0f} of the {clock.fps * clock.speed:.0f} a second")


class PlaybackClock(QtCore.QObject):
    """Frame clock for ``n_frames`` frames at ``fps``.

    Signals
    -------
    frame_changed(int)
        The current frame, each time it changes (by playback, :meth:`seek` or :meth:`step`).
    playing_changed(bool)
    fps_measured(float)
        Frames shown per second over the last second of playback.
    """

    frame_changed = QtCore.Signal(int)
    playing_changed = QtCore.Signal(bool)
    fps_measured = QtCore.Signal(float)
    range_changed = QtCore.Signal(int, int)

    def __init__(self, n_frames: int = 1, fps: float = 30.0, parent: QtCore.QObject | None = None) -> None:
        super().__init__(parent)
        self.n_frames = max(1, int(n_frames))
        self.fps = float(fps)
        self.speed = 1.0
        self.loop = True
        self.frame = 0
        self._timer = QtCore.QTimer(self)
        self._timer.setTimerType(QtCore.Qt.TimerType.PreciseTimer)
        self._timer.timeout.connect(self._on_tick)
        self._t0 = 0.0
        self._f0 = 0
        self._shown: list = []  # perf_counter of frames shown while playing
        self.achieved_fps = 0.0
        #: the in/out loop range, inclusive, 0-based
        self.first, self.last = 0, self.n_frames - 1

    @property
    def playing(self) -> bool:
        return self._timer.isActive()

    def set_length(self, n_frames: int, fps: float) -> None:
        """A new clip: keep the frame when it still exists; the in/out range is the whole clip."""
        self.n_frames = max(1, int(n_frames))
        self.fps = float(fps)
        self._restart_reference()
        self.set_range(0, self.n_frames - 1)
        if self.frame >= self.n_frames:
            self.seek(self.n_frames - 1)

    def set_range(self, first: int, last: int) -> None:
        """Play and loop within frames ``first..last`` (clamped to the clip, ``first <= last``)."""
        first = min(max(int(first), 0), self.n_frames - 1)
        last = min(max(int(last), first), self.n_frames - 1)
        if (first, last) != (self.first, self.last):
            self.first, self.last = first, last
            self.range_changed.emit(first, last)

    def clear_range(self) -> None:
        self.set_range(0, self.n_frames - 1)

    def set_speed(self, speed: float) -> None:
        self.speed = float(speed)
        self._restart_reference()

    def _restart_reference(self):
        self._t0 = time.perf_counter()
        self._f0 = self.frame

    def play(self) -> None:
        if self.playing:
            return
        if not self.first <= self.frame < self.last:
            self.seek(self.first)  # outside the range, or at its end: start from its beginning
        self._restart_reference()
        self._shown = []
        # tick at twice the clip rate so a frame is never late by more than half a frame
        self._timer.start(max(1, int(500.0 / (self.fps * self.speed))))
        self.playing_changed.emit(True)

    def pause(self) -> None:
        if not self.playing:
            return
        self._timer.stop()
        self.playing_changed.emit(False)

    @property
    def dropped_share(self) -> float:
        """Share of the clip's frames skipped over the last second of playback to keep real time
        (0 when every frame due was shown): ``1 - achieved_fps / (fps * speed)``."""
        due = self.fps * self.speed
        return max(0.0, 1.0 - self.achieved_fps / due) if due > 0 and self.achieved_fps > 0 else 0.0

    def toggle(self) -> None:
        self.pause() if self.playing else self.play()

    def seek(self, frame: int) -> None:
        f = min(max(int(frame), 0), self.n_frames - 1)
        self._f0, self._t0 = f, time.perf_counter()
        if f != self.frame:
            self.frame = f
            self.frame_changed.emit(f)

    def step(self, delta: int) -> None:
        """Move by ``delta`` frames (wrapping around the in/out range when looping)."""
        f = self.frame + int(delta)
        if self.loop and self.first <= self.frame <= self.last:
            f = self.first + (f - self.first) % (self.last - self.first + 1)
        self.seek(f)

    def _on_tick(self):
        now = time.perf_counter()
        target = self._f0 + int((now - self._t0) * self.fps * self.speed)
        if target > self.last:
            if self.loop:
                target = self.first + (target - self.first) % (self.last - self.first + 1)
                self._f0, self._t0 = target, now
            else:
                target = self.last
                self.pause()
        if target != self.frame:
            self.frame = target
            self.frame_changed.emit(target)
            self._shown.append(time.perf_counter())
            self._shown = [t for t in self._shown if now - t <= 1.0]
            if len(self._shown) > 1:
                span = self._shown[-1] - self._shown[0]
                self.achieved_fps = (len(self._shown) - 1) / span if span > 0 else 0.0
                self.fps_measured.emit(self.achieved_fps)


def _tool(text, tip, slot):
    b = QtWidgets.QToolButton()
    b.setText(text)
    b.setToolTip(tip)
    b.setFocusPolicy(QtCore.Qt.FocusPolicy.NoFocus)  # the arrows belong to the window
    b.clicked.connect(slot)
    return b


def _frame_box(tip, prefix=""):
    box = QtWidgets.QSpinBox()
    box.setToolTip(tip)
    box.setPrefix(prefix)
    box.setKeyboardTracking(False)  # typing 120 goes to 120, not to 1 and 12 on the way
    return box


class PlaybackBar(QtWidgets.QWidget):
    """The timeline: transport buttons, frame box, slider, in/out points, speed, loop and fps."""

    def __init__(self, clock: PlaybackClock, parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent)
        self.clock = clock
        lay = QtWidgets.QHBoxLayout(self)
        lay.setContentsMargins(4, 2, 4, 2)
        self._build(lay)
        self._connect()
        self.sync()

    def _build(self, lay):
        c = self.clock
        self.play_button = _tool("Play", "play / pause (Space)", c.toggle)
        self.first_button = _tool("|<", "first frame of the in/out range (Home)", lambda: c.seek(c.first))
        self.prev_button = _tool("<", "previous frame (Left)", lambda: c.step(-1))
        self.next_button = _tool(">", "next frame (Right)", lambda: c.step(1))
        self.last_button = _tool(">|", "last frame of the in/out range (End)", lambda: c.seek(c.last))
        self.frame_box = _frame_box("the current frame, counted from 0 as on the plot's axis and in --frame: "
                                    "type one and press Enter")
        self.slider = QtWidgets.QSlider(QtCore.Qt.Orientation.Horizontal)
        self.slider.setFocusPolicy(QtCore.Qt.FocusPolicy.NoFocus)  # arrows belong to the window
        self.slider.setToolTip("drag to scrub through the clip")
        self.frame_label = QtWidgets.QLabel()
        self.frame_label.setToolTip("frames in the clip, and the current time")
        # no "in"/"out" prefixes: the [ and ] buttons beside them say it, and the bar must fit 1024 px
        self.in_box = _frame_box("in point (frame, from 0): playback and looping start here")
        self.out_box = _frame_box("out point (frame, from 0): playback and looping end here")
        self.set_in_button = _tool("[", "set the in point to the current frame", lambda: c.set_range(c.frame, c.last))
        self.set_out_button = _tool("]", "set the out point to the current frame", lambda: c.set_range(c.first, c.frame))
        self.clear_range_button = _tool("[ ]", "play the whole clip (clear the in/out range)", c.clear_range)
        self.speed = QtWidgets.QComboBox()
        for s in SPEEDS:
            self.speed.addItem(f"{s:g}x", s)
        self.speed.setCurrentIndex(SPEEDS.index(1.0))
        self.speed.setFocusPolicy(QtCore.Qt.FocusPolicy.NoFocus)
        self.speed.setToolTip("playback speed (real time is 1x)")
        self.loop = QtWidgets.QCheckBox("loop")
        self.loop.setChecked(True)
        self.loop.setFocusPolicy(QtCore.Qt.FocusPolicy.NoFocus)
        self.loop.setToolTip("loop the in/out range (off: stop at the out point)")
        self.fps_label = QtWidgets.QLabel("- fps")
        self.fps_label.setMinimumWidth(40)
        self.fps_label.setToolTip("frames shown per second; when the machine draws slower than the clip, frames are "
                                  "dropped to keep real time and the share dropped is said here (in orange); after a "
                                  "pause, the last rate measured")
        lay.setSpacing(2)
        for w in (self.play_button, self.first_button, self.prev_button, self.frame_box, self.next_button,
                  self.last_button, self.frame_label):
            lay.addWidget(w)
        self.slider.setMinimumWidth(40)  # the window shrinks to 1024 px: the slider gives way first
        lay.addWidget(self.slider, 1)
        for w in (self.in_box, self.set_in_button, self.out_box, self.set_out_button, self.clear_range_button,
                  self.speed, self.loop, self.fps_label):
            lay.addWidget(w)

    def _connect(self):
        c = self.clock
        self.slider.valueChanged.connect(self._on_slider)
        self.frame_box.valueChanged.connect(c.seek)
        self.in_box.valueChanged.connect(lambda v: c.set_range(v, max(c.last, v)))
        self.out_box.valueChanged.connect(lambda v: c.set_range(min(c.first, v), v))
        self.speed.currentIndexChanged.connect(lambda _: c.set_speed(self.speed.currentData()))
        self.loop.toggled.connect(self._on_loop)
        c.frame_changed.connect(self._on_frame)
        c.playing_changed.connect(self._on_playing)
        c.range_changed.connect(lambda first, last: self.sync())
        c.fps_measured.connect(lambda v: self._show_rate())

    def sync(self) -> None:
        """Match the slider, boxes and label to the clock (after a new clip or range)."""
        c = self.clock
        last = c.n_frames - 1
        for w, lo, hi, value in ((self.slider, 0, last, c.frame), (self.frame_box, 0, last, c.frame),
                                 (self.in_box, 0, last, c.first), (self.out_box, 0, last, c.last)):
            blocked = w.blockSignals(True)
            w.setRange(lo, hi)
            w.setValue(value)
            w.blockSignals(blocked)
        self._update_label(c.frame)

    def _update_label(self, frame):
        self.frame_label.setText(f"/ {self.clock.n_frames}  {frame / self.clock.fps:.2f} s")

    def _on_slider(self, value):
        self.clock.seek(value)

    def _on_loop(self, on):
        self.clock.loop = bool(on)

    def _on_frame(self, frame):
        for w, value in ((self.slider, frame), (self.frame_box, frame)):
            if w.value() != value:
                blocked = w.blockSignals(True)
                w.setValue(value)
                w.blockSignals(blocked)
        self._update_label(frame)

    def _show_rate(self):
        """The rate achieved, and the share of frames dropped to keep real time when there are
        some (in orange: the machine renders slower than the clip; the motion keeps its speed)."""
        c = self.clock
        dropped = c.dropped_share
        # the share goes to the window's status bar (MainWindow.drop_note) and the tooltip: in the
        # label it widened the bar past a 1024 px window
        text = f"{c.achieved_fps:.1f} fps"
        if text != self.fps_label.text():
            self.fps_label.setText(text)
            self.fps_label.setStyleSheet("color: #e08a00;" if dropped > DROPPED_NOTE else "")

    def _on_playing(self, playing):
        self.play_button.setText("Pause" if playing else "Play")
        if not playing and self.clock.achieved_fps > 0:
            # the rate stays readable after a pause: what it was while playing
            self._show_rate()
