"""Properties of the method (METHOD.md) on real clips and on exact synthetic cases."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from motionviewer.core.decomposition import (
    BasicMotions, Decomposition, decompose, decompose_levels, hard_threshold, joint_energy, svd_bound,
)
from motionviewer.core.dtw import align, dtw_numpy, warp
from motionviewer.core.errors import MotionViewerError, ParameterError
from motionviewer.core.io import load_motion
from motionviewer.core.pipeline import Params, Session, decompose_clip
from motionviewer.core.preprocess import (
    fit_normaliser, flatten, join_root, reference_lengths, resample, retarget, split_root,
)
from motionviewer.core.skeleton import map_to_canonical
from motionviewer.core.synthesis import Blender, core_components, match_components, restore_bone_lengths


def normalised(path):
    m = map_to_canonical(load_motion(path))
    m = resample(retarget(m, reference_lengths(m)), 30)
    local, _ = split_root(m)
    X = flatten(local)
    return fit_normaliser(X).normalise(X)


@pytest.fixture(scope="module")
def X_bandai(bandai_normal):
    return normalised(bandai_normal)


@pytest.fixture(scope="module")
def X_cmu(cmu_happy):
    return normalised(cmu_happy)[:600]


@pytest.mark.parametrize("which", ["X_bandai", "X_cmu"])
def test_dense_decomposition_reaches_svd_bound(which, request):
    X = request.getfixturevalue(which)
    for K in (5, 10):
        d = decompose(X, K, 1.0)
        err = np.linalg.norm(X - d.reconstruct())
        bound = svd_bound(X, K)
        assert err <= bound * 1.01
        assert err >= bound * (1 - 1e-9)  # nothing beats the truncated SVD


def test_error_falls_as_k_and_f_grow(X_bandai):
    errs_f = [np.linalg.norm(X_bandai - decompose(X_bandai, 10, f).reconstruct()) for f in (0.1, 0.3, 0.6, 1.0)]
    assert all(a > b for a, b in zip(errs_f, errs_f[1:])), errs_f
    errs_k = [np.linalg.norm(X_bandai - decompose(X_bandai, k, 0.3).reconstruct()) for k in (2, 5, 10, 20)]
    assert all(a > b for a, b in zip(errs_k, errs_k[1:])), errs_k


def test_sparsity_is_exact_and_energy_monotone(X_bandai, X_cmu):
    for X in (X_bandai, X_cmu):
        d = decompose(X, 10, 0.1)
        assert d.nnz_fraction == pytest.approx(0.1)
        assert d.joint_fraction == pytest.approx(0.1)
        assert np.all(np.diff(d.energy) <= 1e-9 * d.energy[0])
    e = decompose(X_bandai, 10, 0.1, thresholding="entry")
    assert e.nnz_fraction == pytest.approx(0.1, abs=1 / e.C.size)
    # entry thresholding spreads the same budget over more joints (METHOD.md: 24-30%)
    assert e.joint_fraction > 0.15


def test_accuracy_targets_on_bandai(X_bandai):
    """METHOD.md 'What good looks like': at most 1.9x the bound at 30% of joints, about 2.5-3x at 10%."""
    bound = svd_bound(X_bandai, 10)
    r30 = np.linalg.norm(X_bandai - decompose(X_bandai, 10, 0.3).reconstruct()) / bound
    r10 = np.linalg.norm(X_bandai - decompose(X_bandai, 10, 0.1).reconstruct()) / bound
    assert r30 <= 1.9
    assert r10 <= 3.1
    iht = np.linalg.norm(X_bandai - decompose(X_bandai, 10, 0.3, solver="iht").reconstruct()) / bound
    fixed = np.linalg.norm(X_bandai - decompose(X_bandai, 10, 0.3, solver="iht", step="fixed").reconstruct()) / bound
    assert iht <= 1.9  # the paper's IHT step meets the target too
    assert iht <= fixed + 1e-9  # the adaptive IHT step never does worse than the fixed 1/L one here
    assert r30 <= iht + 1e-9  # and the exact component step (the default) never worse than IHT


def test_nonneg_weights_and_hard_threshold():
    rng = np.random.default_rng(1)
    X = rng.standard_normal((80, 30))
    d = decompose(X, 4, 0.5, weights="nonneg")
    assert np.all(d.W >= 0) and np.allclose(d.W.max(axis=0)[np.any(d.C, axis=1)], 1.0)
    C = rng.standard_normal((4, 30))
    H = hard_threshold(C, 0.25)
    assert np.count_nonzero(joint_energy(H)) == 10
    kept = joint_energy(H) > 0
    assert joint_energy(C)[kept].min() >= joint_energy(C)[~kept].max()


def test_decompose_degenerate_parameters():
    rng = np.random.default_rng(2)
    X = rng.standard_normal((20, 9))  # rank 9 at most
    d = decompose(X, 15, 1.0)  # K above the rank: a correct result, no NaN
    assert np.all(np.isfinite(d.W)) and np.all(np.isfinite(d.C))
    assert np.linalg.norm(X - d.reconstruct()) < 1e-6 * np.linalg.norm(X)
    z = decompose(X, 5, 0.0)
    assert not np.any(z.C) and z.converged
    with pytest.raises(ParameterError, match=r"f \(sparsity\) must be in \[0, 1\]"):
        decompose(X, 5, 1.5)
    with pytest.raises(ParameterError, match="k"):
        decompose(X, 0, 0.5)
    with pytest.raises(ParameterError, match="NaN"):
        decompose(np.full((5, 6), np.nan), 2, 0.5)


def test_basic_motion_chain(X_bandai):
    bm = decompose_levels(X_bandai, 3, 10, 0.1)
    assert len(bm.levels) == 3
    assert np.allclose(bm.reconstruct() + bm.residual, X_bandai)
    assert bm.energy_share[0] > bm.energy_share[1] > 0
    assert bm.energy_share.sum() <= 1 + 1e-12


def test_dtw_self_is_zero_cost_diagonal(X_bandai):
    s = X_bandai[:, 3 * 12 + 1]
    al = align(s, s)
    assert al.cost == 0.0
    assert np.array_equal(al.path, np.column_stack([np.arange(len(s))] * 2))


def test_dtw_recovers_time_stretch(cmu_happy):
    m = resample(map_to_canonical(load_motion(cmu_happy)), 30)
    local, _ = split_root(m)
    s = local[:300, m.joint_names.index("l_ankle"), 1]
    t = np.arange(len(s))
    stretched = np.interp(np.arange(0, len(s) - 1, 1 / 1.5), t, s)  # 1.5x slower copy
    al = align(s, stretched)
    # frame i of the original matches frame ~1.5 i of the stretched copy
    assert np.median(np.abs(al.index_b - 1.5 * t)) < 1.0
    assert np.polyfit(t, al.index_b, 1)[0] == pytest.approx(1.5, rel=0.02)


def test_dtw_kernels_match_numpy_oracle(monkeypatch, X_bandai, X_cmu):
    from dtaidistance import dtw as dd
    from dtaidistance import dtw_cc  # noqa: F401 - the compiled kernel is installed

    from motionviewer.core import dtw_kernel

    calls = []
    real = dd.warping_path

    def spy(*a, **kw):
        calls.append(kw)
        return real(*a, **kw)

    monkeypatch.setattr(dd, "warping_path", spy)
    a, b = X_bandai[:, 40], X_cmu[:250, 40]
    methods = ["auto", "c"] + (["kernel"] if dtw_kernel.available() else [])
    for window in (None, 80):
        cost, path = dtw_numpy(a, b, window)
        for method in methods:
            al = align(a, b, window, method=method)
            assert np.array_equal(al.path, path)
            assert al.cost == pytest.approx(cost, rel=1e-9)
    assert calls and all(c.get("use_c") is True for c in calls)
    al2 = align(np.column_stack([a, a ** 2]), np.column_stack([b, b ** 2]))
    assert np.array_equal(al2.path, dtw_numpy(np.column_stack([a, a ** 2]), np.column_stack([b, b ** 2]))[1])


def test_dtw_rejects_bad_signals():
    with pytest.raises(MotionViewerError, match="at least 2 frames"):
        align(np.zeros(1), np.zeros(5))
    with pytest.raises(MotionViewerError, match="NaN"):
        align(np.array([0.0, np.nan, 1.0]), np.zeros(5))
    with pytest.raises(ParameterError, match="window"):
        align(np.zeros(5), np.zeros(5), window=0)


def test_warp_interpolates():
    x = np.arange(10.0)[:, None] * np.ones((1, 3))
    w = warp(x, np.array([0.0, 0.5, 9.0]))
    assert np.allclose(w[:, 0], [0.0, 0.5, 9.0])


def test_resample_120_to_30_keeps_duration(cmu_happy):
    m = map_to_canonical(load_motion(cmu_happy))
    assert m.fps == 120
    r = resample(m, 30)
    assert r.fps == 30
    assert abs(r.duration - m.duration) <= 1 / 30
    # the resampled clip follows the original (smooth mocap: small error after the low-pass)
    orig_at = m.positions[:: 4][: r.n_frames]
    assert np.sqrt(np.mean((orig_at - r.positions) ** 2)) < 0.01
    for fps_in in (100, 60, 24):
        rr = resample(r.with_positions(r.positions, fps=fps_in), 30)
        assert abs(rr.duration - r.n_frames / fps_in + 1 / fps_in) <= 1 / 30


def test_normalise_round_trip_and_root_split(bandai_normal):
    m = map_to_canonical(load_motion(bandai_normal))
    local, traj = split_root(m)
    assert np.allclose(join_root(local, traj), m.positions, atol=1e-12)
    assert np.allclose(local[:, 0, [0, 2]], 0.0)
    X = flatten(local)
    n = fit_normaliser(X)
    assert np.allclose(n.denormalise(n.normalise(X)), X, atol=1e-12)
    assert np.allclose(n.normalise(X).mean(axis=0), 0, atol=1e-9)
    assert n.normalise(X).std() == pytest.approx(1.0)


def test_restoration_gives_reference_lengths(bandai_normal, cmu_happy):
    ref = map_to_canonical(load_motion(bandai_normal))
    lengths = reference_lengths(ref)
    noisy = ref.positions + np.random.default_rng(0).normal(0, 0.01, ref.positions.shape)
    out = restore_bone_lengths(noisy, ref.parents, lengths)
    bl = np.linalg.norm(out[:, 1:] - out[:, list(ref.parents[1:])], axis=-1)
    assert np.all(np.abs(bl - lengths[1:]) <= 1e-6 * lengths[1:])


def test_match_components_finds_permutation_and_sign():
    rng = np.random.default_rng(3)
    C1 = rng.standard_normal((5, 12))
    perm = np.array([3, 0, 4, 1, 2])
    C2 = C1[perm] * np.array([1, -1, 1, -1, 1])[:, None]
    order, signs, sim = match_components(C1, C2)
    assert np.allclose(signs[:, None] * C2[order], C1)
    assert np.allclose(sim, 1.0)


def _flipped(bm, rng):
    """The same basic motions with every component's sign drawn at random (W and C together)."""
    levels = []
    for d in bm.levels:
        s = rng.choice([-1.0, 1.0], d.C.shape[0])
        levels.append(dataclasses.replace(d, W=d.W * s, C=d.C * s[:, None]))
    return dataclasses.replace(bm, levels=levels)


