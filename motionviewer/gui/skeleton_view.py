"""The 3D viewports: one ``pyvistaqt.QtInteractor`` split into three renderers (A, B, synthesised).

Why one GL widget and not three: Qt composites every ``QOpenGLWidget`` of a window on each
repaint. Measured here on llvmpipe under Xvfb (1280x800 window, a busy 2-core machine): an update
of one GL widget cost 25 ms, of three 47 ms, while VTK rendering the three scenes off-screen takes
6-7 ms; the whole playback frame went from 52 ms with three widgets to 27 ms with one interactor
of ``shape=(1, 3)``, which renders all three in one pass and is composited once - the same layout
as the off-screen :class:`motionviewer.render.Scene`.

Each scene is a :class:`~motionviewer.render.Stage` (shared with off-screen export). The
interactor is created with ``multi_samples=0`` and ``auto_update=False`` (on software GL,
anti-aliasing costs several times the frame, and the auto-update timer would render on its own
schedule instead of the playback clock's). :class:`Viewport` is the handle the window uses for one
of the three; :meth:`ViewportGrid.render` draws all three at once.
"""

from __future__ import annotations

import logging
from typing import TYPE_CHECKING, Any, Sequence

import numpy as np
from qtpy import QtCore, QtWidgets

from motionviewer.render import BACKGROUND, Stage

if TYPE_CHECKING:
    from motionviewer.core.motion import Motion

__all__ = ["ViewportGrid", "Viewport"]

log = logging.getLogger(__name__)


def _on_path_of(motion, guide):
    """``motion`` moved, frame by frame, so that its root's ground position (x, z) is ``guide``'s."""
    import dataclasses

    n = min(motion.n_frames, guide.n_frames)
    pos = np.array(motion.positions[:n], dtype=float)
    shift = guide.positions[:n, 0, :] - pos[:, 0, :]
    shift[:, 1] = 0.0  # heights stay their own: a ghost's bob and floor are its own
    return dataclasses.replace(motion, positions=pos + shift[:, None, :])


