"""The CMU ASF/AMC reader: conventions on hand-checkable skeletons, and agreement with the BVH
conversion of the same real take."""

from __future__ import annotations

import numpy as np
import pytest

from motionviewer.core.errors import MotionFormatError
from motionviewer.core.io import load_motion
from motionviewer.core.io.asfamc import (
    CMU_ASF_MAPPING, find_asf, forward_kinematics, load_asf_amc, parse_amc, parse_asf, read_asf,
)
from motionviewer.core.skeleton import find_mapping, map_to_canonical

TINY_ASF = """# a two-bone arm
:version 1.10
:name tiny
:units
  mass 1.0
  length 1.0
  angle deg
:documentation
  anything at all
:root
  order TX TY TZ RX RY RZ
  axis XYZ
  position 0 0 0
  orientation 0 0 0
:bonedata
  begin
    id 1
    name upper
    direction 1 0 0
    length 2
    axis 0 0 0 XYZ
    dof rz
    limits (-180 180)
  end
  begin
    id 2
    name lower
    direction 1 0 0
    length 1
    axis 0 0 90 XYZ
    dof rx ry
    limits (-180 180)
           (-180 180)
  end
:hierarchy
  begin
    root upper
    upper lower
  end
"""


def _amc(rows):
    out = ["# comment", ":FULLY-SPECIFIED", ":DEGREES"]
    for i, (root, upper, lower) in enumerate(rows, start=1):
        out += [str(i), "root " + " ".join(map(str, root)), f"upper {upper}", "lower " + " ".join(map(str, lower))]
    return "\n".join(out) + "\n"


def test_tiny_rest_pose_is_the_sum_of_directions():
    sk = parse_asf(TINY_ASF)
    assert sk.order == ["upper", "lower"]
    assert sk.bones["lower"].limits == [(-180.0, 180.0), (-180.0, 180.0)]
    pos, names, parents = forward_kinematics(sk)
    assert names == ["root", "upper", "lower", "lower_End"]
    assert parents == [-1, 0, 1, 2]
    # each joint is named by the bone that starts there
    np.testing.assert_allclose(pos[0], [[0, 0, 0], [0, 0, 0], [2, 0, 0], [3, 0, 0]], atol=1e-12)


def test_tiny_rotations_follow_the_cmu_convention():
    sk = parse_asf(TINY_ASF)
    amc = parse_amc(_amc([((1, 2, 3, 0, 0, 0), 90, (0, 0)), ((0, 0, 0, 0, 0, 0), 0, (0, 90))]), sk)
    pos, _, _ = forward_kinematics(sk, amc)
    # frame 1: upper's tip at root + Rz(90) (2,0,0) = (1, 4, 3); lower unrotated continues along y
    np.testing.assert_allclose(pos[0, 2], [1, 4, 3], atol=1e-9)
    np.testing.assert_allclose(pos[0, 3], [1, 5, 3], atol=1e-9)
    # frame 2: lower's axis is C = Rz(90), so its ry = 90 is L = C Ry(90) C^-1, a turn about
    # C @ y = -x, which leaves its direction (1, 0, 0) where it was
    np.testing.assert_allclose(pos[1, 3], [3, 0, 0], atol=1e-9)


def test_dof_order_is_the_order_of_application():
    base = TINY_ASF.replace("dof rx ry", "dof ry rx")
    sk = parse_asf(base)
    amc = parse_amc(_amc([((0, 0, 0, 0, 0, 0), 0, (30, 40))]), sk)  # now ry=30, rx=40
    pos, _, _ = forward_kinematics(sk, amc)
    from scipy.spatial.transform import Rotation

    c = Rotation.from_euler("xyz", [0, 0, 90], degrees=True).as_matrix()
    m = Rotation.from_euler("yx", [30, 40], degrees=True).as_matrix()
    np.testing.assert_allclose(pos[0, 3] - pos[0, 2], c @ m @ c.T @ [1, 0, 0], atol=1e-12)


