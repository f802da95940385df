"""BVH export: re-import gives the same joint positions, nothing flips, header readers expect."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from motionviewer.core.errors import MotionViewerError, ParameterError
from motionviewer.core.io import load_motion, motion_from_bvh
from motionviewer.core.io.bvh import forward_kinematics, format_bvh, parse_bvh
from motionviewer.core.io.bvh_export import (
    REST_DIRECTIONS, _euler_continuous, export_error, fixed_length, fixed_length_error, lengths_array, motion_to_bvh)
from motionviewer.core.motion import Motion
from motionviewer.core.skeleton import CANONICAL_JOINTS, CANONICAL_PARENTS, map_to_canonical


def reimport(bvh, scale=None):
    """Write the BVH as text and read it back through the project's own reader and mapping."""
    text = format_bvh(bvh, precision=8)  # what save_motion writes in metres (0.01 um, as 6 in cm)
    return map_to_canonical(motion_from_bvh(parse_bvh(text), scale=scale)), text


def max_mm(a, b):
    return float(np.linalg.norm(a - b, axis=-1).max() * 1000)


def excess_turn(bvh):
    """Per joint, the largest per-frame turn of its world rotation beyond the turn of the bones it
    carries (degrees). A roll that flips shows up as ~180."""
    pos, rot = forward_kinematics(bvh)
    out = {}
    for k, name in enumerate(bvh.names):
        kids = [c for c, p in enumerate(bvh.parents) if p == k]
        if not kids:
            continue
        r = Rotation.from_matrix(rot[:, k])
        turn = np.degrees((r[1:] * r[:-1].inv()).magnitude())
        dirs = []
        for c in kids:
            d = pos[:, c] - pos[:, k]
            n = np.linalg.norm(d, axis=1, keepdims=True)
            if n.min() < 1e-6:
                continue
            d = d / n
            dirs.append(np.degrees(np.arccos(np.clip(np.sum(d[1:] * d[:-1], axis=1), -1, 1))))
        out[name] = float((turn - (np.max(dirs, axis=0) if dirs else 0)).max())
    return out


@pytest.fixture(scope="module", params=["bandai_normal", "bandai_old", "cmu_happy", "cmu_clumsy"])
def real_clip(request):
    return map_to_canonical(load_motion(request.getfixturevalue(request.param)))


@pytest.mark.parametrize("order", ["ZXY", "ZYX"])
def test_round_trip_real_clip_within_1mm(real_clip, order):
    bvh = motion_to_bvh(real_clip, order=order, stretch=True, unit="cm")
    back, text = reimport(bvh)
    assert back.joint_names == real_clip.joint_names
    assert back.meta["scale"] == 0.01  # written in cm, recognised as cm
    assert back.fps == real_clip.fps and back.n_frames == real_clip.n_frames
    err = export_error(real_clip, back)
    assert err["max_mm"] < 1.0, f"re-import is {err['max_mm']:.3f} mm off"
    assert text.startswith("HIERARCHY\nROOT hips\n")
    assert f"CHANNELS 6 Xposition Yposition Zposition {' '.join(a + 'rotation' for a in order)}" in text
    assert "End Site" in text and "\nMOTION\nFrames: " in text and "\nFrame Time: " in text


def test_rotations_only_give_fixed_length_positions(real_clip):
    bvh = motion_to_bvh(real_clip)  # the default: rotations only
    assert all(len(c) == 3 for c in bvh.channels[1:])  # rotations only below the root
    back, _ = reimport(bvh)
    assert back.meta["scale"] == 1.0  # written in metres, recognised as metres
    fixed = fixed_length(real_clip)
    # the error the default costs is reported before writing, and is what the file shows
    assert fixed_length_error(real_clip)["max_mm"] == pytest.approx(max_mm(real_clip.positions, fixed))
    assert max_mm(back.positions, fixed) < 1.0
    assert export_error(real_clip, back)["max_fixed_mm"] == pytest.approx(max_mm(back.positions, fixed))
    # every bone of the re-import has exactly the reference length
    lengths = back.bone_lengths()[:, 1:]
    assert np.ptp(lengths, axis=0).max() < 1e-6
    # and the honest difference to the clip itself is the clip's own bone-length drift (a few mm)
    drift = np.abs(real_clip.bone_lengths() - lengths_array(real_clip)).max() * 1000
    raw = max_mm(back.positions, real_clip.positions)
    assert raw <= 4 * drift + 0.1


def test_no_flips_on_real_clip(real_clip):
    bvh = motion_to_bvh(real_clip)
    excess = excess_turn(bvh)
    # measured: at most 21 degrees a frame at 30 fps (a knee straightening fast), 16 at 120 fps;
    # a roll flip would be near 180
    worst = max(excess, key=excess.get)
    assert excess[worst] < 45, f"{worst} turns {excess[worst]:.0f} degrees a frame more than its bones"
    # Euler curves are unwrapped: away from gimbal lock no channel jumps by more than 60 degrees
    starts = bvh.channel_slices()
    for k, chans in enumerate(bvh.channels):
        e = bvh.motion[:, starts[k] + len(chans) - 3: starts[k] + len(chans)]
        calm = (np.abs(e[1:, 1]) < 70) & (np.abs(e[:-1, 1]) < 70)
        assert np.abs(np.diff(e, axis=0))[calm].max(initial=0) < 60, bvh.names[k]


