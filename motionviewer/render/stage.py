"""One viewport's scene: a skeleton, its floor, foot trails, a caption and a follow camera.

A :class:`Stage` draws one :class:`~motionviewer.core.motion.Motion` into one renderer (a
``QtInteractor`` of the viewer, or one subplot of an off-screen ``pyvista.Plotter``). The viewer
and the off-screen export both build their viewports from it, so a clip looks the same in the
window, in a screenshot and in a video.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from motionviewer.core.errors import MotionViewerError
from motionviewer.render.colour_bar import ColourBar
from motionviewer.render.skeleton import SIDE_COLORS, SkeletonActor

if TYPE_CHECKING:  # for annotations only (imported where used, to keep start-up short)
    import pyvista as pv
    from motionviewer.core.motion import Motion

__all__ = ["Stage", "FollowCamera", "add_floor", "floor_height", "BACKGROUND", "FLOOR_COLOR", "GRID_COLOR"]

log = logging.getLogger(__name__)

#: dark blue-grey background, mid-grey opaque floor and lighter grid: neutral against the
#: saturated left/right skeleton colours. The floor is opaque on purpose: a translucent floor
#: cost 16 ms a frame more on llvmpipe.
BACKGROUND = (30, 32, 40)
FLOOR_COLOR = (70, 72, 80)
GRID_COLOR = (105, 108, 118)
UP = np.array([0.0, 1.0, 0.0])


def floor_height(motion: Motion) -> float:
    """Height of the ground: the 1st percentile over frames of the lowest joint (metres).

    A percentile rather than the minimum, so that one noisy frame does not sink the floor.
    """
    lowest = motion.positions[:, :, 1].min(axis=1)
    return float(np.percentile(lowest, 1.0))


def add_floor(plotter: pv.Plotter, motion: Motion, *, margin: float = 1.0, spacing: float = 0.5,
              name: str = "floor", extent: tuple | None = None) -> tuple[Any, ...]:
    """Add an opaque floor with a grid under the whole trajectory of ``motion``.

    Parameters
    ----------
    plotter : pyvista.Plotter or pyvistaqt.QtInteractor
        The active renderer receives the floor.
    motion : Motion
        Its ground-plane extent (plus ``margin`` metres) sizes the floor.
    margin, spacing : float
        Metres around the trajectory; grid spacing in metres (the grid shows the walking speed
        even when the camera follows the walker).
    extent : tuple of 4 float, optional
        ``(x0, z0, x1, z1)`` in metres, on the grid, instead of the trajectory's (a floor that
        serves several results of one pair: :class:`Stage`).

    Returns
    -------
    tuple of vtkActor
        The solid plane and the grid lines.
    """
    import pyvista as pv

    pos = motion.positions
    lo = pos[:, :, [0, 2]].min(axis=(0, 1)) - margin
    hi = pos[:, :, [0, 2]].max(axis=(0, 1)) + margin
    # snap to the grid so the lines sit at round coordinates
    lo = np.floor(lo / spacing) * spacing
    hi = np.ceil(hi / spacing) * spacing
    if extent is not None:
        lo, hi = np.array(extent[:2], float), np.array(extent[2:4], float)
    y = floor_height(motion)
    # built from explicit points: pv.Plane's in-plane axes for a Y normal are not x/z in order
    solid = pv.PolyData(np.array([[lo[0], y - 0.002, lo[1]], [hi[0], y - 0.002, lo[1]],
                                  [hi[0], y - 0.002, hi[1]], [lo[0], y - 0.002, hi[1]]]),
                        faces=np.array([4, 0, 1, 2, 3]))
    xs = np.arange(lo[0], hi[0] + spacing / 2, spacing)
    zs = np.arange(lo[1], hi[1] + spacing / 2, spacing)
    seg = [((x, y, lo[1]), (x, y, hi[1])) for x in xs] + [((lo[0], y, z), (hi[0], y, z)) for z in zs]
    pts = np.array(seg, dtype=float).reshape(-1, 3)
    lines = np.column_stack([np.full(len(seg), 2), np.arange(0, 2 * len(seg), 2), np.arange(1, 2 * len(seg), 2)])
    grid = pv.PolyData(pts, lines=lines.ravel())
    a1 = plotter.add_mesh(solid, color=FLOOR_COLOR, name=f"{name}-solid", reset_camera=False,
                          render=False, lighting=False, pickable=False)
    a2 = plotter.add_mesh(grid, color=GRID_COLOR, name=f"{name}-grid", reset_camera=False,
                          render=False, lighting=False, line_width=1, pickable=False)
    return a1, a2


def _floor_key(motion, spacing=0.5, margin=1.0):
    """What the floor of :func:`add_floor` depends on: its grid-snapped extent (x0, z0, x1, z1, in
    metres) and its height (metres)."""
    pos = motion.positions
    lo = np.floor((pos[:, :, [0, 2]].min(axis=(0, 1)) - margin) / spacing) * spacing
    hi = np.ceil((pos[:, :, [0, 2]].max(axis=(0, 1)) + margin) / spacing) * spacing
    return (float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1]), floor_height(motion))


#: a floor already built is kept for a clip whose floor lies within this height of it (metres)
FLOOR_KEEP_M = 0.02


def _floor_fits(built, wanted, margin=0.5):
    """True when the floor ``built`` (a :func:`_floor_key`) still serves ``wanted``: its height
    within :data:`FLOOR_KEEP_M` and the walk at least ``margin`` metres inside it. Measured under
    load (issue 23), rebuilding the floor on an alpha change cost 41 ms of its time to screen: a
    new result of the same pair moves the feet by centimetres, which crossed a grid line or the
    1 cm rounding of the old key now and then, and its path is shorter or longer with alpha (a
    limp's shorter steps). A floor that is rebuilt grows to cover the old one too
    (:func:`_floor_union`), so one sweep of alpha builds it at most once more."""
    if built is None:
        return False
    x0, z0, x1, z1, y = built
    w0, v0, w1, v1, h = wanted
    inside = w0 >= x0 - 1.0 + margin and v0 >= z0 - 1.0 + margin and w1 <= x1 + 1.0 - margin and v1 <= z1 + 1.0 - margin
    return inside and abs(h - y) <= FLOOR_KEEP_M


def _floor_union(built, wanted):
    """The floor covering both ``built`` and ``wanted`` (keys of :func:`_floor_key`) when their
    heights agree, else ``wanted`` (another walk)."""
    if built is None or abs(built[4] - wanted[4]) > FLOOR_KEEP_M:
        return wanted
    return (min(built[0], wanted[0]), min(built[1], wanted[1]), max(built[2], wanted[2]), max(built[3], wanted[3]),
            wanted[4])


def _smooth(x, half):
    """Moving average along axis 0 with edge padding (window ``2 * half + 1`` frames)."""
    if half <= 0 or len(x) < 2:
        return x.copy()
    pad = np.concatenate([np.repeat(x[:1], half, 0), x, np.repeat(x[-1:], half, 0)])
    c = np.cumsum(np.concatenate([np.zeros((1,) + x.shape[1:]), pad]), axis=0)
    return (c[2 * half + 1:] - c[:-2 * half - 1]) / (2 * half + 1)


class FollowCamera:
    """A camera that keeps the walker in view.

    Each frame the focal point moves to the root's smoothed ground-plane position (at the mean
    root height); the position keeps its current offset from the focal point, so a user's
    rotation or zoom with the mouse is kept while the camera tracks. The first view is a
    three-quarter side view, perpendicular to the main walking direction (principal axis of the
    root's ground track) and raised by ``elevation`` degrees. Smoothing over about half a second
    stops the view from bobbing with each step.

    Parameters
    ----------
    renderer : pyvista.Renderer
    motion : Motion
    distance : float
        Metres from the focal point (4.2 m shows a standing adult with margin at a 30 degree
        view angle).
    elevation, azimuth : float
        Degrees above the ground plane; degrees around the up axis from the pure side view.
    follow : bool
        When False, :meth:`update` leaves the camera alone (free camera).
    """

    def __init__(self, renderer: pv.Renderer, motion: Motion, *, distance: float = 4.2, elevation: float = 12.0,
                 azimuth: float = 35.0, follow: bool = True) -> None:
        self.renderer = renderer
        self.follow = bool(follow)
        self.distance = float(distance)
        self.elevation = float(elevation)
        self.azimuth = float(azimuth)
        self.set_motion(motion)
        self.reset()

    def set_motion(self, motion: Motion) -> None:
        root = motion.positions[:, 0]
        half = max(1, int(round(motion.fps * 0.25)))
        target = _smooth(root, half)
        target[:, 1] = float(np.mean(root[:, 1])) * 0.85
        self._targets = target
        ground = root[:, [0, 2]] - root[:, [0, 2]].mean(0)
        if len(ground) > 1 and np.ptp(ground, axis=0).max() > 1e-6:
            _, _, vt = np.linalg.svd(ground, full_matrices=False)
            d = vt[0]
        else:
            d = np.array([0.0, 1.0])
        self._walk_dir = np.array([d[0], 0.0, d[1]])

    def initial_offset(self) -> np.ndarray:
        """Camera position minus focal point for the default view, shape (3,)."""
        side = np.cross(UP, self._walk_dir)  # horizontal, perpendicular to the walk
        a = np.radians(self.azimuth)
        horiz = np.cos(a) * side + np.sin(a) * self._walk_dir
        e = np.radians(self.elevation)
        return self.distance * (np.cos(e) * horiz + np.sin(e) * UP)

    def preset(self, kind: str) -> tuple[np.ndarray, tuple[float, float, float]]:
        """Offset and view-up of a ``"side"``, ``"front"`` or ``"top"`` view of the walk, at the
        current distance (the walk's own direction, not the world's axes).

        Returns
        -------
        (ndarray of shape (3,), tuple of 3 float)
        """
        d = float(np.linalg.norm(self.offset)) or self.distance
        side = np.cross(UP, self._walk_dir)
        if kind == "side":
            return d * side, tuple(UP)
        if kind == "front":
            return d * self._walk_dir, tuple(UP)
        if kind == "top":
            return d * UP, tuple(self._walk_dir)
        raise MotionViewerError(f"camera preset must be side, front or top; got {kind!r}")

    def reset(self, frame: int = 0) -> None:
        """Back to the default view at ``frame``."""
        cam = self.renderer.camera
        focal = self._targets[min(max(int(frame), 0), len(self._targets) - 1)]
        cam.focal_point = tuple(focal)
        cam.position = tuple(focal + self.initial_offset())
        cam.up = tuple(UP)
        self.renderer.reset_camera_clipping_range()

    @property
    def offset(self) -> np.ndarray:
        cam = self.renderer.camera
        return np.asarray(cam.position) - np.asarray(cam.focal_point)

    def set_offset(self, offset: npt.ArrayLike, view_up: Sequence[float] | None = None) -> None:
        """Place the camera at ``offset`` from the current focal point (used to link cameras)."""
        cam = self.renderer.camera
        cam.position = tuple(np.asarray(cam.focal_point) + np.asarray(offset, float))
        if view_up is not None:
            cam.up = tuple(view_up)
        self.renderer.reset_camera_clipping_range()

    def update(self, frame: int) -> None:
        """Track the walker at ``frame`` (does nothing when not following)."""
        if not self.follow:
            return
        offset = self.offset
        focal = self._targets[min(max(int(frame), 0), len(self._targets) - 1)]
        cam = self.renderer.camera
        cam.focal_point = tuple(focal)
        cam.position = tuple(focal + offset)
        self.renderer.reset_camera_clipping_range()


class _Trail:
    """The last ``length`` positions of one joint as a polyline, updated in place."""

    def __init__(self, plotter, joint, color, length, name):
        import pyvista as pv

        self.joint = joint
        self.length = int(length)
        self.mesh = pv.PolyData(np.zeros((self.length, 3)))
        self.mesh.lines = np.concatenate([[self.length], np.arange(self.length)]).astype(np.int64)
        self.actor = plotter.add_mesh(self.mesh, color=color, line_width=3, name=name, reset_camera=False,
                                      render=False, lighting=False, pickable=False)
        self._points = self.mesh.points

    def update(self, positions, frame):
        idx = np.clip(np.arange(frame - self.length + 1, frame + 1), 0, len(positions) - 1)
        self._points[:] = positions[idx, self.joint]  # type: ignore[index]  # pyvista_ndarray's stub takes no slice
        self.mesh.GetPoints().Modified()


class Stage:
    """Everything one viewport shows of one clip.

    Parameters
    ----------
    plotter : pyvista.Plotter or pyvistaqt.QtInteractor
    motion : Motion
        Canonical joint names give the left/right colours and the trail joints (the ankles,
        ``l_ankle``/``r_ankle``; other skeletons get no trails).
    subplot : int, optional
        Column of a ``shape=(1, N)`` plotter to draw into.
    caption : str, optional
        Text in the upper-left corner (defaults to the motion's name).
    color : tuple of 3 int, optional
        Centre-line colour of the skeleton (see :class:`SkeletonActor`).
    trails : bool
        Draw the ankles' path over the last ``trail_seconds`` (in seconds, so clips at 30 and
        120 fps draw trails of the same duration).
    follow : bool
        Start with a follow camera (else free).
    font_size : int
        Caption height in pixels.
    """

    def __init__(self, plotter: pv.Plotter, motion: Motion, *, subplot: int | None = None, caption: str | None = None,
                 color: tuple | None = None, trails: bool = True, trail_seconds: float = 1.5,
                 follow: bool = True, floor: bool = True, font_size: int = 15) -> None:
        self.plotter = plotter
        self.subplot = subplot
        self._color = color
        self._trails_on = bool(trails)
        self._trail_seconds = float(trail_seconds)
        self._floor_on = bool(floor)
        self._font_size = int(font_size)
        self._name = f"stage{'' if subplot is None else subplot}"
        self._activate()
        self.renderer = plotter.renderer
        self.renderer.set_background(BACKGROUND)
        # set_motion, called at the end of __init__, sets these three: never None once built
        self.motion: Motion = None  # type: ignore[assignment]
        self.skeleton: SkeletonActor = None  # type: ignore[assignment]
        self.trails: list[_Trail] = []
        self.camera: FollowCamera = None  # type: ignore[assignment]
        self._caption_actor: Any = None
        self._caption_text: str | None = None
        self._floor_key: tuple | None = None
        #: floors built so far (a new result of the same walk keeps its floor; tests count them)
        self.n_floor_builds = 0
        self.frame = 0
        #: translucent skeletons drawn with this one: key -> (SkeletonActor, Motion)
        self.ghosts: dict[str, tuple[SkeletonActor, Motion]] = {}
        self.colour_bar: ColourBar | None = None  # built on first use
        self._skeleton_visible = True
        self._trails_wanted = True
        self.set_motion(motion, caption=caption, follow=follow)

    def _activate(self):
        if self.subplot is not None:
            self.plotter.subplot(0, self.subplot)

    def set_motion(self, motion: Motion, caption: str | None = None, follow: bool | None = None,
                   reset_camera: bool = True) -> None:
        """Show another clip; actors are rebuilt only when the skeleton changes.

        Parameters
        ----------
        motion : Motion
        caption : str, optional
        follow : bool, optional
            Keep the current follow setting when None.
        reset_camera : bool
            Back to the default view (else keep the user's camera offset).
        """
        if motion.n_frames < 1:
            raise MotionViewerError(f"{motion.name}: no frames to show")
        self._activate()
        same_skeleton = (self.skeleton is not None and self.skeleton.joint_names == motion.joint_names
                         and self.skeleton.parents == motion.parents and self.motion.fps == motion.fps)
        if not same_skeleton:
            if self.skeleton is not None:
                self.skeleton.remove()
            self.skeleton = SkeletonActor(self.plotter, motion.joint_names, motion.parents, color=self._color,
                                          name=f"{self._name}-skeleton")
            for t in self.trails:
                self.plotter.remove_actor(t.actor, render=False)
            self.trails = []
            if self._trails_on:
                for side in ("l", "r"):
                    name = f"{side}_ankle"
                    if name in motion.joint_names:
                        color = SIDE_COLORS["left" if side == "l" else "right"]
                        self.trails.append(_Trail(self.plotter, motion.joint_names.index(name), color,
                                                  max(2, int(round(self._trail_seconds * motion.fps))), f"{self._name}-trail-{side}"))
        self.motion = motion
        if self._floor_on:
            # a new result for the same walk (an alpha change) keeps its floor: rebuilding the
            # floor meshes would cost more than the synthesis itself
            key = _floor_key(motion)
            if not _floor_fits(self._floor_key, key):
                key = _floor_union(self._floor_key, key)
                add_floor(self.plotter, motion, name=f"{self._name}-floor", extent=key[:4])
                self._floor_key = key
                self.n_floor_builds += 1
        if self.camera is None:
            self.camera = FollowCamera(self.renderer, motion, follow=True if follow is None else follow)
        else:
            offset = self.camera.offset
            self.camera.set_motion(motion)
            if follow is not None:
                self.camera.follow = bool(follow)
            if reset_camera:
                self.camera.reset()
            else:
                self.camera.set_offset(offset)
        self.set_caption(motion.name if caption is None else caption)
        self.frame = -1
        self.show_frame(0)

    def set_caption(self, text: str) -> None:
        """Replace the upper-left caption.

        A text actor at a fixed font size in normalised viewport coordinates, anchored by its
        top-left corner: pyvista's corner annotation (``position="upper_left"``) shrinks long
        captions, so captions of different lengths would get different sizes.
        """
        self._activate()
        text = str(text)
        if self._caption_actor is not None and self._caption_text == text:
            return
        if self._caption_actor is not None:
            self._caption_actor.SetInput(text)
            self._caption_text = text
            return
        actor = self.plotter.add_text(text, position=(0.015, 0.985), viewport=True, font_size=self._font_size,
                                      color="white", name=f"{self._name}-caption", render=False)
        prop = actor.GetTextProperty()
        prop.SetFontSize(self._font_size)  # pyvista doubles font_size on this path; set pixels directly
        prop.SetVerticalJustificationToTop()
        prop.SetJustificationToLeft()
        self._caption_actor = actor
        self._caption_text = text

    def clamp(self, frame: int) -> int:
        """``frame`` limited to the clip's frames."""
        return min(max(int(frame), 0), self.motion.n_frames - 1)

    def show_frame(self, frame: int) -> int:
        """Pose the skeleton, trails and camera at ``frame`` (clamped); does not render.

        Returns
        -------
        int
            The frame shown.
        """
        f = self.clamp(frame)
        pos = self.motion.positions
        self.skeleton.update(pos[f])
        for actor, motion in self.ghosts.values():
            actor.update(motion.positions[min(f, motion.n_frames - 1)])
        for t in self.trails:
            t.update(pos, f)
        self.camera.update(f)
        self.frame = f
        return f

    def set_ghost(self, key: str, motion: Motion, color: tuple, opacity: float = 0.3,
                  visible: bool = True) -> None:
        """Draw ``motion`` as a translucent one-colour skeleton beside this one, on the same frames
        (e.g. clip A and clip B in A's timing behind the synthesised walk). A ghost of the same
        skeleton keeps its actors; only its motion changes."""
        self._activate()
        old = self.ghosts.get(key)
        if old is not None and old[0].joint_names == tuple(motion.joint_names) and old[0].parents == tuple(motion.parents):
            actor = old[0]
        else:
            if old is not None:
                old[0].remove()
            actor = SkeletonActor(self.plotter, motion.joint_names, motion.parents, joint_size=7.0, bone_width=4.0,
                                  name=f"{self._name}-ghost-{key}", outline=True)
        actor.set_base_color(color)
        actor.set_opacity(opacity)
        self.ghosts[key] = (actor, motion)
        self.set_ghost_visible(key, visible)
        actor.update(motion.positions[min(max(self.frame, 0), motion.n_frames - 1)])

    def set_ghost_visible(self, key: str, visible: bool) -> None:
        if key in self.ghosts:
            self.ghosts[key][0].set_visible(visible)

    def set_skeleton_style(self, visible: bool = True, opacity: float = 1.0, color: tuple | None = None,
                           keep_colors: bool = False) -> None:
        """The clip's own skeleton shown or hidden (its ankle trails with it), its opacity, and one
        colour or None for the side colours (``keep_colors``: joints coloured by a value keep
        those colours until :meth:`reset_colors`)."""
        self.skeleton.set_visible(visible)
        self.skeleton.set_opacity(opacity)
        self.skeleton.set_base_color(color, apply=not keep_colors)
        self._skeleton_visible = bool(visible)
        self.set_trails_visible(self._trails_wanted)

    def set_trails_visible(self, visible: bool) -> None:
        """Ankle trails on or off (drawn only while the skeleton itself is shown)."""
        self._trails_wanted = bool(visible)
        for t in self.trails:
            t.actor.SetVisibility(self._trails_wanted and self._skeleton_visible)

    def show_colour_bar(self, title: str, clim: tuple, step: float | None = None, cmap: str = "energy") -> None:
        """A drawn colour bar (:class:`~motionviewer.render.colour_bar.ColourBar`) for the joints'
        values over ``clim`` in colour map ``cmap``, built on first use."""
        if self.colour_bar is None:
            self.colour_bar = ColourBar(self.renderer)
        self.colour_bar.show(title, clim, step, cmap=cmap)

    def hide_colour_bar(self) -> None:
        if self.colour_bar is not None:
            self.colour_bar.hide()

    def set_joint_colors(self, values: npt.ArrayLike, clim: tuple[float, float] | None = None,
                         cmap: str = "energy") -> None:
        """Colour the joints by one value per joint (see :meth:`SkeletonActor.set_joint_colors`)."""
        self.skeleton.set_joint_colors(values, clim=clim, cmap=cmap)

    def reset_colors(self) -> None:
        self.skeleton.reset_colors()
