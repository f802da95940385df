"""Degenerate motion through the whole pipeline: each case gives a correct, finite result or a
clear error of the project's own types, never NaN and never a traceback of another type.

The clips are real (the Bandai-Namco and CMU walks through the shared-data fixture), cut, frozen
or edited in the ways a user could produce."""

from __future__ import annotations

import numpy as np
import pytest

from motionviewer.core.errors import MotionViewerError, ParameterError
from motionviewer.core.io import load_motion
from motionviewer.core.motion import Motion
from motionviewer.core.pipeline import PARAM_RANGES, Params, Session, decompose_clip
from motionviewer.core.skeleton import map_to_canonical

FAST = dict(max_iter=60)


@pytest.fixture(scope="module")
def normal(bandai_normal):
    return map_to_canonical(load_motion(bandai_normal))


@pytest.fixture(scope="module")
def old(bandai_old):
    return map_to_canonical(load_motion(bandai_old))


def _finite(result):
    assert np.all(np.isfinite(result.motion.positions))
    assert np.all(np.isfinite(result.before_restoration))
    for key in ("rmse_mm", "svd_bound_mm", "bone_error_after_mm", "foot_skate_mm", "dtw_cost", "nnz_fraction"):
        value = result.metrics[key]
        assert value is not None and np.isfinite(value), (key, value)
    return result


def _still(motion, n_frames=60, frame=0):
    pos = np.repeat(motion.positions[frame:frame + 1], n_frames, axis=0)
    return motion.with_positions(pos, name=f"{motion.name} (still)")


def _waving(motion, n_frames=90):
    """The first pose held still except the left arm, which swings about the shoulder: the left
    foot never moves, so the DTW signal of this clip is constant."""
    from scipy.spatial.transform import Rotation

    pos = np.repeat(motion.positions[:1], n_frames, axis=0).copy()
    sh = motion.index("l_shoulder")
    arm = [motion.index(n) for n in ("l_elbow", "l_wrist", "l_hand") if n in motion.joint_names]
    angles = 40 * np.sin(np.linspace(0, 4 * np.pi, n_frames))
    rots = Rotation.from_euler("x", angles[:, None], degrees=True).as_matrix()
    rel = pos[:, arm] - pos[:, sh:sh + 1]
    pos[:, arm] = pos[:, sh:sh + 1] + np.einsum("fij,fkj->fki", rots, rel)
    return motion.with_positions(pos, name=f"{motion.name} (waving)")


def test_both_clips_standing_still_is_a_clear_error(normal, old):
    with pytest.raises(MotionViewerError, match="do not move"):
        Session(_still(normal), _still(normal)).synthesize(Params(**FAST))


def test_two_still_clips_in_different_poses(normal, old):
    """Each clip alone does not move, but their poses differ: the only motion is the blend of the
    two mean poses, which alpha moves exactly."""
    a, b = _still(normal), _still(old, frame=10)
    s = Session(a, b)
    try:
        r0 = s.synthesize(Params(alpha=0.0, **FAST))
    except MotionViewerError as exc:  # a clear refusal is acceptable; NaN is not
        assert "move" in str(exc)
        return
    _finite(r0)
    r1 = _finite(s.synthesize(Params(alpha=1.0, **FAST)))
    # nothing moves within either result
    assert np.ptp(r0.motion.positions - r0.motion.positions[:, :1], axis=0).max() < 1e-6
    assert np.ptp(r1.motion.positions - r1.motion.positions[:, :1], axis=0).max() < 1e-6


def test_still_against_walk_and_back(normal, old):
    still = _still(normal)
    r = _finite(Session(still, old).synthesize(Params(alpha=0.0, **FAST)))
    # alpha = 0 is A's reconstruction: the still pose, in place
    np.testing.assert_allclose(r.motion.positions, r.prepared.a.positions, atol=1e-6)
    _finite(Session(still, old).synthesize(Params(alpha=0.5, **FAST)))
    _finite(Session(old, still).synthesize(Params(alpha=0.5, **FAST)))


