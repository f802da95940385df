"""The built-in styled walks: valid BVH, planted feet, per-clip variation, styles that differ the way
they claim (``demo:`` names and the presets: tests/test_sources_presets.py)."""

from __future__ import annotations

import numpy as np
import pytest

from motionviewer.core.errors import MotionViewerError, ParameterError
from motionviewer.core.gait import STYLES, generate
from motionviewer.sources import demo_motion
from motionviewer.core.io import load_motion, motion_from_bvh
from motionviewer.core.io.bvh import read_bvh, write_bvh
from motionviewer.core.skeleton import CANONICAL_JOINTS, CANONICAL_PARENTS, find_mapping, map_to_canonical

SEEDS = (0, 1, 2)


def _joint(m, name):
    return m.positions[:, m.joint_names.index(name)]


def knee_flexion(m, side):
    """Knee flexion in degrees per frame (0 = straight), from joint positions only."""
    hip, knee, ankle = (_joint(m, f"{side}_{j}") for j in ("hip", "knee", "ankle"))
    u, v = hip - knee, ankle - knee
    cos = np.sum(u * v, axis=1) / np.linalg.norm(u, axis=1) / np.linalg.norm(v, axis=1)
    return 180.0 - np.degrees(np.arccos(np.clip(cos, -1, 1)))


def toe_contact(m, side, height=0.001):
    """Frames where the toe (the ball of the foot) is on the ground."""
    return _joint(m, f"{side}_toe")[:, 1] < height


def walking_speed(m):
    hips = _joint(m, "hips")
    return float(np.linalg.norm(hips[-1, [0, 2]] - hips[0, [0, 2]]) / m.duration)


def mean_over_seeds(style, fn):
    return float(np.mean([fn(demo_motion(f"demo:{style}?seed={s}")) for s in SEEDS]))


# ---------------------------------------------------------------------------------------------
# every style: a valid clip on the canonical skeleton

@pytest.mark.parametrize("style", list(STYLES))
def test_every_style_is_a_valid_bvh_that_round_trips(style, tmp_path):
    bvh = generate(style, seed=4, duration=5.0)
    assert bvh.names == list(CANONICAL_JOINTS)
    assert tuple(bvh.parents) == CANONICAL_PARENTS
    assert bvh.channels[0][:3] == ("Xposition", "Yposition", "Zposition")
    assert all(len(c) == 3 and all(n.endswith("rotation") for n in c) for c in bvh.channels[1:])
    assert {bvh.names[p] for p, _ in bvh.end_sites} == {"head", "l_hand", "r_hand", "l_toe", "r_toe"}
    assert bvh.n_frames == 150 and bvh.fps == pytest.approx(30.0)
    motion = motion_from_bvh(bvh, scale=1.0)
    path = tmp_path / f"{style}.bvh"
    write_bvh(bvh, path)
    again = read_bvh(path)
    assert again.names == bvh.names and again.channels == bvh.channels
    # the file as any reader sees it: our loader, unit guessed from the figure's height
    loaded = load_motion(path)
    assert loaded.meta["scale"] == 1.0
    assert loaded.joint_names == motion.joint_names
    assert np.abs(loaded.positions - motion.positions).max() < 1e-4


@pytest.mark.parametrize("style", list(STYLES))
def test_planted_feet_do_not_slide_and_nothing_goes_below_the_ground(style):
    for seed in SEEDS:
        m = demo_motion(f"demo:{style}?seed={seed}")
        assert m.positions[:, :, 1].min() > -1e-3, "a joint goes below the ground"
        for side in "lr":
            toe = _joint(m, f"{side}_toe")
            contact = toe_contact(m, side)
            both = contact[1:] & contact[:-1]
            assert both.sum() > 0.3 * m.n_frames, "the foot is hardly ever planted"
            step = np.linalg.norm(np.diff(toe[:, [0, 2]], axis=0), axis=1)[both]
            # measured: at most 0.003 mm per frame; a captured walk's planted toe creeps mm per frame
            assert step.max() < 0.05e-3, f"{side} toe slides {step.max() * 1000:.3f} mm in one frame"
            # and between heel strike and toe off the foot moves on: strides are of walking size
            strides = np.flatnonzero(np.diff(contact.astype(int)) == 1)
            assert len(strides) >= 2


def test_the_walk_covers_ground_at_the_speed_of_its_style_and_option():
    slow = walking_speed(demo_motion("demo:neutral?speed=0.7"))
    normal = walking_speed(demo_motion("demo:neutral"))
    fast = walking_speed(demo_motion("demo:neutral?speed=1.4"))
    assert 0.9 < normal < 1.5  # m/s, an ordinary adult walk
    assert slow < normal < fast
    short = walking_speed(demo_motion("demo:neutral?step_length=0.7"))
    assert short < 0.9 * normal


