"""A skeleton drawn as joints and bones whose points are updated in place each frame."""

from __future__ import annotations

import logging
from typing import Any, Sequence

import numpy as np

from motionviewer.core.errors import MotionViewerError
from motionviewer.core.skeleton import side_of

__all__ = ["SkeletonActor", "SIDE_COLORS", "side_colors", "values_to_rgb", "CMAPS"]

log = logging.getLogger(__name__)

#: RGB 0-255 per side: saturated blue for left, orange-red for right, light grey for the centre line,
#: chosen to stay distinguishable from each other, from the dark background and from the grey floor
#: (tests look for these colours in screenshots).
SIDE_COLORS = {
    "left": (40, 140, 255),
    "right": (255, 90, 40),
    "centre": (235, 235, 235),
}


def side_colors(joint_names: Sequence[str], centre: tuple | None = None) -> np.ndarray:
    """RGB per joint by body side.

    Parameters
    ----------
    joint_names : sequence of str, length n_joints
        Canonical slot names (``l_*`` left, ``r_*`` right, anything else centre).
    centre : tuple of 3 int, optional
        Colour of the centre joints (default :data:`SIDE_COLORS` ``["centre"]``).

    Returns
    -------
    ndarray of uint8, shape (n_joints, 3)
    """
    table: dict[str, tuple[int, ...]] = dict(SIDE_COLORS)
    if centre is not None:
        table["centre"] = tuple(int(c) for c in centre)
    return np.array([table[side_of(n)] for n in joint_names], dtype=np.uint8).reshape(-1, 3)


#: the colour maps of joints coloured by a value: matplotlib's perceptually uniform maps, sampled
#: at 9 stops from 0.3 (energy: 0.35) to 1.0 of their range. The dark first third is cut on purpose:
#: on the dark background (30, 32, 40) inferno's low end made a coloured skeleton almost vanish
#: (issue 23); from 0.3 up every colour is at least about 3 times brighter than the background.
#: Two maps, so that the two colourings are not read as one scale: *energy* (how much a
#: component uses a joint, in A's and B's views) is viridis, blue to yellow; *distance* (the
#: result's joints from A or B, in mm) is plasma, magenta to yellow. Baked in rather than read
#: from matplotlib at run time, which would cost the viewer's start-up about 0.3 s for two
#: tables; tests/gui/test_issue23.py checks them against matplotlib's own maps.
CMAPS = {
    "energy": ("viridis", 0.35, [(47, 108, 142), (39, 128, 142), (32, 147, 140), (34, 167, 133), (56, 185, 119),
                                 (96, 202, 96), (147, 215, 65), (202, 225, 31), (253, 231, 37)]),
    "distance": ("plasma", 0.3, [(143, 13, 164), (173, 39, 147), (197, 64, 126), (218, 90, 106), (234, 116, 87),
                                 (247, 144, 68), (253, 177, 48), (251, 211, 36), (240, 249, 33)]),
}


def values_to_rgb(values: Any, cmap: str = "energy", clim: tuple | None = None) -> np.ndarray:
    """Map scalar values through one of :data:`CMAPS` (brighter means more).

    Parameters
    ----------
    values : array_like, shape (n,)
    cmap : {"energy", "distance"}
        The colouring's map (see :data:`CMAPS`).
    clim : (float, float), optional
        Value range mapped onto the ramp; default ``(0, max(values))``.

    Returns
    -------
    ndarray of uint8, shape (n, 3)
    """
    if cmap not in CMAPS:
        raise MotionViewerError(f"unknown colour map {cmap!r}: the maps are {', '.join(CMAPS)}")
    v = np.asarray(values, dtype=float).ravel()
    if v.size and not np.all(np.isfinite(v)):
        raise MotionViewerError("joint colour values must be finite")
    lo, hi = (0.0, float(v.max()) if v.size else 1.0) if clim is None else (float(clim[0]), float(clim[1]))
    span = hi - lo if hi > lo else 1.0
    t = np.clip((v - lo) / span, 0.0, 1.0)
    stops = np.array(CMAPS[cmap][2], float)
    x = np.linspace(0.0, 1.0, len(stops))
    rgb = np.stack([np.interp(t, x, stops[:, c]) for c in range(3)], axis=1)
    return np.round(rgb).astype(np.uint8)