def test_left_foot_never_moves(normal, old):
    waving = _waving(normal)
    s = Session(waving, old)
    prep = s.prepared(Params(dtw_feature="height", dtw_open=False))
    assert np.ptp(prep.alignment.signal_a) < 1e-9  # the DTW signal really is constant
    path = prep.alignment.path
    assert tuple(path[0]) == (0, 0) and tuple(path[-1]) == (prep.a.n_frames - 1, prep.b.n_frames - 1)
    assert np.all(np.diff(path, axis=0) >= 0)
    r = _finite(s.synthesize(Params(**FAST)))
    assert r.motion.n_frames == prep.a.n_frames
    _finite(Session(old, waving).synthesize(Params(**FAST)))


def test_very_different_lengths(cmu_happy, cmu_clumsy):
    """10 frames against 3,033 (the CMU walks at their own 120 fps), both ways."""
    long = map_to_canonical(load_motion(cmu_happy))
    short = map_to_canonical(load_motion(cmu_clumsy))
    short = short.with_positions(short.positions[:10])
    assert long.n_frames > 3000
    p = Params(fps=120.0, **FAST)
    r = _finite(Session(short, long).synthesize(p))
    assert r.motion.n_frames == 10
    r = _finite(Session(long, short).synthesize(p))
    assert r.motion.n_frames == long.n_frames


def test_identical_clips_every_alpha_is_the_same(normal):
    s = Session(normal, normal)
    results = [_finite(s.synthesize(Params(alpha=a, **FAST))) for a in (0.0, 0.3, 1.0)]
    assert results[0].metrics["dtw_cost"] == pytest.approx(0.0, abs=1e-9)
    for r in results[1:]:
        np.testing.assert_allclose(r.motion.positions, results[0].motion.positions, atol=1e-6)


def test_k_larger_than_the_rank(normal, old):
    """A 10-frame clip has rank <= 10; K = 40 and K = 100 (beyond 3N = 60 coordinates)."""
    a = normal.with_positions(normal.positions[:10])
    for k in (40, 100):
        try:
            r = Session(a, old).synthesize(Params(k=k, f=1.0, **FAST))
        except MotionViewerError as exc:
            assert "k" in str(exc).lower()
            continue
        _finite(r)
        # with more components than the rank, A is reconstructed exactly
        assert r.metrics["rmse_mm"] < 1e-3
    r = decompose_clip(a, Params(k=100, f=1.0, **FAST))
    assert np.isfinite(r.metrics["rmse_mm"]) and r.metrics["rmse_mm"] < 1e-3


def test_f_zero_gives_the_mean_pose(normal, old):
    s = Session(normal, old)
    # the paper's reconstruction-only synthesis: nothing but the mean pose is left at f = 0
    r = _finite(s.synthesize(Params(f=0.0, alpha=0.0, synthesis="paper", feet="off", **FAST)))
    assert r.metrics["nnz_fraction"] == 0.0
    prep = r.prepared
    np.testing.assert_allclose(r.before_restoration, prep.to_world(np.zeros_like(prep.X1)), atol=1e-9)


@pytest.mark.parametrize("change, words", [
    (dict(alpha=1.5), "alpha must be in [0.0, 1.0]"),
    (dict(alpha=-0.1), "alpha must be in [0.0, 1.0]"),
    (dict(alpha=float("nan")), "alpha must be a finite number in [0.0, 1.0]"),
    (dict(k=0), "k must be in [1, 100]"),
    (dict(k=101), "k must be in [1, 100]"),
    (dict(k=2.5), "k must be an integer in [1, 100]"),
    (dict(f=1.01), "f must be in [0.0, 1.0]"),
    (dict(f=-0.5), "f must be in [0.0, 1.0]"),
    (dict(levels=0), "levels must be in [1, 10]"),
    (dict(levels=2, level=3), "level (the exchanged basic motion) must be in [1, 2] with --levels 2"),
    (dict(mode="mix"), "mode must be one of blend, exchange"),
    (dict(reading="free"), "reading must be one of consistent, literal"),
    (dict(dtw_joint="tail"), "dtw_joint must be one of hips"),
    (dict(dtw_window=0), "dtw_window must be in [1, 100000]"),
    (dict(fps=0), "fps must be in [1.0, 240.0]"),
    (dict(max_iter=0), "max_iter must be in [1, 10000]"),
])
def test_out_of_range_parameters_state_the_range(normal, old, change, words):
    with pytest.raises(ParameterError) as info:
        Session(normal, old).synthesize(Params(**change))
    assert words in str(info.value)


