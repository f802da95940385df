"""A skeleton drawn as joints and bones whose points are updated in place each frame."""

from __future__ import annotations

import logging
from typing import Any, Sequence

import numpy as np

from motionviewer.core.errors import MotionViewerError
from motionviewer.core.skeleton import side_of

__all__ = ["SkeletonActor", "SIDE_COLORS", "side_colors", "values_to_rgb"]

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


def values_to_rgb(values: Any, cmap: str = "inferno", clim: tuple | None = None) -> np.ndarray:
    """Map scalar values through a matplotlib-free colour ramp.

    The ramp is a fixed 5-stop approximation of *inferno* (dark purple -> yellow) so that render
    does not import matplotlib just for a colour map; brighter means more energy.

    Parameters
    ----------
    values : array_like, shape (n,)
    cmap : str
        Only ``"inferno"`` is offered.
    clim : (float, float), optional
        Value range mapped onto the ramp; default ``(0, max(values))``.

    Returns
    -------
    ndarray of uint8, shape (n, 3)
    """
    if cmap != "inferno":
        raise MotionViewerError(f"unknown colour map {cmap!r}: only 'inferno' is available")
    v = np.asarray(values, dtype=float).ravel()
    if v.size and not np.all(np.isfinite(v)):
        raise MotionViewerError("joint colour values must be finite")
    lo, hi = (0.0, float(v.max()) if v.size else 1.0) if clim is None else (float(clim[0]), float(clim[1]))
    span = hi - lo if hi > lo else 1.0
    t = np.clip((v - lo) / span, 0.0, 1.0)
    stops = np.array([[40, 20, 70], [120, 28, 109], [187, 55, 84], [237, 105, 37], [252, 255, 164]], float)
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
    """

    def __init__(self, plotter: Any, joint_names: Sequence[str], parents: Sequence[int], *,
                 color: tuple | None = None, joint_size: float = 11.0, bone_width: float = 6.0,
                 name: str = "skeleton") -> None:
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

    def set_joint_colors(self, values: Any, clim: tuple | None = None) -> None:
        """Colour joints (and the bone into each joint) by a scalar, e.g. a component's energy.

        Parameters
        ----------
        values : array_like, shape (n_joints,)
            One value per joint, mapped through :func:`values_to_rgb`.
        clim : (float, float), optional
            Value range of the colour ramp; default ``(0, max(values))``.
        """
        v = np.asarray(values, dtype=float).ravel()
        if v.shape != (self.n_joints,):
            raise MotionViewerError(f"expected {self.n_joints} joint values, got {v.shape[0]}")
        self._set_rgb(values_to_rgb(v, clim=clim))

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
        if apply:
            self.reset_colors()

    def set_opacity(self, opacity: float) -> None:
        """Opacity of joints and bones, 0 (invisible) to 1."""
        for a in (self.joint_actor, self.bone_actor):
            a.GetProperty().SetOpacity(float(opacity))

    def set_visible(self, visible: bool) -> None:
        for a in (self.joint_actor, self.bone_actor):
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
