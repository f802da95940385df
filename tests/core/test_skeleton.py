"""Mapping any skeleton onto the canonical 20 joints."""

from __future__ import annotations

import numpy as np
import pytest

from motionviewer.core.errors import MappingError
from motionviewer.core.io import load_motion, motion_from_bvh
from motionviewer.core.io.bvh import BvhData
from motionviewer.core.motion import Motion
from motionviewer.core.skeleton import (
    CANONICAL_JOINTS, CANONICAL_PARENTS, find_mapping, load_mapping_file, map_to_canonical,
)


def skeleton(tree, end_sites=(), z_up=False):
    """A one-frame Motion from {name: (parent, offset)} in insertion order (cm)."""
    names = list(tree)
    parents = [names.index(p) if p else -1 for p, _ in tree.values()]
    offsets = np.array([o for _, o in tree.values()], dtype=float)
    ends = [(names.index(p), np.array(o, float)) for p, o in end_sites]
    chans = [("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation")] + [("Zrotation", "Xrotation", "Yrotation")] * (len(names) - 1)
    motion = np.zeros((3, 6 + 3 * (len(names) - 1)))
    motion[:, :3] = offsets[0]
    if z_up:
        motion[:, 4] = 90.0  # root X rotation turns the Y-up figure onto +Z
    return motion_from_bvh(BvhData(names, parents, offsets, chans, ends, 1 / 30, motion), "test")


def humanoid(names, hand_end=True, toe_end=True):
    """A standing figure with the given names for the 20 roles (or fewer), Y up, cm."""
    n = dict(zip(["hips", "spine", "neck", "head", "ls", "le", "lw", "lh", "rs", "re", "rw", "rh",
                  "lhip", "lk", "la", "lt", "rhip", "rk", "ra", "rt"], names))
    t = {}
    t[n["hips"]] = (None, (0, 95, 0))
    t[n["spine"]] = (n["hips"], (0, 20, 0))
    t[n["neck"]] = (n["spine"], (0, 25, 0))
    t[n["head"]] = (n["neck"], (0, 12, 0))
    for side, sx in (("l", 1), ("r", -1)):
        t[n[side + "s"]] = (n["neck"], (sx * 18, 0, 0))
        t[n[side + "e"]] = (n[side + "s"], (sx * 28, 0, 0))
        t[n[side + "w"]] = (n[side + "e"], (sx * 25, 0, 0))
        if n.get(side + "h"):
            t[n[side + "h"]] = (n[side + "w"], (sx * 8, 0, 0))
        t[n[side + "hip"]] = (n["hips"], (sx * 9, -5, 0))
        t[n[side + "k"]] = (n[side + "hip"], (0, -42, 0))
        t[n[side + "a"]] = (n[side + "k"], (0, -42, 0))
        if n.get(side + "t"):
            t[n[side + "t"]] = (n[side + "a"], (0, -6, 12))
    ends = []
    for side in ("l", "r"):
        if not n.get(side + "h") and hand_end:
            ends.append((n[side + "w"], (8, 0, 0)))
        if not n.get(side + "t") and toe_end:
            ends.append((n[side + "a"], (0, -6, 12)))
    return skeleton(t, ends)


SCHEMES = {
    "motionbuilder": ["Hips", "Spine1", "Neck", "Head", "LeftArm", "LeftForeArm", "LeftHand", "LeftHandMiddle1",
                      "RightArm", "RightForeArm", "RightHand", "RightHandMiddle1", "LeftUpLeg", "LeftLeg", "LeftFoot",
                      "LeftToeBase", "RightUpLeg", "RightLeg", "RightFoot", "RightToeBase"],
    "mixamo": ["mixamorig:Hips", "mixamorig:Spine1", "mixamorig:Neck", "mixamorig:Head", "mixamorig:LeftArm",
               "mixamorig:LeftForeArm", "mixamorig:LeftHand", "mixamorig:LeftHandIndex1", "mixamorig:RightArm",
               "mixamorig:RightForeArm", "mixamorig:RightHand", "mixamorig:RightHandIndex1", "mixamorig:LeftUpLeg",
               "mixamorig:LeftLeg", "mixamorig:LeftFoot", "mixamorig:LeftToeBase", "mixamorig:RightUpLeg",
               "mixamorig:RightLeg", "mixamorig:RightFoot", "mixamorig:RightToeBase"],
    "hip-knee-ankle": ["Hips", "Chest", "Neck", "Head", "LeftShoulder", "LeftElbow", "LeftWrist", None,
                       "RightShoulder", "RightElbow", "RightWrist", None, "LeftHip", "LeftKnee", "LeftAnkle", None,
                       "RightHip", "RightKnee", "RightAnkle", None],
    "bandai-style": ["Hips", "Chest", "Neck", "Head", "UpperArm_L", "LowerArm_L", "Hand_L", None, "UpperArm_R",
                     "LowerArm_R", "Hand_R", None, "UpperLeg_L", "LowerLeg_L", "Foot_L", "Toes_L", "UpperLeg_R",
                     "LowerLeg_R", "Foot_R", "Toes_R"],
}