def test_consistent_blend_and_exchange_do_not_depend_on_component_signs(bandai_session):
    """A component's sign is arbitrary (an SVD's, a LAPACK build's): the consistent reading's
    blend and every exchange must not change with it. It did where a matched pair shares no
    joint (cosine exactly 0: no sign makes the components agree; their weight curves decide) and
    where clip 1 has an unused component (the SVD completed V1 with arbitrary null-space
    directions)."""
    r = bandai_session.synthesize(Params(levels=3, mode="exchange", level=2))
    bm1, bm2 = r.basic_motions
    rng = np.random.default_rng(4)
    for mode, level in (("blend", 0), ("exchange", 0), ("exchange", 1), ("exchange", 2)):
        ref = Blender.build(bm1, bm2, mode=mode, level=level)
        for _ in range(5):
            other = Blender.build(_flipped(bm1, rng), _flipped(bm2, rng), mode=mode, level=level)
            np.testing.assert_allclose(other.change(1.0), ref.change(1.0), rtol=0, atol=1e-12)


def test_consistent_reading_projects_on_the_row_space_of_a_rank_deficient_clip():
    rng = np.random.default_rng(8)
    W1, W2 = rng.standard_normal((40, 4)), rng.standard_normal((40, 4))
    C1, C2 = rng.standard_normal((4, 12)), rng.standard_normal((4, 12))
    W1[:, 3], C1[3] = 0.0, 0.0  # an unused component, as the exact solver leaves
    d = [Decomposition(W, C, 1.0, "joint", "signed", 1, True, np.array([1.0])) for W, C in ((W1, C1), (W2, C2))]
    bms = [BasicMotions([x], np.zeros((40, 12)), np.ones(1)) for x in d]
    Q = Blender.build(*bms).Q
    order, signs, sim = match_components(C1, C2)
    expected = (signs[:, None] * C2[order]) @ np.linalg.pinv(C1) @ C1
    np.testing.assert_allclose(Q[:3], expected[:3], atol=1e-12)  # the unused row: its sign is its weights'
    np.testing.assert_allclose(np.abs(Q[3]), np.abs(expected[3]), atol=1e-12)