def test_param_ranges_are_the_documented_ones():
    assert PARAM_RANGES["alpha"] == (0.0, 1.0) and PARAM_RANGES["f"] == (0.0, 1.0)


def test_nan_input_is_refused(normal):
    pos = normal.positions.copy()
    pos[3, 5, 1] = np.nan
    with pytest.raises(MotionViewerError, match="NaN"):
        normal.with_positions(pos)
    pos[3, 5, 1] = np.inf
    with pytest.raises(MotionViewerError, match="NaN or infinite"):
        Motion(pos, 30.0, normal.joint_names, normal.parents)


def test_one_frame_clip_is_refused_clearly(normal, old):
    one = normal.with_positions(normal.positions[:1])
    with pytest.raises(MotionViewerError, match="1 frame"):
        Session(one, old).synthesize(Params())
    with pytest.raises(MotionViewerError, match="1 frame"):
        Session(old, one).synthesize(Params())
    with pytest.raises(MotionViewerError, match="1 frame"):
        decompose_clip(one, Params())


def test_too_few_frames_after_resampling(cmu_happy, old):
    """Six frames at 120 fps are 1.5 frames at 30 fps."""
    m = map_to_canonical(load_motion(cmu_happy))
    m = m.with_positions(m.positions[:6])
    with pytest.raises(MotionViewerError, match="at 30 fps"):
        Session(m, old).synthesize(Params())


def test_asf_amc_clip_through_the_pipeline(shared_data, normal):
    """The CMU ASF/AMC take at 120 fps against a 30 fps Bandai walk."""
    amc = load_motion(shared_data / "cmu-asf-amc" / "11_01.amc")
    r = _finite(Session(amc, normal).synthesize(Params(**FAST)))
    assert r.motion.n_frames == round(596 / 4) + 1


# ---- any parameters in their documented ranges give finite output -------------------------

@pytest.fixture(scope="module")
def short_session(normal, old):
    """A real pair cut to 60 frames so that each new (k, f, levels) decomposes in milliseconds."""
    return Session(normal.with_positions(normal.positions[:60]), old.with_positions(old.positions[:90]))


def test_any_parameters_in_range_give_finite_output(short_session):
    from hypothesis import HealthCheck, given, settings
    from hypothesis import strategies as st

    @settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
    @given(st.data())
    def check(data):
        levels = data.draw(st.integers(1, 3))
        p = Params(
            mode=data.draw(st.sampled_from(["blend", "exchange"])),
            alpha=data.draw(st.floats(0, 1)),
            k=data.draw(st.integers(1, 100)),
            f=data.draw(st.floats(0, 1)),
            levels=levels,
            level=data.draw(st.integers(1, levels)),  # basic motions count from 1
            reading=data.draw(st.sampled_from(["consistent", "literal"])),
            thresholding=data.draw(st.sampled_from(["joint", "entry"])),
            weights=data.draw(st.sampled_from(["signed", "nonneg"])),
            dtw_window=data.draw(st.one_of(st.none(), st.integers(40, 200))),
            max_iter=data.draw(st.integers(1, 40)),
        )
        _finite(short_session.synthesize(p))

    check()


def test_any_out_of_range_number_is_refused_with_its_range(short_session):
    from hypothesis import given, settings
    from hypothesis import strategies as st

    @settings(max_examples=60, deadline=None)
    @given(st.sampled_from(["alpha", "f"]), st.one_of(st.floats(max_value=-1e-9), st.floats(min_value=1 + 1e-9),
                                                      st.just(float("nan")), st.just(float("inf"))))
    def check(name, value):
        with pytest.raises(ParameterError, match=r"\[0\.0, 1\.0\]"):
            short_session.synthesize(Params(**{name: value}))

    check()
