"""Off-screen rendering of N skeletons side by side, for screenshots and video export.

No Qt and no window: a ``pyvista.Plotter(off_screen=True, shape=(1, N))`` whose columns are
:class:`~motionviewer.render.stage.Stage` objects, the same scene code the viewer's viewports
use. Without an X display VTK renders through EGL; this module then asks for the EGL window
directly (``VTK_DEFAULT_OPENGL_WINDOW=vtkEGLRenderWindow``) instead of letting VTK try X first.
Multi-sampling is off: on a software renderer the default 8x anti-aliasing costs several times
the frame time for little visible gain on thick lines and sphere impostors.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Iterable, Iterator, Sequence
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from motionviewer.core.errors import MotionViewerError, ParameterError
from motionviewer.render.stage import Stage

if TYPE_CHECKING:  # for annotations only (imported where used, to keep start-up short)
    from motionviewer.core.motion import Motion

__all__ = ["Scene", "render_frames", "frame_indices", "prefer_egl", "write_png", "side_pixel_counts"]

log = logging.getLogger(__name__)


def prefer_egl() -> None:
    """Use VTK's EGL window when there is no X display (must run before the first plotter)."""
    if not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
        os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")


def frame_indices(motions: Sequence[Motion], frame: int) -> list[int]:
    """Frame of each motion at the time of ``frame`` of the first motion.

    All clips follow the first one's clock: ``t = frame / fps_0``, and clip ``k`` shows frame
    ``round(t * fps_k)``, held at its last frame when it is shorter.

    Parameters
    ----------
    motions : sequence of Motion
    frame : int
        Frame index in the first motion's timing.

    Returns
    -------
    list of int, one per motion
    """
    t = int(frame) / motions[0].fps
    return [min(max(int(round(t * m.fps)), 0), m.n_frames - 1) for m in motions]


class Scene:
    """N clips side by side in one off-screen image.

    Parameters
    ----------
    motions : sequence of Motion, length N (1 <= N <= 6)
    captions : sequence of str, optional
        One per motion (default: the motions' names).
    size : (int, int)
        Width and height of the whole image in pixels.
    trails, follow : bool
        Foot trails; follow cameras (see :class:`~motionviewer.render.stage.Stage`).
    font_size : int
        Caption height in pixels.

    Examples
    --------
    >>> with Scene([a, b], ["normal", "old"], size=(960, 480)) as scene:   # doctest: +SKIP
    ...     rgb = scene.render(10)          # (480, 960, 3) uint8
    ...     scene.save_png("frame10.png", 10)
    """

    def __init__(self, motions: Sequence[Motion], captions: Sequence[str] | None = None,
                 size: tuple[int, int] = (1280, 480), *, trails: bool = True, follow: bool = True,
                 font_size: int = 15) -> None:
        import pyvista as pv

        motions = list(motions)
        if not 1 <= len(motions) <= 6:
            raise ParameterError(f"a scene shows 1 to 6 motions, got {len(motions)}")
        if captions is None:
            captions = [m.name for m in motions]
        captions = list(captions)
        if len(captions) != len(motions):
            raise ParameterError(f"{len(captions)} captions for {len(motions)} motions")
        w, h = (int(v) for v in size)
        if not (16 <= w <= 8192 and 16 <= h <= 8192):
            raise ParameterError(f"image size must be 16..8192 pixels each way, got {w}x{h}")
        prefer_egl()
        self.motions = motions
        self.size = (w, h)
        self.plotter = pv.Plotter(off_screen=True, shape=(1, len(motions)), window_size=[w, h], border=False)
        if self.plotter.ren_win is not None:  # always, off screen; the stub says it may not be
            self.plotter.ren_win.SetMultiSamples(0)
        self.stages = [Stage(self.plotter, m, subplot=i, caption=c, trails=trails, follow=follow,
                             font_size=font_size)
                       for i, (m, c) in enumerate(zip(motions, captions))]
        self._closed = False

    @property
    def n_frames(self) -> int:
        """Frames of the first motion (the clock of the scene)."""
        return self.motions[0].n_frames

    def show(self, frame: int | Sequence[int]) -> list[int]:
        """Pose every clip at ``frame`` of the first one's timing (or one index per clip).

        Parameters
        ----------
        frame : int or sequence of int
            One frame of the first motion, mapped by time (:func:`frame_indices`), or one index per motion.

        Returns
        -------
        list of int
            The frame shown in each column.
        """
        if np.ndim(frame) == 0:
            idx = frame_indices(self.motions, int(cast(int, frame)))  # np.ndim, not isinstance: numpy ints too
        else:
            idx = [int(i) for i in cast(Sequence[int], frame)]
            if len(idx) != len(self.stages):
                raise ParameterError(f"{len(idx)} frame indices for {len(self.stages)} motions")
        return [s.show_frame(i) for s, i in zip(self.stages, idx)]

    def render(self, frame: int | Sequence[int] = 0) -> np.ndarray:
        """The image at ``frame``.

        Returns
        -------
        ndarray of uint8, shape (height, width, 3)
        """
        if self._closed:
            raise MotionViewerError("the scene is closed")
        self.show(frame)
        self.plotter.render()
        return np.asarray(self.plotter.screenshot(return_img=True))[:, :, :3].copy()

    def save_png(self, path: str | os.PathLike[str], frame: int | Sequence[int] = 0) -> np.ndarray:
        """Render ``frame`` and write it as a PNG, atomically; returns the image."""
        img = self.render(frame)
        write_png(path, img)
        return img

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self.plotter.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def write_png(path: str | os.PathLike[str], rgb: np.ndarray) -> None:
    """Write an (H, W, 3) uint8 image as PNG through a temporary file (atomic)."""
    from PIL import Image

    from motionviewer.core.io.atomic import atomic_path

    rgb = np.ascontiguousarray(rgb, dtype=np.uint8)
    with atomic_path(path, suffix=".png") as tmp:
        Image.fromarray(rgb).save(tmp, format="PNG")