@pytest.fixture(scope="module")
def bandai_session(bandai_normal, bandai_old):
    return Session(load_motion(bandai_normal), load_motion(bandai_old))


def test_alpha_ends(bandai_session):
    """The paper's reconstruction-only synthesis (eq. 5 as METHOD.md reads it)."""
    s = bandai_session
    p = Params(alpha=0.0, synthesis="paper", feet="off", k=10, f=0.1, levels=1)
    r0 = s.synthesize(p)
    bm1, bm2 = r0.basic_motions
    prep = r0.prepared
    # alpha = 0: exactly clip 1's reconstruction W1 C1
    assert np.allclose(r0.before_restoration, prep.to_world(bm1.reconstruct(), 0.0), atol=1e-12)
    # alpha = 1: clip 2's components driven by clip 1's weights, W1 C2 V1 V1^T, with B's mean pose
    r1 = s.synthesize(p.replace(alpha=1.0))
    d1, d2 = bm1.levels[0], bm2.levels[0]
    order, signs, sim = match_components(d1.C, d2.C)
    # a pair with no joint in common: the sign of its weight curves' correlation
    corr = np.einsum("fk,fk->k", d1.W, d2.W[:, order])
    signs = np.where(sim <= 1e-12, np.where(corr < 0, -1.0, 1.0), signs)
    _, Vt1 = core_components(d1.C)
    X1 = d1.W @ ((signs[:, None] * d2.C[order]) @ Vt1.T @ Vt1)
    assert np.allclose(r1.before_restoration, prep.to_world(X1, 1.0), atol=1e-12)
    # in clip 1's timing: same frame count as clip A
    assert r1.motion.n_frames == prep.a.n_frames
    assert not np.allclose(r0.motion.positions, r1.motion.positions)
    # after restoration every bone has A's length
    bl = r1.motion.bone_lengths()[:, 1:]
    assert np.all(np.abs(bl - prep.lengths[1:]) <= 1e-6 * prep.lengths[1:])
    assert r1.metrics["bone_error_after_mm"] < 1e-6 < r1.metrics["bone_error_before_mm"]