@pytest.mark.parametrize("scheme", sorted(SCHEMES))
def test_builtin_schemes_map_every_slot(scheme):
    names = SCHEMES[scheme]
    m = humanoid(names)
    mapping = find_mapping(m)
    expected = dict(zip(CANONICAL_JOINTS, names))
    for slot, src in expected.items():
        if src is not None:
            assert mapping.slots[slot] == src, (slot, mapping.slots[slot])
        else:  # hands/toes from the wrist's/ankle's End Site
            assert mapping.slots[slot].endswith("_End")
    c = map_to_canonical(m)
    assert c.joint_names == CANONICAL_JOINTS and c.parents == CANONICAL_PARENTS
    # the left side is on +X, as the source figure has it
    assert c.positions[0, c.index("l_wrist"), 0] > c.positions[0, c.index("r_wrist"), 0]


def test_zero_end_sites_make_slots_absent():
    names = SCHEMES["bandai-style"]
    m = humanoid(names, hand_end=False)
    mp = find_mapping(m)
    assert mp.absent == ("l_hand", "r_hand")
    assert map_to_canonical(m).n_joints == 18


def test_z_up_is_turned_to_y_up():
    names = SCHEMES["motionbuilder"]
    m = humanoid(names)
    zup = m.with_positions(np.stack([m.positions[..., 0], -m.positions[..., 2], m.positions[..., 1]], -1))
    c = map_to_canonical(zup)
    assert c.meta["up_axis"] == "Z"
    assert np.allclose(c.positions, map_to_canonical(m).positions, atol=1e-9)


def test_unmappable_skeleton_names_missing_joints():
    tree = {"root": (None, (0, 90, 0)), "a": ("root", (0, 10, 0)), "b": ("a", (0, 10, 0))}
    with pytest.raises(MappingError) as err:
        find_mapping(skeleton(tree))
    assert "l_knee" in err.value.missing and "head" in err.value.missing
    assert "l_knee" in str(err.value) and "mapping file" in str(err.value)


def test_user_mapping_file(tmp_path):
    names = ["pelvis", "torso", "nape", "skull", "lsh", "lel", "lwr", None, "rsh", "rel", "rwr", None,
             "lth", "lkn", "lan", None, "rth", "rkn", "ran", None]
    m = humanoid(names, hand_end=False, toe_end=False)
    with pytest.raises(MappingError):
        find_mapping(m)
    f = tmp_path / "map.toml"
    lines = ["[joints]"] + [f'{slot} = "{src}"' for slot, src in zip(CANONICAL_JOINTS, names) if src]
    lines += ['l_hand = ""', 'r_hand = ""']
    f.write_text("\n".join(lines) + "\n")
    user = load_mapping_file(f)
    mp = find_mapping(m, user)
    assert mp.slots["l_knee"] == "lkn" and mp.absent == ("l_hand", "r_hand", "l_toe", "r_toe")
    bad = tmp_path / "bad.toml"
    bad.write_text('[joints]\nleft_knee = "x"\n')
    with pytest.raises(MappingError, match="unknown slots left_knee"):
        load_mapping_file(bad)
    bad.write_text("[joints\n")
    with pytest.raises(MappingError, match="not valid TOML"):
        load_mapping_file(bad)
    missing = tmp_path / "missing.toml"
    missing.write_text('[joints]\nl_knee = "nope"\n')
    with pytest.raises(MappingError, match="no such joint"):
        find_mapping(m, load_mapping_file(missing))


def test_real_skeletons_map(bandai_normal, cmu_happy):
    b = find_mapping(load_motion(bandai_normal))
    assert b.slots["l_knee"] == "LowerLeg_L" and b.slots["spine"] == "Chest" and b.absent == ("l_hand", "r_hand")
    c = find_mapping(load_motion(cmu_happy))
    assert c.slots["l_shoulder"] == "LeftArm" and c.slots["l_toe"] == "LeftToeBase" and not c.absent
    # the CMU conversions' Neck sits on Spine1 (a zero-length bone): the slot takes Neck1 instead
    assert c.slots["neck"] == "Neck1"
    for path in (bandai_normal, cmu_happy):
        m = map_to_canonical(load_motion(path))
        head = m.positions[:, m.index("head"), 1].mean()
        assert 1.3 < head < 1.6  # metres: the unit guess worked
        assert m.bone_lengths()[:, 1:].min() > 0.02  # every canonical bone is a real bone


def test_motion_rejects_bad_arrays():
    from motionviewer.core.errors import MotionViewerError

    with pytest.raises(MotionViewerError, match="NaN"):
        Motion(np.full((2, 1, 3), np.nan), 30, ("a",), (-1,))
    with pytest.raises(MotionViewerError, match="shape"):
        Motion(np.zeros((2, 3)), 30, ("a",), (-1,))
    with pytest.raises(MotionViewerError, match="parents must come first"):
        Motion(np.zeros((2, 2, 3)), 30, ("a", "b"), (1, -1))