def test_units_radians_and_length(tmp_path):
    asf = TINY_ASF.replace("angle deg", "angle rad").replace("length 1.0\n", "length 0.5\n")
    (tmp_path / "t.asf").write_text(asf)
    amc = _amc([((0, 0, 0, 0, 0, 0), np.pi / 2, (0, 0))]).replace(":DEGREES\n", "")
    (tmp_path / "t_01.amc").write_text(amc)
    m = load_motion(tmp_path / "t_01.amc")
    assert m.meta["format"] == "asf/amc"
    assert m.meta["scale"] == pytest.approx(0.0254 / 0.5)
    assert m.fps == 120.0
    # upper (length 2 units) turned 90 degrees about z: its tip is 2 units up
    np.testing.assert_allclose(m.positions[0, 2], [0, 2 * 0.0254 / 0.5, 0], atol=1e-12)
    m30 = load_asf_amc(tmp_path / "t_01.amc", fps=30, scale=1.0)
    assert m30.fps == 30.0
    np.testing.assert_allclose(m30.positions[0, 2], [0, 2, 0], atol=1e-12)


def test_asf_alone_is_its_rest_pose(tmp_path):
    (tmp_path / "t.asf").write_text(TINY_ASF)
    m = load_motion(tmp_path / "t.asf")
    assert m.n_frames == 1 and m.meta["rest_pose"]


def test_find_asf(tmp_path):
    (tmp_path / "07.asf").write_text(TINY_ASF)
    (tmp_path / "07_03.amc").write_text(_amc([((0,) * 6, 0, (0, 0))]))
    assert find_asf(tmp_path / "07_03.amc").endswith("07.asf")
    (tmp_path / "08.asf").write_text(TINY_ASF)
    (tmp_path / "x_01.amc").write_text("")
    with pytest.raises(MotionFormatError, match="no skeleton file beside it"):
        find_asf(tmp_path / "x_01.amc")
    (tmp_path / "x_01.amc").write_text(_amc([((0,) * 6, 0, (0, 0))]))
    assert load_motion(tmp_path / "x_01.amc", asf=tmp_path / "08.asf").n_frames == 1


def test_deep_chain_has_no_recursion_limit():
    n = 5000
    bones = "".join(f"begin\nname b{i}\ndirection 0 1 0\nlength 0.01\naxis 0 0 0 XYZ\ndof rx\nend\n" for i in range(n))
    hier = "root b0\n" + "".join(f"b{i} b{i + 1}\n" for i in range(n - 1))
    sk = parse_asf(f":root\norder TX TY TZ RX RY RZ\naxis XYZ\nposition 0 0 0\norientation 0 0 0\n"
                   f":bonedata\n{bones}:hierarchy\nbegin\n{hier}end\n")
    pos, names, _ = forward_kinematics(sk)
    assert len(names) == n + 2
    assert pos[0, -1, 1] == pytest.approx(n * 0.01)


# ---- real data -----------------------------------------------------------------------------

@pytest.fixture(scope="module")
def cmu01(shared_data):
    d = shared_data / "cmu-asf-amc"
    return load_motion(d / "01_01.amc"), load_motion(d / "01_01.bvh")


def test_real_01_loads(cmu01, shared_data):
    amc, _ = cmu01
    assert amc.n_frames == 2751
    assert amc.joint_names[:6] == ("root", "lhipjoint", "lfemur", "ltibia", "lfoot", "ltoes")
    assert "ltoes_End" in amc.meta["end_sites"]
    sk = read_asf(shared_data / "cmu-asf-amc" / "01.asf")
    assert sk.length_unit == 0.45 and sk.degrees and len(sk.bones) == 30
    # a standing adult: 1.4-2.0 m from the lowest toe to the top of the head
    height = amc.positions[0, :, 1].max() - amc.positions[0, :, 1].min()
    assert 1.4 < height < 2.0