def test_identical_clips_every_alpha_same(bandai_normal):
    m = load_motion(bandai_normal)
    s = Session(m, m)
    a = s.synthesize(Params(alpha=0.0)).motion.positions
    for alpha in (0.3, 1.0):
        assert np.allclose(s.synthesize(Params(alpha=alpha)).motion.positions, a, atol=1e-9)


def test_literal_reading_and_exchange(bandai_session):
    s = bandai_session
    paper = dict(synthesis="paper", feet="off", k=10, f=0.1, levels=1)
    lit = s.synthesize(Params(reading="literal", alpha=0.0, **paper))
    con = s.synthesize(Params(alpha=0.0, **paper))
    assert np.allclose(lit.motion.positions, con.motion.positions, atol=1e-9)  # alpha=0 agrees
    assert not np.allclose(s.synthesize(Params(reading="literal", alpha=1.0, **paper)).motion.positions,
                           s.synthesize(Params(alpha=1.0, **paper)).motion.positions)
    p = Params(mode="exchange", levels=3, level=2, alpha=1.0)  # the second basic motion (index 1)
    r = s.synthesize(p)
    bm1, bm2 = r.basic_motions
    bl = Blender.build(bm1, bm2, "exchange", "consistent", 1)
    # the other levels stay clip 1's: only level 1's rows of Q differ from P
    k = p.k
    diff = np.abs(bl.Q - bl.P).sum(axis=1)
    assert np.all(diff[:k] == 0) and np.all(diff[2 * k:] == 0) and np.any(diff[k:2 * k] > 0)
    with pytest.raises(ParameterError, match=r"must be in \[1, 3\] with --levels 3, got 4; raise --levels"):
        s.synthesize(p.replace(level=4))