class Viewport(QtCore.QObject):
    """One of the grid's renderers, showing one clip.

    Signals
    -------
    camera_moved(str)
        The user finished rotating/zooming this viewport's camera (argument: its name).
    """

    camera_moved = QtCore.Signal(str)

    def __init__(self, grid: ViewportGrid, index: int, name: str, title: str, color: tuple | None = None) -> None:
        super().__init__(grid)
        self.grid = grid
        self.index = index
        self.name = name
        self.title = title
        self._color = color
        self.stage: Stage | None = None
        self.follow = True
        grid.plotter.subplot(0, index)
        self.renderer = grid.plotter.renderer
        self.renderer.set_background(BACKGROUND)
        self.renderer.add_border(color=(120, 122, 132), width=2.0)  # the viewports share one widget
        self._placeholder = grid.plotter.add_text(title, position="upper_left", font_size=10, color="white",
                                                  name=f"placeholder{index}", render=False)

    @property
    def plotter(self) -> Any:
        return self.grid.plotter

    def set_motion(self, motion: Motion, caption: str | None = None, reset_camera: bool | None = None) -> None:
        """Show ``motion`` (actors are rebuilt only when the skeleton changes).

        ``reset_camera`` defaults to True the first time and False afterwards, so a new result
        for the same clip keeps the user's view.
        """
        caption = f"{self.title}: {motion.name}" if caption is None else caption
        if self.stage is None:
            self.plotter.subplot(0, self.index)
            self.plotter.remove_actor(self._placeholder, render=False)
            self.stage = Stage(self.plotter, motion, subplot=self.index, caption=caption, color=self._color,
                               follow=self.follow)
        else:
            self.stage.set_motion(motion, caption=caption,
                                  reset_camera=False if reset_camera is None else reset_camera)
        if getattr(self, "_layer", None) is not None:  # a rebuilt skeleton keeps the layer's look
            self.set_layer(self._layer)

    @property
    def motion(self) -> Any:
        return None if self.stage is None else self.stage.motion

    def show_frame(self, frame: int) -> None:
        """Pose at ``frame`` (no render: the window renders the grid once per frame)."""
        if self.stage is not None:
            f = self.stage.show_frame(frame)
            d = getattr(self, "_distances", None)
            if d is not None:
                self.stage.set_joint_colors(d[min(f, len(d) - 1)], clim=self._clim, cmap="distance")

    def render(self) -> None:
        """Render the grid (all three viewports: one pass is as cheap as one viewport)."""
        self.grid.render()

    def set_follow(self, follow: bool) -> None:
        self.follow = bool(follow)
        if self.stage is not None:
            self.stage.camera.follow = self.follow

    def reset_camera(self) -> None:
        if self.stage is not None:
            self.stage.camera.reset(self.stage.frame)

    def camera_offset(self) -> tuple:
        """Camera position minus focal point, shape (3,), and the view-up vector."""
        cam = self.renderer.camera
        return np.subtract(cam.position, cam.focal_point), tuple(cam.up)

    def set_camera_offset(self, offset: Any, view_up: Any) -> None:
        if self.stage is not None:
            self.stage.camera.set_offset(offset, view_up)

    def set_ghosts(self, prepared: Any, ghost_a: Any, ghost_b: Any) -> None:
        """Ghosts of A and of B in A's timing (``prepared.a``, ``prepared.b_warped``), each drawn
        as its layer (a :class:`motionviewer.viewer.Layer`: shown or hidden, opacity, colour),
        walking on the shown result's root path (their own root's ground position replaced by
        the result's, frame by frame) so that the poses are compared where they stand. A hidden
        ghost that was never shown is not built."""
        if self.stage is None or prepared is None:
            return
        result = self.stage.motion
        for key, motion, layer in (("a", prepared.a, ghost_a), ("b", prepared.b_warped, ghost_b)):
            if layer.visible:
                self.stage.set_ghost(key, _on_path_of(motion, result), layer.color, layer.opacity)
            self.stage.set_ghost_visible(key, layer.visible)

    def set_layer(self, layer: Any) -> None:
        """Draw this viewport's own skeleton as ``layer`` (shown or hidden, opacity, colour); kept
        for the clips shown after it. Joints coloured by distance keep those colours."""
        drawn = (layer, None if self.stage is None else self.stage.skeleton)
        if drawn == getattr(self, "_layer_drawn", None):
            return  # a new result redraws the layers: the same look again would reset joint colours
        self._layer = layer
        self._layer_drawn = drawn
        if self.stage is not None:
            self.stage.set_skeleton_style(layer.visible, layer.opacity, layer.color,
                                          keep_colors=getattr(self, "_distances", None) is not None)

    def set_distance_colours(self, distances_mm: np.ndarray | None, clim: tuple | None = None) -> None:
        """Colour the joints by ``distances_mm[frame]`` (shape (F, N), mm) from now on, over
        ``clim`` (default 0 to the 95th percentile, so that frames compare); None: usual colours."""
        self._distances = distances_mm
        self._clim = None if distances_mm is None else (clim or (0.0, max(float(np.percentile(distances_mm, 95)), 1e-6)))
        if self.stage is not None:
            if distances_mm is None:
                self.stage.reset_colors()
            self.show_frame(self.stage.frame)

    def show_distances(self, colouring: tuple | None, caption: str) -> None:
        """Joints coloured by :meth:`ViewerModel.distance_colouring` (``(which, distances, clim,
        step)``; None: the usual colours), with a drawn colour bar in mm over that range."""
        which, d, clim, step = colouring if colouring is not None else (None, None, None, None)
        self.set_distance_colours(d, clim)
        if self.stage is None:
            return
        if caption:
            self.stage.set_caption(caption + ("" if which is None else f"\njoints: distance from {which.upper()} (bar in mm)"))
        if which is None:
            self.stage.hide_colour_bar()
        else:  # the title is short: a longer one ran past the viewport's edge at 1280 pixels
            self.stage.show_colour_bar("mm", clim, step, cmap="distance")

    @property
    def distance_clim(self) -> tuple | None:
        """The colour range of :meth:`set_distance_colours` in mm, or None."""
        return getattr(self, "_clim", None)

    def set_camera_preset(self, kind: str) -> None:
        """A side, front or top view of the walk (see :meth:`FollowCamera.preset`)."""
        if self.stage is not None:
            offset, up = self.stage.camera.preset(kind)
            self.stage.camera.set_offset(offset, up)

    def set_trails_visible(self, visible: bool) -> None:
        if self.stage is not None:
            self.stage.set_trails_visible(visible)

    def rect(self) -> QtCore.QRect:
        """This viewport's rectangle in the grid widget's coordinates."""
        w, h = self.grid.width(), self.grid.height()
        x0, y0, x1, y1 = self.renderer.GetViewport()  # normalised, origin bottom-left
        return QtCore.QRect(int(round(x0 * w)), int(round((1 - y1) * h)), int(round((x1 - x0) * w)),
                            int(round((y1 - y0) * h)))

    def screenshot(self) -> np.ndarray:
        """This viewport's image, shape (height, width, 3) uint8."""
        img = self.grid.screenshot()
        h, w = img.shape[:2]
        x0, y0, x1, y1 = self.renderer.GetViewport()
        return img[int(round((1 - y1) * h)):int(round((1 - y0) * h)), int(round(x0 * w)):int(round(x1 * w))].copy()