# ---------------------------------------------------------------- generated clips, exact answers

def canonical_fk(local_rotvecs, lengths, root, names=CANONICAL_JOINTS):
    """Positions of a canonical skeleton from per-joint local rotations (F, J, 3 rotvec)."""
    parents = [CANONICAL_PARENTS[CANONICAL_JOINTS.index(n)] for n in names]
    parents = [-1 if p < 0 else names.index(CANONICAL_JOINTS[p]) for p in parents]
    n_frames = local_rotvecs.shape[0]
    pos = np.zeros((n_frames, len(names), 3))
    rot = np.zeros((n_frames, len(names), 3, 3))
    for j, n in enumerate(names):
        local = Rotation.from_rotvec(local_rotvecs[:, j]).as_matrix()
        p = parents[j]
        if p < 0:
            rot[:, j], pos[:, j] = local, root
        else:
            rot[:, j] = rot[:, p] @ local
            pos[:, j] = pos[:, p] + rot[:, p] @ (REST_DIRECTIONS[n] * lengths[n])
    return pos, tuple(parents)


def generated_walk(n_frames=90, names=CANONICAL_JOINTS, seed=0, straight=False, hinges=True):
    """A turning, swinging figure made by forward kinematics from smooth random local rotations,
    so the exact positions are known. With ``hinges`` elbows and knees bend about one axis as
    anatomy has them (elbows forward, knees backward); without, every joint turns freely."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0, 3 * np.pi, n_frames)[:, None]
    amp = rng.uniform(0.1, 0.6, (len(names), 3))
    phase = rng.uniform(0, 2 * np.pi, (len(names), 3))
    rv = amp[None] * np.sin(t[..., None] + phase[None])
    rv[:, 0] += np.array([0.0, 1.0, 0.0]) * t * 0.4  # the walker turns about Y (more than 180 deg)
    for side, sign in (("l", -1.0), ("r", 1.0)):
        rv[:, names.index(f"{side}_shoulder")] += [0, 0, -sign * 1.2]  # arms down
        if hinges:
            bend = 0.7 + 0.6 * np.sin(t[:, 0] + (0 if side == "l" else np.pi))
            rv[:, names.index(f"{side}_elbow")] = np.column_stack([0 * bend, sign * bend, 0 * bend])
            rv[:, names.index(f"{side}_knee")] = np.column_stack([bend, 0 * bend, 0 * bend])
    if straight:  # knees and elbows exactly straight in every frame: the bend plane is undefined
        for n in ("l_knee", "r_knee", "l_elbow", "r_elbow"):
            rv[:, names.index(n)] = 0.0
    lengths = {n: rng.uniform(0.05, 0.45) for n in names}
    root = np.column_stack([np.linspace(0, 2, n_frames), 0.95 + 0.02 * np.sin(4 * t[:, 0]), np.zeros(n_frames)])
    pos, parents = canonical_fk(rv, lengths, root, names)
    return Motion(pos, 30.0, names, parents, "generated")


@pytest.mark.parametrize("seed", range(4))
def test_generated_free_joints_exact(seed):
    # every joint turning freely about all three axes (no anatomy): positions still exact
    m = generated_walk(seed=seed, hinges=False)
    bvh = motion_to_bvh(m)
    assert not np.isnan(bvh.motion).any()
    back, _ = reimport(bvh, scale=1.0)
    assert max_mm(back.positions, m.positions) < 1e-3


@pytest.mark.parametrize("order", ["ZXY", "ZYX"])
@pytest.mark.parametrize("straight", [False, True])
def test_generated_clip_exact(order, straight):
    m = generated_walk(straight=straight)
    bvh = motion_to_bvh(m, order=order)
    assert all(len(c) == 3 for c in bvh.channels[1:])  # constant bones need no stretch channels
    back, _ = reimport(bvh, scale=1.0)
    assert back.joint_names == m.joint_names
    assert max_mm(back.positions, m.positions) < 1e-3
    assert not np.isnan(bvh.motion).any()
    assert max(excess_turn(bvh).values()) < 45


def test_generated_clip_without_hands_and_toes_keeps_its_slots():
    names = tuple(n for n in CANONICAL_JOINTS if not n.endswith(("hand", "toe")))
    m = generated_walk(names=names, seed=3)
    back, text = reimport(motion_to_bvh(m))
    assert back.joint_names == names  # no End Site came back as a hand or a toe
    assert max_mm(back.positions, m.positions) < 1e-3


def test_reference_lengths_retarget_bones():
    m = generated_walk(seed=1)
    ref = {n: 0.2 for n in m.joint_names[1:]}
    back, _ = reimport(motion_to_bvh(m, reference_lengths=ref, stretch=False), scale=1.0)
    assert np.allclose(back.bone_lengths()[:, 1:], 0.2, atol=1e-6)
    # directions are kept
    d_in = m.positions[:, 5] - m.positions[:, 4]
    d_out = back.positions[:, 5] - back.positions[:, 4]
    cos = np.sum(d_in * d_out, axis=1) / np.linalg.norm(d_in, axis=1) / np.linalg.norm(d_out, axis=1)
    assert cos.min() > 1 - 1e-9


def test_zero_length_bone_is_aimed_past():
    # the CMU Neck sits on Spine1: the spine->neck bone has no length
    m = generated_walk(seed=2)
    pos = m.positions.copy()
    pos[:, m.index("neck")] = pos[:, m.index("spine")]
    m0 = m.with_positions(pos)
    bvh = motion_to_bvh(m0, stretch=True)  # moving the neck made the head and shoulder bones drift
    assert not np.isnan(bvh.motion).any()
    back, _ = reimport(bvh, scale=1.0)
    assert max_mm(back.positions, m0.positions) < 1e-3


def test_euler_continuity_through_gimbal_lock():
    # the middle angle of ZXY passes through 90 degrees, where as_euler's choice jumps
    n = 200
    x = np.linspace(60, 120, n)
    r = Rotation.from_euler("ZXY", np.column_stack([np.linspace(-30, 30, n), x, np.linspace(10, 50, n)]), degrees=True)
    e = _euler_continuous(r.as_matrix()[:, None], "ZXY")[:, 0]
    assert np.abs(np.diff(e, axis=0)).max() < 20
    back = Rotation.from_euler("ZXY", e, degrees=True)
    assert np.degrees((back * r.inv()).magnitude()).max() < 1e-6


def test_errors_are_the_projects_own():
    raw = Motion(np.zeros((3, 2, 3)) + [[0, 0, 0], [0, 1, 0]], 30, ("Hips", "Spine"), (-1, 0), "raw")
    with pytest.raises(MotionViewerError, match="canonical"):
        motion_to_bvh(raw)
    m = generated_walk(n_frames=10)
    with pytest.raises(ParameterError, match="order must be one of"):
        motion_to_bvh(m, order="XXY")
    with pytest.raises(ParameterError, match="unit must be one of"):
        motion_to_bvh(m, unit="furlong")
    with pytest.raises(ParameterError, match="no length for"):
        motion_to_bvh(m, reference_lengths={"spine": 0.1})
    with pytest.raises(ParameterError, match="not negative"):
        motion_to_bvh(m, reference_lengths=-np.ones(m.n_joints))
    swapped = Motion(m.positions, 30, m.joint_names, (-1, 0, 1, 2, 2, 4, 5, 6, 3, 8, 9, 10, 0, 12, 13, 14, 0, 16, 17, 18), "bad")
    with pytest.raises(MotionViewerError, match="canonical skeleton says"):
        motion_to_bvh(swapped)
    upper = m.subset(("hips", "spine", "neck", "head", "l_shoulder", "r_shoulder"))
    with pytest.raises(MotionViewerError, match="missing l_elbow"):
        motion_to_bvh(upper)


def test_degenerate_frames_do_not_break_the_export():
    # one frame where every joint sits on the root (a capture dropout), and a one-frame clip
    m = generated_walk(n_frames=6, seed=5)
    pos = m.positions.copy()
    pos[3] = pos[3, 0]
    broken = m.with_positions(pos)
    bvh = motion_to_bvh(broken, stretch=True)
    assert np.isfinite(bvh.motion).all()
    back, _ = reimport(bvh, scale=1.0)
    assert max_mm(back.positions, broken.positions) < 1e-3  # the stretch channels hold the zero lengths
    assert np.isfinite(motion_to_bvh(broken, stretch=False).motion).all()
    one = generated_walk(n_frames=1)
    back, _ = reimport(motion_to_bvh(one), scale=1.0)
    assert max_mm(back.positions, one.positions) < 1e-3


@pytest.mark.parametrize("up,forward", [("z", "-y"), ("z", "+x"), ("y", "-z")])
def test_other_axes_turn_the_whole_figure(up, forward):
    from motionviewer.core.io.axes import from_file_frame

    m = generated_walk(seed=4)
    bvh = motion_to_bvh(m, up=up, forward=forward, unit="cm")
    pos, _ = forward_kinematics(bvh)
    keep = [bvh.names.index(n) for n in m.joint_names]
    assert max_mm(from_file_frame(pos[:, keep], "cm", up, forward), m.positions) < 1e-3


def test_synthesised_like_motion_costs_nothing_rotations_only():
    m = generated_walk(seed=6)  # constant bones, as every synthesised result has
    assert fixed_length_error(m)["max_mm"] < 1e-6