def test_real_01_agrees_with_its_bvh_conversion(cmu01):
    """Same take in both formats: every mapped bone points the same way in every frame, and the
    joints match after aligning the root, except for what the conversion changed: it gives the
    thorax and the wrist bone zero length (``Neck`` and ``LeftFingerBase`` have zero offsets), which
    moves the whole upper body by the thorax (116.6 mm here)."""
    amc, bvh = cmu01
    a = map_to_canonical(amc, find_mapping(amc, CMU_ASF_MAPPING))
    # the built-in mapping passes over the BVH joints that sit on their parent (Neck on Spine1,
    # LeftFingerBase on LeftHand) for real bones; this test is
    # about the two readers agreeing, so pin the slot to the joint the ASF's lowerneck matches
    b = map_to_canonical(bvh, find_mapping(bvh, {"neck": "Neck", "l_hand": "LeftFingerBase", "r_hand": "RightFingerBase"}))
    assert a.joint_names == b.joint_names
    pa = a.positions
    pb = b.positions[1:]  # the conversion starts with one extra rest frame
    assert pa.shape == pb.shape
    ra, rb = pa - pa[:, :1], pb - pb[:, :1]
    np.testing.assert_allclose(pa[:, 0], pb[:, 0], atol=1e-4)  # the root, to the BVH's 4 decimals
    lower = [a.joint_names.index(n) for n in ("spine", "l_hip", "l_knee", "l_ankle", "l_toe",
                                              "r_hip", "r_knee", "r_ankle", "r_toe")]
    rmse_lower_mm = 1000 * np.sqrt(np.mean(np.sum((ra[:, lower] - rb[:, lower]) ** 2, axis=-1)))
    assert rmse_lower_mm < 0.5
    nk = a.joint_names.index("neck")
    upper = [a.joint_names.index(n) for n in ("head", "l_shoulder", "l_elbow", "l_wrist",
                                              "r_shoulder", "r_elbow", "r_wrist")]
    rel = (pa[:, upper] - pa[:, nk:nk + 1]) - (pb[:, upper] - pb[:, nk:nk + 1])
    assert 1000 * np.sqrt(np.mean(np.sum(rel ** 2, axis=-1))) < 0.5
    shift = np.linalg.norm(ra[:, nk] - rb[:, nk], axis=-1)
    thorax = amc.positions[:, amc.index("lowerneck")] - amc.positions[:, amc.index("thorax")]
    np.testing.assert_allclose(shift, np.linalg.norm(thorax, axis=-1), atol=1e-4)
    for j, p in enumerate(a.parents):
        if p < 0:
            continue
        va, vb = pa[:, j] - pa[:, p], pb[:, j] - pb[:, p]
        lb = np.linalg.norm(vb, axis=-1)
        if lb.min() < 1e-9:
            continue  # a bone the conversion collapsed
        cos = np.sum(va * vb, axis=-1) / (np.linalg.norm(va, axis=-1) * lb)
        assert np.degrees(np.arccos(np.clip(cos, -1, 1))).max() < 0.1, a.joint_names[j]


def test_real_11_loads(shared_data):
    m = load_motion(shared_data / "cmu-asf-amc" / "11_01.amc")
    assert m.n_frames == 597
    builtin = find_mapping(m)  # the built-in candidates know the ASF bone names
    for slot, bone in CMU_ASF_MAPPING.items():
        assert builtin.slots[slot] == bone
    assert builtin.slots["l_hip"] == "lfemur" and builtin.slots["l_knee"] == "ltibia"
    assert builtin.slots["l_ankle"] == "lfoot" and builtin.slots["l_shoulder"] == "lhumerus"
    c = map_to_canonical(m, builtin)
    assert len(c.joint_names) == 20
    # the ankles stay below the hips in every frame of a walk
    assert np.all(c.positions[:, c.joint_names.index("l_ankle"), 1] < c.positions[:, 0, 1])


def test_length_and_translation_dofs():
    """``l`` adds to the bone's length; ``tx ty tz`` move its tip in the bone's axis frame."""
    text = TINY_ASF.replace("    dof rz\n    limits (-180 180)\n", "    dof l tx\n")
    sk = parse_asf(text)
    assert sk.bones["upper"].dofs == ("l", "tx")
    amc = "1\nroot 0 0 0 0 0 0\nupper 0.5 0.25\nlower 0 0\n"
    pos, _, _ = forward_kinematics(sk, parse_amc(amc, sk))
    # upper: length 2 + 0.5 along x, plus tx = 0.25 along the (identity) axis frame's x
    np.testing.assert_allclose(pos[0, 2], [2.75, 0, 0], atol=1e-12)


def test_root_order_and_orientation():
    """The root's values follow its ``order``; ``orientation`` is the frame its rotation acts in."""
    text = TINY_ASF.replace("order TX TY TZ RX RY RZ", "order RZ TX TY TZ")
    sk = parse_asf(text)
    assert sk.root_order == ("rz", "tx", "ty", "tz")
    amc = "1\nroot 90 1 0 0\nupper 0\nlower 0 0\n"
    pos, _, _ = forward_kinematics(sk, parse_amc(amc, sk))
    np.testing.assert_allclose(pos[0, 0], [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(pos[0, 2], [1, 2, 0], atol=1e-9)  # upper turned to +y with the root
