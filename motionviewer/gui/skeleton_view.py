"""One 3D viewport: a ``pyvistaqt.QtInteractor`` showing a :class:`~motionviewer.render.Stage`.

The scene itself is :mod:`motionviewer.render` (shared with off-screen export); this widget adds
only the Qt side: the interactor created with ``multi_samples=0`` and ``auto_update=False``
(on software GL, anti-aliasing costs several times the frame and the auto-update timer would
render on its own schedule instead of the playback clock's), synchronous renders, a
``camera_moved`` signal for linked cameras, and teardown while the GL context still exists.
"""

from __future__ import annotations

import logging

import numpy as np
from qtpy import QtCore, QtWidgets

from motionviewer.render import BACKGROUND, Stage

__all__ = ["SkeletonView"]

log = logging.getLogger(__name__)


class SkeletonView(QtWidgets.QFrame):
    """A viewport named ``name`` (``"a"``, ``"b"``, ``"synth"``).

    Signals
    -------
    camera_moved(str)
        The user finished rotating/zooming this view's camera (argument: the view's name).
    """

    camera_moved = QtCore.Signal(str)

    def __init__(self, name: str, title: str, color=None, parent=None):
        from pyvistaqt import QtInteractor

        super().__init__(parent)
        self.name = name
        self.title = title
        self._color = color
        self.setFrameShape(QtWidgets.QFrame.Shape.NoFrame)
        lay = QtWidgets.QVBoxLayout(self)
        lay.setContentsMargins(0, 0, 0, 0)
        self.plotter = QtInteractor(self, multi_samples=0, auto_update=False)
        self.plotter.set_background(BACKGROUND)
        lay.addWidget(self.plotter.interactor)
        self.setMinimumSize(200, 200)
        self.stage = None
        self.follow = True
        self._closed = False
        self._placeholder = self.plotter.add_text(title, position="upper_left", font_size=11, color="white",
                                                  name="placeholder")
        self.plotter.iren.add_observer("EndInteractionEvent", self._on_end_interaction)

    # -- content -----------------------------------------------------------------------------
    def set_motion(self, motion, caption=None, reset_camera=None) -> None:
        """Show ``motion`` (rebuilding actors only when the skeleton changes).

        ``reset_camera`` defaults to True the first time and False afterwards, so a new result
        for the same clip keeps the user's view.
        """
        caption = f"{self.title}: {motion.name}" if caption is None else caption
        if self.stage is None:
            self.plotter.remove_actor(self._placeholder, render=False)
            self.stage = Stage(self.plotter, motion, caption=caption, color=self._color, follow=self.follow)
        else:
            self.stage.set_motion(motion, caption=caption,
                                  reset_camera=False if reset_camera is None else reset_camera)

    @property
    def motion(self):
        return None if self.stage is None else self.stage.motion

    def show_frame(self, frame: int) -> None:
        """Pose at ``frame`` (no render; call :meth:`render` once all views are posed)."""
        if self.stage is not None:
            self.stage.show_frame(frame)

    def render(self) -> None:
        """Render now, on the GUI thread."""
        if not self._closed:
            self.plotter.render()

    def set_follow(self, follow: bool) -> None:
        self.follow = bool(follow)
        if self.stage is not None:
            self.stage.camera.follow = self.follow

    def reset_camera(self) -> None:
        if self.stage is not None:
            self.stage.camera.reset(self.stage.frame)
            self.render()

    def camera_offset(self):
        """Camera position minus focal point, and the view-up vector."""
        cam = self.plotter.renderer.camera
        return np.subtract(cam.position, cam.focal_point), tuple(cam.up)

    def set_camera_offset(self, offset, view_up) -> None:
        if self.stage is not None:
            self.stage.camera.set_offset(offset, view_up)

    def set_trails_visible(self, visible: bool) -> None:
        if self.stage is not None:
            self.stage.set_trails_visible(visible)

    def screenshot(self) -> np.ndarray:
        """The viewport's current image, shape (height, width, 3) uint8."""
        self.render()
        img = self.plotter.screenshot(return_img=True)
        return np.asarray(img)[:, :, :3].copy()

    def _on_end_interaction(self, *args):
        self.camera_moved.emit(self.name)

    # -- teardown ----------------------------------------------------------------------------
    def close_plotter(self) -> None:
        """Close the plotter while its GL context exists (call from the window's closeEvent)."""
        if not self._closed:
            self._closed = True
            self.plotter.close()