class SkeletonActor:
    """Joints (shader-drawn spheres) and bones (lines drawn as tubes) of one skeleton.

    Both actors share one ``vtkPoints`` object, so :meth:`update` writes the ``(J, 3)`` frame
    into it once and marks it modified: no mesh is rebuilt per frame (measured here on llvmpipe,
    rebuilding costs about 100 ms a frame more for three viewports; see
    ``benchmarks/frame_time.py``). Spheres and tubes are drawn by the shaders
    (``render_points_as_spheres``/``render_lines_as_tubes``) rather than as glyph geometry,
    which is the cheaper choice on a software renderer.

    Parameters
    ----------
    plotter : pyvista.Plotter or pyvistaqt.QtInteractor
        The renderer to add to; for a multi-viewport plotter, select the subplot first.
    joint_names : sequence of str, length n_joints
    parents : sequence of int, length n_joints
        Parent index per joint, ``-1`` for the root.
    color : tuple of 3 int, optional
        Colour of the centre-line joints and bones (left and right keep :data:`SIDE_COLORS`).
    joint_size, bone_width : float
        Point size and line width in pixels.
    name : str
        Prefix of the actor names in the plotter.
    outline : bool
        Also draw the bones as thin opaque lines in the skeleton's colour, whatever its opacity:
        a ghost at 30% behind the result kept its place but not its shape (issue 23); the line
        keeps it readable while the translucent tubes still say "a ghost".
    """

    def __init__(self, plotter: Any, joint_names: Sequence[str], parents: Sequence[int], *,
                 color: tuple | None = None, joint_size: float = 11.0, bone_width: float = 6.0,
                 name: str = "skeleton", outline: bool = False) -> None:
        import pyvista as pv

        self.joint_names = tuple(joint_names)
        self.parents = tuple(int(p) for p in parents)
        if len(self.joint_names) != len(self.parents):
            raise MotionViewerError(f"{len(self.joint_names)} joint names but {len(self.parents)} parents")
        n = len(self.joint_names)
        self._plotter = plotter
        self._side_rgb = side_colors(self.joint_names, color)
        self._base_rgb = self._side_rgb.copy()
        self._joints = pv.PolyData(np.zeros((n, 3)))
        bones = [(p, j) for j, p in enumerate(self.parents) if p >= 0]
        self._bone_child = np.array([j for _, j in bones], dtype=int)
        lines = np.array([[2, p, j] for p, j in bones], dtype=np.int64).ravel()
        self._bones = pv.PolyData()
        self._bones.SetPoints(self._joints.GetPoints())  # one vtkPoints for both actors
        self._bones.lines = lines
        self._joints.point_data["rgb"] = self._base_rgb.copy()
        self._bones.cell_data["rgb"] = self._base_rgb[self._bone_child].copy()
        self.bone_actor = plotter.add_mesh(self._bones, scalars="rgb", rgb=True, line_width=bone_width,
                                           render_lines_as_tubes=True, name=f"{name}-bones",
                                           reset_camera=False, render=False, lighting=True)
        self.joint_actor = plotter.add_mesh(self._joints, scalars="rgb", rgb=True, point_size=joint_size,
                                            render_points_as_spheres=True, name=f"{name}-joints",
                                            reset_camera=False, render=False)
        self.outline_actor = None
        if outline:
            lines_only = pv.PolyData()
            lines_only.SetPoints(self._joints.GetPoints())  # the same points again: moved with the rest
            lines_only.lines = lines
            self.outline_actor = plotter.add_mesh(lines_only, color=tuple(int(c) for c in self._base_rgb[0]),
                                                  line_width=2, name=f"{name}-outline", reset_camera=False,
                                                  render=False, lighting=False, pickable=False)
        self._points = self._joints.points  # numpy view onto the shared vtkPoints

    @property
    def n_joints(self) -> int:
        return len(self.joint_names)

    def update(self, frame_positions: Any) -> None:
        """Move the skeleton to one frame.

        Parameters
        ----------
        frame_positions : array_like, shape (n_joints, 3)
            Joint positions in metres.
        """
        pos = np.asarray(frame_positions, dtype=float)
        if pos.shape != (self.n_joints, 3):
            raise MotionViewerError(f"expected a frame of shape ({self.n_joints}, 3), got {pos.shape}")
        self._points[:] = pos  # type: ignore[index]  # pyvista_ndarray's stub takes no slice
        self._joints.GetPoints().Modified()

    def set_joint_colors(self, values: Any, clim: tuple | None = None, cmap: str = "energy") -> None:
        """Colour joints (and the bone into each joint) by a scalar, e.g. a component's energy.

        Parameters
        ----------
        values : array_like, shape (n_joints,)
            One value per joint, mapped through :func:`values_to_rgb`.
        clim : (float, float), optional
            Value range of the colour ramp; default ``(0, max(values))``.
        cmap : str
            A map of :data:`CMAPS` (the colouring's own).
        """
        v = np.asarray(values, dtype=float).ravel()
        if v.shape != (self.n_joints,):
            raise MotionViewerError(f"expected {self.n_joints} joint values, got {v.shape[0]}")
        self._set_rgb(values_to_rgb(v, cmap=cmap, clim=clim))

    def reset_colors(self) -> None:
        """Back to the skeleton's own colours (the left/right/centre ones, or :meth:`set_base_color`'s)."""
        self._set_rgb(self._base_rgb)

    def set_base_color(self, color: tuple | None = None, apply: bool = True) -> None:
        """One colour (r, g, b 0-255) for every joint and bone, or None for the side colours;
        shown at once unless ``apply`` is False (joints coloured by a value keep those colours
        until :meth:`reset_colors`)."""
        if color is None:
            self._base_rgb = self._side_rgb.copy()
        else:
            self._base_rgb = np.tile(np.asarray(color, dtype=np.uint8).reshape(1, 3), (self.n_joints, 1))
        if self.outline_actor is not None:
            self.outline_actor.GetProperty().SetColor(*(float(c) / 255.0 for c in self._base_rgb[0]))
        if apply:
            self.reset_colors()

    def set_opacity(self, opacity: float) -> None:
        """Opacity of joints and bones, 0 (invisible) to 1."""
        for a in (self.joint_actor, self.bone_actor):
            a.GetProperty().SetOpacity(float(opacity))

    def set_visible(self, visible: bool) -> None:
        for a in (self.joint_actor, self.bone_actor, self.outline_actor):
            if a is not None:
                a.SetVisibility(bool(visible))

    @property
    def visible(self) -> bool:
        return bool(self.joint_actor.GetVisibility())

    @property
    def opacity(self) -> float:
        return float(self.joint_actor.GetProperty().GetOpacity())

    def _set_rgb(self, rgb: np.ndarray) -> None:
        self._joints.point_data["rgb"][:] = rgb  # type: ignore[index]  # (as above)
        self._joints.point_data.GetArray("rgb").Modified()
        self._bones.cell_data["rgb"][:] = rgb[self._bone_child]  # type: ignore[index]
        self._bones.cell_data.GetArray("rgb").Modified()

    def remove(self) -> None:
        """Take both actors out of the plotter."""
        self._plotter.remove_actor(self.bone_actor, render=False)
        self._plotter.remove_actor(self.joint_actor, render=False)
        if self.outline_actor is not None:
            self._plotter.remove_actor(self.outline_actor, render=False)