def render_frames(motions: Sequence[Motion], captions: Sequence[str] | None = None,
                  size: tuple[int, int] = (1280, 480), frames: Iterable[int] | None = None,
                  **kwargs: Any) -> Iterator[np.ndarray]:
    """Yield the images of a side-by-side scene, one per frame.

    Parameters
    ----------
    motions : sequence of Motion
    captions : sequence of str, optional
    size : (int, int)
        Width, height in pixels.
    frames : iterable of int, optional
        Frames of the first motion's timing (default: all of them).
    **kwargs
        Passed to :class:`Scene` (``trails``, ``follow``, ``font_size``).

    Yields
    ------
    ndarray of uint8, shape (height, width, 3)
        The plotter is closed when the generator finishes or is closed.
    """
    scene = Scene(motions, captions, size, **kwargs)
    try:
        for f in range(scene.n_frames) if frames is None else frames:
            yield scene.render(f)
    finally:
        scene.close()


def side_pixel_counts(rgb: np.ndarray) -> dict[str, int]:
    """Count pixels of the skeleton's left (blue) and right (orange-red) colours in an image.

    Shading darkens and lightens the actors' colours, so pixels are classified by hue dominance
    rather than by exact value: left where blue exceeds red by 60 and is at least 110, right where
    red exceeds blue and green by 60 and 40 and is at least 130. The background, floor and grid
    are neutral greys and match neither. Used by the tests and by export checks ("not blank").

    Parameters
    ----------
    rgb : ndarray of uint8, shape (height, width, 3 or 4)

    Returns
    -------
    dict
        ``{"left": int, "right": int}``.
    """
    img = np.asarray(rgb)[..., :3].astype(np.int16)
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    left = (b - r > 60) & (b >= 110)
    right = (r - b > 60) & (r - g > 40) & (r >= 130)
    return {"left": int(left.sum()), "right": int(right.sum())}
