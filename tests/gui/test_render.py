"""The Qt-free renderer: skeleton actors updated in place, stages, off-screen scenes, on real clips."""

from __future__ import annotations

import numpy as np
import pytest

from motionviewer.core.errors import MotionViewerError, ParameterError
from motionviewer.core.io import load_motion
from motionviewer.core.skeleton import map_to_canonical
from motionviewer.render import BACKGROUND, SIDE_COLORS, Scene, frame_indices, render_frames, side_pixel_counts, values_to_rgb


def color_pixels(img, rgb, tol=40):
    """Number of pixels within ``tol`` (per channel) of ``rgb``."""
    return int(np.all(np.abs(img.astype(int) - np.array(rgb)) <= tol, axis=-1).sum())


@pytest.fixture(scope="module")
def normal(bandai_normal):
    return map_to_canonical(load_motion(bandai_normal))


@pytest.fixture(scope="module")
def happy(cmu_happy):
    return map_to_canonical(load_motion(cmu_happy))


def test_scene_draws_both_sides_in_every_column(normal, happy, tmp_path):
    with Scene([normal, happy], ["normal", "happy"], size=(640, 320)) as scene:
        img = scene.render(30)
        path = tmp_path / "shot.png"
        scene.save_png(path, 30)
    assert img.shape == (320, 640, 3) and img.dtype == np.uint8
    for half in (img[:, :320], img[:, 320:]):
        # both sides of the body are visible and the background fills much of the view
        counts = side_pixel_counts(half)
        assert counts["left"] > 150 and counts["right"] > 150, counts
        assert color_pixels(half, BACKGROUND, tol=8) > 0.2 * half.shape[0] * half.shape[1]
    from PIL import Image

    assert np.array_equal(np.asarray(Image.open(path))[:, :, :3], img)
    assert not list(tmp_path.glob("*.part*"))


def test_skeleton_moves_with_the_frame(normal):
    blank = np.full((50, 50, 3), BACKGROUND, np.uint8)
    assert side_pixel_counts(blank) == {"left": 0, "right": 0}
    with Scene([normal], size=(320, 320), follow=False) as scene:
        stage = scene.stages[0]
        a = scene.render(0)
        pts0 = np.array(stage.skeleton._points)
        b = scene.render(40)
        pts40 = np.array(stage.skeleton._points)
    assert np.allclose(pts0, normal.positions[0]) and np.allclose(pts40, normal.positions[40])
    assert np.abs(a.astype(int) - b.astype(int)).sum() > 0


def test_follow_camera_tracks_the_root(normal):
    with Scene([normal], size=(320, 320)) as scene:
        cam = scene.stages[0].renderer.camera
        scene.render(0)
        off0 = np.subtract(cam.position, cam.focal_point)
        f0 = np.array(cam.focal_point)
        scene.render(150)
        off1 = np.subtract(cam.position, cam.focal_point)
        f1 = np.array(cam.focal_point)
    travelled = np.linalg.norm(normal.positions[150, 0, [0, 2]] - normal.positions[0, 0, [0, 2]])
    assert travelled > 2.0  # the walk covers metres
    assert np.linalg.norm((f1 - f0)[[0, 2]]) == pytest.approx(travelled, rel=0.2)
    assert np.allclose(off0, off1)


def test_joint_colours_follow_values(normal):
    with Scene([normal], size=(200, 200)) as scene:
        sk = scene.stages[0].skeleton
        values = np.arange(sk.n_joints, dtype=float)
        sk.set_joint_colors(values)
        rgb = np.array(sk._joints.point_data["rgb"])
        assert np.array_equal(rgb, values_to_rgb(values))
        assert rgb[-1].sum() > rgb[0].sum()  # brighter is more
        sk.reset_colors()
        assert tuple(sk._joints.point_data["rgb"][normal.joint_names.index("l_knee")]) == SIDE_COLORS["left"]
        with pytest.raises(MotionViewerError, match="joint values"):
            sk.set_joint_colors(values[:-1])
        with pytest.raises(MotionViewerError, match="shape"):
            sk.update(np.zeros((3, 3)))


def test_clips_follow_the_first_clock(normal, happy):
    assert frame_indices([normal, happy], 30) == [30, 120]  # 1 s at 30 and at 120 fps
    assert frame_indices([happy, normal], 10 ** 6) == [happy.n_frames - 1, normal.n_frames - 1]


def test_render_frames_yields_and_closes(normal):
    import pyvista as pv

    frames = list(render_frames([normal], size=(160, 120), frames=[0, 5, 10]))
    assert len(frames) == 3 and all(f.shape == (120, 160, 3) for f in frames)
    assert not any(getattr(p, "ren_win", None) for p in pv.plotting.plotter._ALL_PLOTTERS.values())


def test_bad_scene_arguments(normal):
    with pytest.raises(ParameterError, match="1 to 6"):
        Scene([])
    with pytest.raises(ParameterError, match="captions"):
        Scene([normal], ["a", "b"])
    with pytest.raises(ParameterError, match="16..8192"):
        Scene([normal], size=(4, 4))