def test_two_seeds_differ_and_one_seed_repeats():
    a = generate("neutral", seed=1)
    b = generate("neutral", seed=2)
    again = generate("neutral", seed=1)
    assert np.array_equal(a.motion, again.motion)
    pa, pb = motion_from_bvh(a, scale=1.0).positions, motion_from_bvh(b, scale=1.0).positions
    assert np.abs(pa - pb).max() > 0.05
    # not a shifted copy either: no frame of one equals any frame of the other
    za = pa - pa[:, :1]
    zb = pb - pb[:, :1]
    d = np.abs(za[:, None] - zb[None]).max(axis=(2, 3))
    assert d.min() > 1e-3
    # the noise option changes the clip even with the start phase (seed) fixed
    assert not np.array_equal(generate("neutral", seed=0, noise=0.0).motion[:, 3:],
                              generate("neutral", seed=0, noise=1.0).motion[:, 3:])


def test_the_clips_go_through_map_to_canonical_unchanged():
    m = demo_motion("demo:happy?seed=5")
    assert m.joint_names == CANONICAL_JOINTS and m.parents == CANONICAL_PARENTS
    mapping = find_mapping(m)
    assert mapping.slots == {s: s for s in CANONICAL_JOINTS}
    c = map_to_canonical(m)
    assert c.joint_names == CANONICAL_JOINTS
    assert np.array_equal(c.positions, m.positions)
    assert c.meta["up_axis"] == "Y"


def test_proportions_are_those_of_an_adult(bandai_normal):
    """Real data as the yardstick: the Bandai-Namco normal walk's figure and pace."""
    real = map_to_canonical(load_motion(bandai_normal))
    demo = demo_motion("demo:neutral")

    def leg(m):
        return float(np.median(np.linalg.norm(_joint(m, "l_hip") - _joint(m, "l_knee"), axis=1)
                               + np.linalg.norm(_joint(m, "l_knee") - _joint(m, "l_ankle"), axis=1)))

    assert leg(demo) == pytest.approx(leg(real), rel=0.12)
    assert walking_speed(demo) == pytest.approx(walking_speed(real), rel=0.25)
    # peak knee flexion in swing: 64 degrees here, 72 in the capture
    assert abs(np.percentile(knee_flexion(demo, "l"), 99) - np.percentile(knee_flexion(real, "l"), 99)) < 12
    head = _joint(demo, "head")[:, 1]
    assert 1.5 < np.median(head) < 1.65  # head joint; the top of the head is ~12 cm higher


def test_style_speeds_rank_as_the_captured_styles_do(shared_data):
    """Angry > happy > neutral > old and sad, in the built-in walks as in the Bandai-Namco walks."""
    def real(style):
        return walking_speed(map_to_canonical(load_motion(shared_data / "bandai-walks" / f"dataset-1_walk_{style}_001.bvh")))

    def demo(style):
        return mean_over_seeds(style, walking_speed)

    real_rank = [real("angry"), real("happy"), real("normal"), max(real("old"), real("sad"))]
    demo_rank = [demo("angry"), demo("happy"), demo("neutral"), max(demo("old"), demo("sad"))]
    assert real_rank == sorted(real_rank, reverse=True)
    assert demo_rank == sorted(demo_rank, reverse=True)


# ---------------------------------------------------------------------------------------------
# styles differ measurably in the way they claim

def test_limp_left_has_a_stiff_guarded_left_knee_and_a_short_left_stance():
    def left_range(m):
        return float(np.ptp(knee_flexion(m, "l")))

    def right_range(m):
        return float(np.ptp(knee_flexion(m, "r")))

    def single_support_left_knee_mean(m):
        # the left foot flat on the ground while the right one is in the air
        flat = toe_contact(m, "l") & (_joint(m, "l_ankle")[:, 1] < 0.0705)
        air = (_joint(m, "r_toe")[:, 1] > 0.01) & (_joint(m, "r_ankle")[:, 1] > 0.09)
        return float(knee_flexion(m, "l")[flat & air].mean())

    def stance_share(m, side):
        return float(toe_contact(m, side).mean())

    # measured: 43-47 degrees of range against 63-65 for neutral's left and limp's own right knee
    assert mean_over_seeds("limp-left", left_range) < mean_over_seeds("neutral", left_range) - 12
    assert mean_over_seeds("limp-left", left_range) < mean_over_seeds("limp-left", right_range) - 12
    # held a little bent through single support rather than straightening (15.5 vs 13.5 degrees)
    assert mean_over_seeds("limp-left", single_support_left_knee_mean) > \
        mean_over_seeds("neutral", single_support_left_knee_mean) + 1.0
    # antalgic: the painful leg is on the ground for less of the time than the sound one
    assert mean_over_seeds("limp-left", lambda m: stance_share(m, "l")) < \
        mean_over_seeds("limp-left", lambda m: stance_share(m, "r")) - 0.08


