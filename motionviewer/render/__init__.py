"""PyVista scenes without Qt, shared by the viewer's viewports and by off-screen export.

A skeleton is drawn by one piece of code wherever it appears:

- :class:`SkeletonActor` ``(plotter, joint_names, parents, *, color=None)``: joints and bones,
  left side blue, right side orange-red, centre line light grey (:data:`SIDE_COLORS`);
  ``.update(frame_positions (J, 3))`` writes the points in place (no mesh rebuilt);
  ``.set_joint_colors(values (J,))`` colours joints by a value (component inspector),
  ``.reset_colors()``.
- :func:`add_floor` ``(plotter, motion)``: opaque floor with a 0.5 m grid under the trajectory.
- :class:`FollowCamera` ``(renderer, motion)``: tracks the smoothed root, keeps the user's
  rotation/zoom; ``.follow = False`` frees it; ``.offset``/``.set_offset`` to link cameras.
- :class:`Stage` ``(plotter, motion, *, subplot=None, caption=None, trails=True, follow=True)``:
  one viewport = skeleton + floor + ankle trails + caption + follow camera;
  ``.show_frame(i)``, ``.set_motion(m)``, ``.set_caption(s)``, ``.set_joint_colors(v)``.
- :class:`Scene` ``(motions, captions=None, size=(w, h))`` in :mod:`motionviewer.render.offscreen`:
  N stages side by side off-screen; ``.render(frame) -> (h, w, 3) uint8``, ``.save_png(path, frame)``
  (atomic), ``.close()`` (or use it as a context manager). Every clip follows the first one's
  clock (:func:`frame_indices`).
- :class:`ColourBar` ``(renderer)``: a drawn colour bar of the joints' value ramp (the result's
  distance from A or B in mm); ``.show(title, clim, step)``, ``.hide()``.
- :func:`side_pixel_counts` ``(rgb)``: pixels of the left/right colours in an image (is a
  skeleton visible?).
- :func:`render_frames` ``(motions, captions, size, frames=None)``: generator of RGB frames for
  video export; closes its plotter when done.

Nothing here renders on its own: callers call ``plotter.render()`` once per frame after updating
every stage (a render per actor change is what makes naive PyVista animation slow).
"""

from motionviewer.render.colour_bar import ColourBar
from motionviewer.render.offscreen import Scene, frame_indices, prefer_egl, render_frames, side_pixel_counts, write_png
from motionviewer.render.skeleton import SIDE_COLORS, SkeletonActor, side_colors, values_to_rgb
from motionviewer.render.stage import BACKGROUND, FLOOR_COLOR, GRID_COLOR, FollowCamera, Stage, add_floor, floor_height

__all__ = [
    "SkeletonActor", "SIDE_COLORS", "side_colors", "values_to_rgb", "Stage", "FollowCamera", "add_floor",
    "floor_height", "Scene", "render_frames", "frame_indices", "prefer_egl", "write_png", "side_pixel_counts",
    "BACKGROUND", "FLOOR_COLOR", "GRID_COLOR", "ColourBar",
]
