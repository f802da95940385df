"""The synthesis users see: alpha = 0 is A, style moves toward B, feet on the floor, bodies kept.

These assert the targets of the synthesis-quality issue that hold as properties on the real pairs
(``benchmarks/style_transfer.py`` prints every figure, including the targets not met yet: knee
ranges on two Bandai pairs, both CMU pairs, skating and jitter ratios).
"""

from __future__ import annotations

import numpy as np
import pytest

from motionviewer.core.contacts import blend_contacts, detect_contacts, keep_feet_above_floor, two_bone_ik
from motionviewer.core.dtw import smooth_index
from motionviewer.core.motion import bone_lengths
from motionviewer.core.pipeline import Params, Session
from motionviewer.core.quality import ALPHAS, measure, monotone
from motionviewer.core.style import FEATURES, gap_share, gait_features
from motionviewer.core.synthesis import blend_in_directions, slerp_directions
from motionviewer.sources import open_motion

BANDAI_STYLES = ["angry", "happy", "not-confident", "old", "proud", "sad", "tired"]
KNEES = {"knee_range_l", "knee_range_r", "knee_asymmetry"}


@pytest.fixture(scope="module")
def bandai_measures(shared_data):
    folder = shared_data / "bandai-walks"
    a = open_motion(str(folder / "dataset-1_walk_normal_001.bvh"))
    out = {}
    for style in BANDAI_STYLES:
        s = Session(a, open_motion(str(folder / f"dataset-1_walk_{style}_001.bvh")))
        out[style] = measure(s, Params())
    return out


@pytest.fixture(scope="module")
def cmu_measures(shared_data):
    folder = shared_data / "cmu-142"
    a = open_motion(str(folder / "142_08.bvh"))
    return {b: measure(Session(a, open_motion(str(folder / f"{b}.bvh"))), Params()) for b in ("142_02", "142_09")}


@pytest.fixture(scope="module")
def limp_measure():
    return measure(Session(open_motion("demo:neutral"), open_motion("demo:limp-left")), Params())


def _all_rows(measures):
    return [(name, r) for name, m in measures.items() for r in m["rows"]]


def test_alpha_zero_is_clip_a(bandai_measures, cmu_measures, limp_measure):
    for name, m in {**bandai_measures, **cmu_measures, "limp": limp_measure}.items():
        assert m["rows"][0]["alpha"] == 0.0
        assert m["rows"][0]["distance_to_a_mm"] <= 1.0, name


def test_interpolate_baseline_alpha_zero_is_clip_a_too():
    s = Session(open_motion("demo:neutral"), open_motion("demo:old"))
    r = s.synthesize(Params(synthesis="interpolate", alpha=0.0))
    np.testing.assert_allclose(r.motion.positions, r.prepared.a.positions, atol=1e-6)


def test_paper_reading_is_still_the_reconstruction():
    s = Session(open_motion("demo:neutral"), open_motion("demo:old"))
    r = s.synthesize(Params(synthesis="paper", feet="off", alpha=0.0, k=10, f=0.1, levels=1))
    assert r.metrics["distance_to_a_mm"] > 5.0  # A's sparse reconstruction, as the paper writes it
    assert r.metrics["synthesis"] == "paper"


def test_feet_stay_above_the_floor(bandai_measures, cmu_measures, limp_measure):
    for name, r in _all_rows({**bandai_measures, **cmu_measures, "limp": limp_measure}):
        assert r["floor_penetration_mm"] <= 5.0, (name, r["alpha"])


def test_restoration_barely_acts(bandai_measures, cmu_measures, limp_measure):
    for name, r in _all_rows({**bandai_measures, **cmu_measures, "limp": limp_measure}):
        assert r["restore_max_mm"] <= 20.0, (name, r["alpha"])


#: measured misses besides the knees' (docs/method.md, "Where the default misses"): angry's step
#: width reaches 0.77 of its 2.3 cm gap; old's pelvis bob first moves 0.13 of its 5 mm gap away
BANDAI_MISSES = {"angry": {"step_width"}, "old": {"pelvis_bob"}}


def test_style_moves_monotonically_toward_b(bandai_measures):
    """Every feature where A and B clearly differ rises with alpha and reaches >= 0.8 of the gap, on
    all seven Bandai pairs; the knee features are left out here (two pairs miss, see the benchmark),
    and the measured misses of :data:`BANDAI_MISSES`."""
    checked = 0
    for style, m in bandai_measures.items():
        rows = m["rows"]
        for k in FEATURES:
            if k in KNEES or rows[-1]["gap_share"][k] is None or k in BANDAI_MISSES.get(style, ()):
                continue
            shares = [r["gap_share"][k] for r in rows]
            assert monotone(shares), (style, k, shares)
            assert shares[-1] >= 0.8, (style, k, shares)
            checked += 1
    assert checked >= 30


