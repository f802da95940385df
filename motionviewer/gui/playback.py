"""One playback clock that every view follows, and its toolbar.

The clock keeps real time: each tick computes the frame from the time elapsed since play
started (``frame = start + elapsed * fps * speed``), so when rendering is slower than the clip,
frames are dropped rather than the motion slowing down. It emits ``frame_changed(i)`` only when
the frame changes, and counts the frames actually shown per second (``achieved_fps``).
"""

from __future__ import annotations

import logging
import time

from qtpy import QtCore, QtWidgets

__all__ = ["PlaybackClock", "PlaybackBar", "SPEEDS"]

log = logging.getLogger(__name__)

SPEEDS = (0.25, 0.5, 1.0, 1.5, 2.0)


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

    def __init__(self, n_frames=1, fps=30.0, parent=None):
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
        self._shown = []  # perf_counter of frames shown while playing
        self.achieved_fps = 0.0

    @property
    def playing(self) -> bool:
        return self._timer.isActive()

    def set_length(self, n_frames: int, fps: float) -> None:
        """A new clip: keep the frame when it still exists."""
        self.n_frames = max(1, int(n_frames))
        self.fps = float(fps)
        self._restart_reference()
        if self.frame >= self.n_frames:
            self.seek(self.n_frames - 1)

    def set_speed(self, speed: float) -> None:
        self.speed = float(speed)
        self._restart_reference()

    def _restart_reference(self):
        self._t0 = time.perf_counter()
        self._f0 = self.frame

    def play(self) -> None:
        if self.playing:
            return
        if not self.loop and self.frame >= self.n_frames - 1:
            self.frame = 0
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

    def toggle(self) -> None:
        self.pause() if self.playing else self.play()

    def seek(self, frame: int) -> None:
        f = min(max(int(frame), 0), self.n_frames - 1)
        self._f0, self._t0 = f, time.perf_counter()
        if f != self.frame:
            self.frame = f
            self.frame_changed.emit(f)

    def step(self, delta: int) -> None:
        """Move by ``delta`` frames (wrapping when looping)."""
        f = self.frame + int(delta)
        if self.loop:
            f %= self.n_frames
        self.seek(f)

    def _on_tick(self):
        now = time.perf_counter()
        target = self._f0 + int((now - self._t0) * self.fps * self.speed)
        if target >= self.n_frames:
            if self.loop:
                target %= self.n_frames
                self._f0, self._t0 = target, now
            else:
                target = self.n_frames - 1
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


class PlaybackBar(QtWidgets.QWidget):
    """Play/pause, frame slider, frame label, speed, loop and the achieved frame rate."""

    def __init__(self, clock: PlaybackClock, parent=None):
        super().__init__(parent)
        self.clock = clock
        lay = QtWidgets.QHBoxLayout(self)
        lay.setContentsMargins(4, 2, 4, 2)
        self.play_button = QtWidgets.QToolButton()
        self.play_button.setText("Play")
        self.play_button.setToolTip("play / pause (Space)")
        self.play_button.setFocusPolicy(QtCore.Qt.FocusPolicy.NoFocus)
        self.slider = QtWidgets.QSlider(QtCore.Qt.Orientation.Horizontal)
        self.slider.setFocusPolicy(QtCore.Qt.FocusPolicy.NoFocus)  # arrows belong to the window
        self.frame_label = QtWidgets.QLabel()
        self.frame_label.setMinimumWidth(110)
        self.speed = QtWidgets.QComboBox()
        for s in SPEEDS:
            self.speed.addItem(f"{s:g}x", s)
        self.speed.setCurrentIndex(SPEEDS.index(1.0))
        self.speed.setFocusPolicy(QtCore.Qt.FocusPolicy.NoFocus)
        self.loop = QtWidgets.QCheckBox("loop")
        self.loop.setChecked(True)
        self.loop.setFocusPolicy(QtCore.Qt.FocusPolicy.NoFocus)
        self.fps_label = QtWidgets.QLabel("- fps")
        self.fps_label.setMinimumWidth(70)
        self.fps_label.setToolTip("frames shown per second (frames are dropped to keep real time)")
        for w in (self.play_button,):
            lay.addWidget(w)
        lay.addWidget(self.slider, 1)
        lay.addWidget(self.frame_label)
        lay.addWidget(QtWidgets.QLabel("speed"))
        lay.addWidget(self.speed)
        lay.addWidget(self.loop)
        lay.addWidget(self.fps_label)
        self.play_button.clicked.connect(clock.toggle)
        self.slider.valueChanged.connect(self._on_slider)
        self.speed.currentIndexChanged.connect(lambda _: clock.set_speed(self.speed.currentData()))
        self.loop.toggled.connect(self._on_loop)
        clock.frame_changed.connect(self._on_frame)
        clock.playing_changed.connect(self._on_playing)
        clock.fps_measured.connect(lambda v: self.fps_label.setText(f"{v:.1f} fps"))
        self.sync()

    def sync(self) -> None:
        """Match the slider range and label to the clock (after a new clip)."""
        blocked = self.slider.blockSignals(True)
        self.slider.setRange(0, self.clock.n_frames - 1)
        self.slider.setValue(self.clock.frame)
        self.slider.blockSignals(blocked)
        self._update_label(self.clock.frame)

    def _update_label(self, frame):
        self.frame_label.setText(f"frame {frame + 1} / {self.clock.n_frames}  {frame / self.clock.fps:5.2f} s")

    def _on_slider(self, value):
        self.clock.seek(value)

    def _on_loop(self, on):
        self.clock.loop = bool(on)

    def _on_frame(self, frame):
        if self.slider.value() != frame:
            blocked = self.slider.blockSignals(True)
            self.slider.setValue(frame)
            self.slider.blockSignals(blocked)
        self._update_label(frame)

    def _on_playing(self, playing):
        self.play_button.setText("Pause" if playing else "Play")
        if not playing:
            self.fps_label.setText("- fps")