def test_params_validation_states_range():
    with pytest.raises(ParameterError, match=r"alpha must be in \[0.0, 1.0\], got 1.5"):
        Params(alpha=1.5).validate()
    with pytest.raises(ParameterError, match=r"k must be in \[1, 100\]"):
        Params(k=0).validate()
    with pytest.raises(ParameterError, match="mode must be one of blend, exchange"):
        Params(mode="mix").validate()
    with pytest.raises(ParameterError, match="dtw_joint"):
        Params(dtw_joint="tail").validate()


def test_session_caches_and_metrics(bandai_session):
    s = bandai_session
    p = Params(k=8, f=0.2, levels=1)  # rank 8 of 54: the SVD bound is not zero
    assert not s.has_decomposition(p)
    r = s.synthesize(p)
    assert s.has_decomposition(p.replace(alpha=0.9))
    m = r.metrics
    for key in ("rmse_mm", "svd_bound_mm", "ratio_to_svd_bound", "nnz_fraction", "bone_error_before_mm",
                "bone_error_after_mm", "foot_skate_mm", "dtw_cost", "n_iter"):
        assert np.isfinite(m[key]), key
    assert m["ratio_to_svd_bound"] >= 1.0
    assert m["absent_joints"] == ["l_hand", "r_hand"] and len(m["joints"]) == 18
    again = s.synthesize(p.replace(alpha=0.2))
    assert again.timings_ms["decompose"] < r.timings_ms["decompose"]


def test_cmu_pair_at_120fps(cmu_happy, cmu_clumsy):
    s = Session(load_motion(cmu_happy), load_motion(cmu_clumsy))
    r = s.synthesize(Params())
    assert r.motion.fps == 30 and len(r.motion.joint_names) == 20
    assert r.prepared.b_warped.n_frames == r.prepared.a.n_frames
    assert np.all(np.isfinite(r.motion.positions))


def test_decompose_clip_on_real_data(cmu_happy):
    res = decompose_clip(load_motion(cmu_happy), Params(k=10, f=1.0))
    assert res.metrics["ratio_to_svd_bound"] == pytest.approx(1.0, abs=0.01)
    assert res.reconstruction.n_frames == res.motion.n_frames


def test_one_frame_and_static_clips_are_clear_errors(bandai_normal):
    m = load_motion(bandai_normal)
    one = m.with_positions(m.positions[:1])
    with pytest.raises(MotionViewerError, match="at least 4 frames"):
        Session(one, m).synthesize()
    still = m.with_positions(np.repeat(m.positions[:1], 50, axis=0))
    with pytest.raises(MotionViewerError, match="do not move"):
        Session(still, still).synthesize()