def test_limp_asymmetry_is_carried(limp_measure):
    shares = [r["gap_share"]["knee_asymmetry"] for r in limp_measure["rows"]]
    assert shares[-1] is not None and shares[-1] >= 0.8 and monotone(shares)
    for k in FEATURES:
        s = [r["gap_share"][k] for r in limp_measure["rows"]]
        if s[-1] is not None:
            assert monotone(s) and s[-1] >= 0.8, (k, s)


def test_pelvis_bob_follows_alpha():
    s = Session(open_motion("demo:neutral"), open_motion("demo:limp-left"))
    bobs = [s.synthesize(Params(alpha=a)).metrics["style"]["result"]["pelvis_bob"] for a in ALPHAS]
    sty = s.synthesize(Params(alpha=0.0)).metrics["style"]
    lo, hi = sorted((sty["a"]["pelvis_bob"], sty["b"]["pelvis_bob"]))
    assert bobs[0] > 0.005  # A's pelvis moves: it is not frozen
    for b in bobs:
        assert lo - 0.003 <= b <= hi + 0.003


def test_gap_share_definition():
    fa = {k: 0.0 for k in FEATURES}
    fb = {k: 10.0 for k in FEATURES}
    fo = {k: 5.0 for k in FEATURES}
    fb["step_width"] = 0.001  # below the smallest gap that counts
    share = gap_share(fa, fb, fo)
    assert share["trunk_lean"] == pytest.approx(0.5)
    assert share["step_width"] is None


def test_features_are_heading_free():
    m = open_motion("demo:neutral")
    from motionviewer.core.pipeline import canonical_clip
    from motionviewer.core.preprocess import split_root

    c = canonical_clip(m)
    local, _ = split_root(c)
    f1 = gait_features(local, c.joint_names, c.fps)
    th = 0.7
    R = np.array([[np.cos(th), 0, np.sin(th)], [0, 1, 0], [-np.sin(th), 0, np.cos(th)]])
    local2, _ = split_root(c.with_positions(c.positions @ R.T + np.array([3.0, 0.0, -2.0])))
    f2 = gait_features(local2, c.joint_names, c.fps)
    for k in FEATURES:
        assert f2[k] == pytest.approx(f1[k], abs=1e-6), k


def test_direction_blend_keeps_bone_lengths():
    c = open_motion("demo:neutral")
    from motionviewer.core.pipeline import canonical_clip

    a = canonical_clip(c)
    b = canonical_clip(open_motion("demo:old"))
    n = min(a.n_frames, b.n_frames)
    lengths = np.median(a.bone_lengths(), axis=0)
    for alpha in (0.0, 0.3, 1.0):
        out = blend_in_directions(a.positions[:n], b.positions[:n], alpha, a.parents, lengths)
        np.testing.assert_allclose(bone_lengths(out, a.parents)[:, 1:], np.broadcast_to(lengths[1:], (n, len(lengths) - 1)),
                                   atol=1e-9)
    u = np.array([[1.0, 0, 0]])
    v = np.array([[0.0, 1, 0]])
    np.testing.assert_allclose(slerp_directions(u, v, 0.5), [[np.sqrt(0.5), np.sqrt(0.5), 0]], atol=1e-12)


def test_two_bone_ik_reaches_and_keeps_lengths():
    rng = np.random.default_rng(0)
    hip = rng.normal(size=(50, 3))
    knee = hip + np.array([0.0, -0.4, 0.05])
    target = hip + rng.normal(scale=0.3, size=(50, 3)) + np.array([0, -0.5, 0])
    k, a = two_bone_ik(hip, knee, target, 0.42, 0.40)
    np.testing.assert_allclose(np.linalg.norm(k - hip, axis=1), 0.42, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(a - k, axis=1), 0.40, atol=1e-9)
    reach = np.linalg.norm(target - hip, axis=1) < 0.8
    np.testing.assert_allclose(a[reach], target[reach], atol=1e-9)