class ViewportGrid(QtWidgets.QFrame):
    """The three viewports side by side in one interactor.

    Parameters
    ----------
    specs : sequence of (name, title, color)
        One per viewport, left to right.
    """

    def __init__(self, specs: Sequence[tuple], parent: QtWidgets.QWidget | None = None) -> None:
        from pyvistaqt import QtInteractor

        super().__init__(parent)
        self.setFrameShape(QtWidgets.QFrame.Shape.NoFrame)
        lay = QtWidgets.QVBoxLayout(self)
        lay.setContentsMargins(0, 0, 0, 0)
        self.plotter = QtInteractor(self, multi_samples=0, auto_update=False, shape=(1, len(specs)))
        lay.addWidget(self.plotter.interactor)
        self.setMinimumSize(450, 220)
        self.viewports = {name: Viewport(self, i, name, title, color) for i, (name, title, color) in enumerate(specs)}
        self._closed = False
        self.plotter.iren.add_observer("EndInteractionEvent", self._on_end_interaction)
        # linked cameras follow while the user drags, not only when the drag ends
        self.plotter.iren.add_observer("InteractionEvent", self._on_interaction)
        self._disable_vtk_keys()

    def _disable_vtk_keys(self):
        """Keys belong to the window (Space, arrows), not to VTK's built-in ones.

        VTK's interactor style acts on single letters ('3' anaglyph stereo, 'w' wireframe, 'p'
        pick, 'f' fly-to, 'e'/'q' exit ...), and pyvista adds its own ('q' closes the plotter);
        pressed in a viewport they would wreck the view. A vtkInteractorStyle that has an observer
        for an event calls the observer instead of its built-in handler, so an observer that does
        nothing switches them off.
        """
        iren = self.plotter.iren
        iren.clear_key_event_callbacks()
        style = iren.interactor.GetInteractorStyle()
        if style is not None:
            for event in ("CharEvent", "KeyPressEvent", "KeyReleaseEvent"):
                style.AddObserver(event, lambda *args: None)

    def camera_preset(self, kind: str, names: Sequence[str]) -> None:
        """A side, front or top view in the viewports ``names``, rendered once."""
        for name in names:
            self.viewports[name].set_camera_preset(kind)
        self.render()

    def render(self) -> None:  # type: ignore[override]  # not QWidget.render(target): the viewports' one pass
        """Render all viewports now, on the GUI thread."""
        if not self._closed:
            self.plotter.render()

    def screenshot(self) -> np.ndarray:
        """The whole grid's image, shape (height, width, 3) uint8."""
        self.render()
        return np.asarray(self.plotter.screenshot(return_img=True))[:, :, :3]

    def viewport_at(self, x: float, y: float) -> Viewport | None:
        """The viewport under widget position (x, y), or None."""
        for v in self.viewports.values():
            if v.rect().contains(int(x), int(y)):
                return v
        return None

    def _on_interaction(self, *args):
        style = self.plotter.iren.interactor.GetInteractorStyle()
        ren = style.GetCurrentRenderer() if style is not None else None
        for v in self.viewports.values():
            if ren is not None and v.renderer is ren:  # the renderer the drag started in
                v.camera_moved.emit(v.name)
                return

    def _on_end_interaction(self, *args):
        x, y = self.plotter.iren.interactor.GetEventPosition()  # VTK: origin bottom-left, device pixels
        ratio = self.devicePixelRatioF() or 1.0
        v = self.viewport_at(x / ratio, self.height() - y / ratio)
        if v is not None:
            v.camera_moved.emit(v.name)

    def close_plotter(self) -> None:
        """Close the plotter while its GL context exists (call from the window's closeEvent)."""
        if not self._closed:
            self._closed = True
            self.plotter.close()