def _trunk_lean(m):
    trunk = _joint(m, "neck") - _joint(m, "hips")
    return float(np.degrees(np.arctan2(trunk[:, 2], trunk[:, 1])).mean())


def _head_pitch(m):
    head = _joint(m, "head") - _joint(m, "neck")
    return float(np.degrees(np.arctan2(head[:, 2], head[:, 1])).mean()) - _trunk_lean(m)


def _arm_swing(m):
    wrist = _joint(m, "l_wrist") - _joint(m, "hips")
    return float(np.ptp(wrist[:, 2]))


def _bob(m):
    return float(np.std(_joint(m, "hips")[:, 1]))


def _elbow(m):
    out = []
    for side in "lr":
        u = _joint(m, f"{side}_shoulder") - _joint(m, f"{side}_elbow")
        v = _joint(m, f"{side}_wrist") - _joint(m, f"{side}_elbow")
        cos = np.sum(u * v, axis=1) / np.linalg.norm(u, axis=1) / np.linalg.norm(v, axis=1)
        out.append(180 - np.degrees(np.arccos(np.clip(cos, -1, 1))))
    return float(np.mean(out))


def _step_length(m):
    # distance between successive footprints of one foot, halved
    toe = _joint(m, "l_toe")
    contact = toe_contact(m, "l")
    starts = np.flatnonzero(np.diff(contact.astype(int)) == 1) + 1
    return float(np.median(np.diff(toe[starts, 2])) / 2)


def test_old_is_stooped_slow_and_short_stepped():
    assert mean_over_seeds("old", _trunk_lean) > mean_over_seeds("neutral", _trunk_lean) + 8
    assert mean_over_seeds("old", walking_speed) < 0.7 * mean_over_seeds("neutral", walking_speed)
    assert mean_over_seeds("old", _step_length) < 0.8 * mean_over_seeds("neutral", _step_length)
    assert mean_over_seeds("old", _arm_swing) < 0.5 * mean_over_seeds("neutral", _arm_swing)


def test_happy_is_bouncy_with_a_wide_arm_swing():
    assert mean_over_seeds("happy", _arm_swing) > 1.5 * mean_over_seeds("neutral", _arm_swing)
    assert mean_over_seeds("happy", _bob) > 1.1 * mean_over_seeds("sad", _bob)
    assert mean_over_seeds("happy", _bob) > mean_over_seeds("neutral", _bob)
    assert mean_over_seeds("happy", _head_pitch) < mean_over_seeds("neutral", _head_pitch)  # head up


def test_sad_hangs_its_head_walks_slowly_and_barely_swings_its_arms():
    assert mean_over_seeds("sad", _head_pitch) > mean_over_seeds("neutral", _head_pitch) + 10
    assert mean_over_seeds("sad", walking_speed) < 0.7 * mean_over_seeds("neutral", walking_speed)
    assert mean_over_seeds("sad", _arm_swing) < 0.5 * mean_over_seeds("neutral", _arm_swing)


def test_angry_is_fast_heavy_and_stiff_armed():
    assert mean_over_seeds("angry", walking_speed) > 1.2 * mean_over_seeds("neutral", walking_speed)
    assert mean_over_seeds("angry", _bob) > 1.2 * mean_over_seeds("neutral", _bob)  # heavy steps
    assert mean_over_seeds("angry", _elbow) > mean_over_seeds("neutral", _elbow) + 20  # bent, held
    assert mean_over_seeds("angry", _trunk_lean) > mean_over_seeds("neutral", _trunk_lean) + 3


@pytest.mark.parametrize("style", list(STYLES))
def test_every_corner_of_the_option_ranges_still_walks_on_the_ground(style):
    """Fast, long, noisy, low and high frame rates: planted feet stay put, nothing goes through
    the floor, and the figure is never off the ground with both feet (it walks, not runs)."""
    import itertools

    for speed, step, noise, fps in itertools.product((0.5, 2.0), (0.5, 1.5), (0.0, 5.0), (20, 120)):
        m = demo_motion(f"demo:{style}?seed=3&speed={speed}&step_length={step}&noise={noise}&fps={fps}&duration=3")
        where = f"speed={speed} step_length={step} noise={noise} fps={fps}"
        assert m.positions[:, :, 1].min() > -2e-3, where
        lows = []
        for side in "lr":
            toe = _joint(m, f"{side}_toe")
            planted = toe[:, 1] < 1e-6
            both = planted[1:] & planted[:-1]
            assert both.any(), where
            assert np.linalg.norm(np.diff(toe[:, [0, 2]], axis=0), axis=1)[both].max() < 0.2e-3, where
            lows.append(np.minimum(toe[:, 1], _joint(m, f"{side}_ankle")[:, 1] - 0.08))
        assert np.mean(np.minimum(*lows) > 0.005) < 0.02, where