def test_keeping_clip_a_above_its_own_floor_changes_nothing():
    from motionviewer.core.metrics import floor_heights
    from motionviewer.core.pipeline import canonical_clip

    a = canonical_clip(open_motion("demo:limp-left"))
    lengths = np.median(a.bone_lengths(), axis=0)
    floor = floor_heights(a.positions, a.joint_names)
    c = detect_contacts(a.positions, a.joint_names, a.fps, floor)
    assert c.any(axis=0).all() and np.array_equal(blend_contacts(c, c, 0.5), c)
    out = keep_feet_above_floor(a.positions, a.joint_names, lengths, floor)
    assert np.abs(out - a.positions).max() < 2e-3  # only the retargeting's sub-mm rounding


def test_smooth_index_keeps_a_straight_warp():
    idx = np.arange(100.0) * 1.5
    np.testing.assert_allclose(smooth_index(idx), idx, atol=1e-9)
    stairs = np.repeat(np.arange(50.0), 2)
    sm = smooth_index(stairs)
    assert np.all(np.diff(sm) >= 0) and sm[0] == 0 and sm[-1] == 49
    assert np.abs(np.diff(sm, 2)).max() < np.abs(np.diff(stairs, 2)).max()


@pytest.mark.parametrize("integer", [False, True])
def test_open_end_oracle_matches_the_kernel(integer):
    from motionviewer.core import dtw, dtw_kernel

    if not dtw_kernel.available():
        pytest.skip("the compiled DTW kernel is not built here (pip install -e . builds it)")
    rng = np.random.default_rng(7)
    for _ in range(150):
        n, m = rng.integers(2, 30, 2)
        d = int(rng.integers(1, 3))
        a, b = rng.normal(size=(n, d)), rng.normal(size=(m, d))
        if integer:  # ties everywhere
            a, b = np.round(a), np.round(b)
        c1, p1 = dtw.dtw_numpy(a, b, open_end=True)
        c2, p2 = dtw_kernel.dtw_path(a, b, open_end=True)
        assert c1 == pytest.approx(c2) and np.array_equal(p1, p2)
        assert p1[0][0] == 0 and p1[-1][0] == n - 1  # every frame of A is covered


def test_open_end_lets_b_start_later():
    from motionviewer.core.dtw import align

    t = np.linspace(0, 4 * np.pi, 120)
    a = np.sin(t)
    b = np.sin(np.linspace(-np.pi, 4 * np.pi, 150))  # B starts half a cycle earlier
    closed, opened = align(a, b), align(a, b, open_end=True)
    assert opened.path[0][1] > 10 and opened.cost < closed.cost
    s = Session(open_motion("demo:neutral"), open_motion("demo:limp-left"))
    r = s.synthesize(Params(dtw_open=True))
    assert r.prepared.alignment.path[0][0] == 0 and r.metrics["distance_to_b_mm"] > 0


def test_no_empty_components_on_real_clips(shared_data):
    """The exact step's best allocation leaves one of ten components empty on 6 of the 11 real
    clips; the repair re-seeds it on the joint of largest residual energy, within the budget, and
    the error falls (0.98-0.997 of what it was, measured)."""
    from motionviewer.core.decomposition import decompose, decompose_levels
    from motionviewer.core.pipeline import canonical_clip
    from motionviewer.core.preprocess import fit_normaliser, flatten, split_root
    from motionviewer.core.repair import find_degenerate

    files = sorted((shared_data / "bandai-walks").glob("*.bvh")) + sorted((shared_data / "cmu-142").glob("*.bvh"))
    repaired = 0
    for f in files:
        m = canonical_clip(open_motion(str(f)))
        local, _ = split_root(m)
        X = fit_normaliser(flatten(local)).normalise(flatten(local))[::4]  # every 4th frame keeps it quick
        raw = decompose(X, 10, 0.1)
        d = decompose_levels(X, 1, 10, 0.1).levels[0]
        empty, pairs = find_degenerate(d.W, d.C)
        assert not empty and not pairs, f.name
        assert d.nnz_fraction <= 0.1 + 1e-9
        assert np.sum((X - d.reconstruct()) ** 2) <= np.sum((X - raw.reconstruct()) ** 2) * (1 + 1e-9)
        repaired += bool(find_degenerate(raw.W, raw.C)[0])
    assert repaired >= 1  # the case is real, not hypothetical


def test_a_huge_unwindowed_dtw_is_refused_at_once():
    from motionviewer.core.dtw import align
    from motionviewer.core.errors import ParameterError

    a = np.zeros((20000, 2))
    with pytest.raises(ParameterError, match="--dtw-window"):
        align(a, a)
