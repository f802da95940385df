"""The BVH reader, forward kinematics and writer on hand-checkable clips and on the real files."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from motionviewer.core.errors import MotionFormatError
from motionviewer.core.io import load_motion
from motionviewer.core.io.bvh import BvhData, forward_kinematics, format_bvh, parse_bvh, read_bvh, write_bvh

ARM = """HIERARCHY
ROOT root
{
  OFFSET 1 2 3
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT elbow
  {
    OFFSET 2 0 0
    CHANNELS 2 Yrotation Zrotation
    End Site
    {
      OFFSET 1 0 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.0083333
0 0 0 0 0 0 0 0
10 0 0 90 0 0 0 90
"""


def test_forward_kinematics_by_hand():
    b = parse_bvh(ARM)
    assert b.names == ["root", "elbow"] and b.parents == [-1, 0]
    assert b.channels[1] == ("Yrotation", "Zrotation")
    pos, rot = forward_kinematics(b)
    # frame 0: position channels replace the root OFFSET (0,0,0); the chain lies along x
    np.testing.assert_allclose(pos[0], [[0, 0, 0], [2, 0, 0], [3, 0, 0]], atol=1e-12)
    # frame 1: root at (10,0,0) turned 90 deg about z (x -> y); elbow turns a further 90 about z
    np.testing.assert_allclose(pos[1], [[10, 0, 0], [10, 2, 0], [9, 2, 0]], atol=1e-9)
    np.testing.assert_allclose(rot[1, 1], Rotation.from_euler("z", 180, degrees=True).as_matrix(), atol=1e-12)


def test_channel_order_is_intrinsic():
    text = ARM.replace("Zrotation Xrotation Yrotation", "Xrotation Yrotation Zrotation").replace(
        "10 0 0 90 0 0 0 90", "0 0 0 30 40 50 0 0")
    b = parse_bvh(text)
    _, rot = forward_kinematics(b)
    want = Rotation.from_euler("XYZ", [30, 40, 50], degrees=True).as_matrix()
    np.testing.assert_allclose(rot[1, 0], want, atol=1e-12)


def test_crlf_tabs_scientific_and_bytes():
    text = ARM.replace("\n", "\r\n").replace("  ", "\t").replace("10 0 0 90", "1.0e1 0 0 9E1")
    a, b = parse_bvh(text.encode()), parse_bvh(ARM)
    np.testing.assert_array_equal(a.motion, b.motion)
    assert a.fps == pytest.approx(120.0, rel=1e-4)


def test_round_trip_and_atomic_write(tmp_path):
    b = parse_bvh(ARM)
    out = tmp_path / "arm.bvh"
    write_bvh(b, out)
    again = read_bvh(out)
    np.testing.assert_allclose(forward_kinematics(again)[0], forward_kinematics(b)[0], atol=1e-9)
    assert [p.name for p in tmp_path.iterdir()] == ["arm.bvh"]  # no temporary file left


def test_failed_write_leaves_nothing(tmp_path):
    bad = BvhData(["a"], [-1], np.zeros((1, 3)), [("Xposition",)], [], 0.1, np.zeros((1, 1)))
    bad.motion = "not an array"  # format_bvh fails half way
    with pytest.raises(Exception):
        write_bvh(bad, tmp_path / "x.bvh")
    assert list(tmp_path.iterdir()) == []


def test_errors_name_file_and_line():
    with pytest.raises(MotionFormatError) as info:
        parse_bvh(ARM.replace("0 0 0 0 0 0 0 0", "0 0 0 0 0 0 0"), "arm.bvh")
    assert info.value.line == 19 and info.value.path == "arm.bvh"
    assert str(info.value).startswith("arm.bvh:19: a frame has 7 values")


def test_real_files_load_and_round_trip(cmu_happy, bandai_normal):
    for path, n_joints, fps in ((cmu_happy, 31, 120.0), (bandai_normal, 22, 30.0)):
        b = read_bvh(path)
        assert len(b.names) == n_joints
        m = load_motion(path)
        assert m.fps == fps
        height = np.ptp(m.positions[0, :, 1])
        assert 1.3 < height < 2.0  # the unit guess makes a standing adult
        again = parse_bvh(format_bvh(b))
        np.testing.assert_allclose(forward_kinematics(again)[0], forward_kinematics(b)[0], atol=1e-3)
