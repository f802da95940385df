"""Issue 26: the sparse components carry the style (the ``difference`` synthesis, the default).

What a user changes (k, f, the levels, the carried or exchanged basic motion) moves the walk; the
result stays A at alpha = 0, between the clips in an exchange, with planted feet; and every level
is explained in ``style_components``.
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from motionviewer.core.difference import CANCEL_LIMIT, StyleDifference, rebuild_rep, style_rep
from motionviewer.core.metrics import jitter_mm, pose_distance_mm, skating_mm
from motionviewer.core.params import Params, parse_carry
from motionviewer.core.errors import ParameterError
from motionviewer.core.pipeline import Session
from motionviewer.core.synthesis import trajectory_steps
from motionviewer.sources import open_motion

DEMO_PAIRS = [("demo:neutral", "demo:limp-left"), ("demo:happy", "demo:sad")]
BANDAI = ["angry", "happy", "not-confident", "old", "proud", "sad", "tired"]


def _shared_pairs(shared_data):
    b = shared_data / "bandai-walks"
    pairs = [(b / "dataset-1_walk_normal_001.bvh", b / f"dataset-1_walk_{s}_001.bvh") for s in BANDAI]
    c = shared_data / "cmu-142"
    return pairs + [(c / "142_08.bvh", c / f"{x}.bvh") for x in ("142_02", "142_09")]


@pytest.fixture(scope="module")
def demo_session():
    return Session(open_motion("demo:neutral"), open_motion("demo:limp-left"))


def test_defaults_are_the_difference_form():
    p = Params()
    assert (p.synthesis, p.feet, p.carry) == ("difference", "lock", "all")
    assert p.validate().carried == tuple(range(1, p.levels + 1))


def test_rep_round_trip_is_exact(demo_session):
    prep = demo_session.prepared(Params())
    steps = trajectory_steps(prep.traj_a)
    rep = style_rep(prep.local_a, steps, prep.parents, prep.lengths)
    local, st = rebuild_rep(rep, prep.parents, prep.lengths)
    assert rep.shape == (prep.n_frames, 3 * len(prep.joint_names))
    assert np.abs(local - prep.local_a).max() < 1e-9
    assert np.abs(st - steps).max() < 1e-12


def test_alpha_zero_is_a_and_carry_none_is_a(demo_session):
    prep = demo_session.prepared(Params())
    for p in (Params(alpha=0.0), Params(alpha=1.0, carry="none")):
        r = demo_session.synthesize(p)
        assert np.abs(r.motion.positions - prep.a.positions).max() < 1e-6
        assert r.metrics["bone_error_after_mm"] < 1e-6


def test_the_decomposition_is_read(demo_session):
    # the default's alpha = 1 result moves when k, f, the levels or the carried level change
    base = demo_session.synthesize(Params(alpha=1.0)).motion.positions
    for change in (dict(k=1), dict(f=0.05), dict(levels=1), dict(carry="1")):
        other = demo_session.synthesize(Params(alpha=1.0, **change)).motion.positions
        assert pose_distance_mm(other, base) >= 5.0, change


def test_exchange_is_one_carried_level(demo_session):
    ex = demo_session.synthesize(Params(mode="exchange", level=2, alpha=0.7)).motion.positions
    carried = demo_session.synthesize(Params(carry="2", alpha=0.7)).motion.positions
    assert np.abs(ex - carried).max() < 1e-9


def test_carry_is_checked():
    assert parse_carry("1, 3", 3) == (1, 3)
    assert parse_carry("all", 2) == (1, 2)
    assert parse_carry("none", 2) == ()
    with pytest.raises(ParameterError, match="there are 2"):
        Params(carry="3", levels=2).validate()
    with pytest.raises(ParameterError, match="carry must be"):
        Params(carry="one").validate()
    assert Params(carry="2,1", levels=2).validate().carry == "all"


def test_style_components_explain_the_levels(demo_session):
    r = demo_session.synthesize(Params(alpha=1.0))
    sc = r.metrics["style_components"]
    p = r.params
    assert [lv["level"] for lv in sc["levels"]] == list(range(1, p.levels + 1))
    sd = demo_session.style_difference(p)
    assert sc["captured"] == pytest.approx(sd.captured())
    # the levels' shares add up to what they capture together (each removes its share of the residual)
    assert sum(lv["energy_share"] for lv in sc["levels"]) == pytest.approx(1 - float(
        np.sum(sd.basic_motions.residual ** 2) / np.sum((sd.D / sd.scale) ** 2)), abs=1e-9)
    first = sc["levels"][0]
    assert first["energy_share"] > 0.5  # the first basic motion holds most of the difference
    assert first["components"] and all(c["joints"] and c["energy_share"] > 0 for c in first["components"])
    assert set(first["joints"]) == {j for c in first["components"] for j in c["joints"]}
    # the knee the limp hurts is the first basic motion's: it alone covers most of that gap
    assert first["feature_shares"]["knee_range_l"] > 0.5
    assert sc["cancelling"] == (sc["cancellation"] > CANCEL_LIMIT)
    assert (sc["note"] is not None) == sc["cancelling"]
    json.dumps(sc)  # JSON-ready


def test_cancellation_is_measured():
    # two components that cancel: w c and -0.9 w c have energies 1 and 0.81 against 0.01 for their sum
    from motionviewer.core.decomposition import BasicMotions, Decomposition

    rng = np.random.default_rng(0)
    w, c = rng.normal(size=40), rng.normal(size=9)
    W = np.column_stack([w, w])
    C = np.vstack([c, -0.9 * c])
    D = W @ C
    bm = BasicMotions([Decomposition(W, C, 1.0, "joint", "signed", 0, True, np.zeros(1))], np.zeros_like(D), np.ones(1))
    sd = StyleDifference(np.zeros_like(D), D, bm, 1.0, [D])
    assert sd.cancellation() == pytest.approx(1.81 / 0.01)
    assert sd.captured() == pytest.approx(1.0)
    honest = StyleDifference(np.zeros_like(D), D, BasicMotions([Decomposition(W[:, :1] * 0.1, C[:1], 1.0, "joint",
                                                                             "signed", 0, True, np.zeros(1))],
                                                               np.zeros_like(D), np.ones(1)), 1.0, [D])
    assert honest.cancellation() == pytest.approx(1.0)


def test_exchange_stays_between_the_clips(demo_session):
    prep = demo_session.prepared(Params())
    gap = pose_distance_mm(prep.b_warped.positions, prep.a.positions)
    for k, f in ((1, 0.3), (3, 0.4), (6, 0.6)):
        for level in (1, 2, 3):
            r = demo_session.synthesize(Params(mode="exchange", levels=3, level=level, k=k, f=f, alpha=1.0))
            assert r.metrics["distance_to_a_mm"] <= gap + 10.0, (k, f, level)


@pytest.mark.parametrize("pair", [DEMO_PAIRS[0], pytest.param(DEMO_PAIRS[1], marks=pytest.mark.xfail(
    strict=True, reason="known miss (docs/method.md): at alpha = 0.25 the happy/sad demo skates 14.4 mm/frame "
    "against a bound of 13.3 (A's own feet slide 10.7)"))], ids=lambda p: f"{p[0]}-{p[1]}")
def test_feet_planted_at_every_alpha(pair):
    s = Session(open_motion(pair[0]), open_motion(pair[1]))
    p = Params()
    prep = s.prepared(p)
    names, fps = prep.joint_names, p.fps
    worst = 1.2 * max(skating_mm(prep.a.positions, names, fps), skating_mm(prep.b.positions, names, fps)) + 0.5
    for alpha in (0.0, 0.25, 0.5, 0.75, 1.0):
        r = s.synthesize(p.replace(alpha=alpha))
        assert r.metrics["skating_mm"] <= worst, alpha
        assert r.metrics["floor_penetration_mm"] <= 1.0
        assert r.metrics["jitter_mm"] <= 1.5 * r.metrics["jitter_a_mm"]


def test_skating_measure():
    # a foot on the floor sliding 2 mm a frame at 30 fps skates 2 mm/frame; lifted 3 cm it counts nothing
    F = 30
    names = ("hips", "l_ankle", "r_ankle")
    pos = np.zeros((F, 3, 3))
    pos[:, 0, 1] = 1.0
    pos[:, 1, 0] = np.arange(F) * 0.002
    pos[:, 2, 1] = 0.05  # the other foot in the air: it counts nothing
    assert skating_mm(pos, names, 30.0) == pytest.approx(2.0, rel=1e-6)
    pos[:, 1, 1] = 0.03  # 3 cm over the floor: no weight
    assert skating_mm(pos, names, 30.0, floor={"ankle": 0.0}) == pytest.approx(0.0, abs=1e-9)
    # the same slide at 120 fps is four times the slide per frame at 30 fps
    pos[:, 1, 1] = 0.0
    assert skating_mm(pos, names, 120.0) == pytest.approx(8.0, rel=1e-6)


def test_cli_prints_and_exports_style_components():
    run = subprocess.run([sys.executable, "-m", "motionviewer", "synth", "demo:neutral", "demo:limp-left", "--json"],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    sc = json.loads(run.stdout)["style_components"]
    assert len(sc["levels"]) == Params().levels
    text = subprocess.run([sys.executable, "-m", "motionviewer", "synth", "demo:neutral", "demo:limp-left",
                           "--carry", "1,2"], capture_output=True, text=True, timeout=300)
    assert text.returncode == 0, text.stderr
    assert "carried: 1, 2" in text.stdout
    rows = [ln for ln in text.stdout.splitlines() if "components on" in ln]
    assert len(rows) == Params().levels
    # one line per level, numbered from 1, the carried ones marked with *
    assert [ln.split()[1] for ln in rows if ln.lstrip().startswith("*")] == ["1", "2"]
    assert [ln.split()[0].lstrip("*") or ln.split()[1] for ln in rows] == [str(i) for i in range(1, Params().levels + 1)]


# -- on the real captures --------------------------------------------------------------------

@pytest.fixture(scope="module")
def shared_sessions(shared_data):
    return [(a.stem, b.stem, Session(open_motion(str(a)), open_motion(str(b)))) for a, b in _shared_pairs(shared_data)]


def test_controls_move_the_walk_on_every_shared_pair(shared_sessions):
    # the done-when: k = 1, f = 0.05 and levels = 1 each move the alpha = 1 result by >= 5 mm
    # (mean joint distance) from the default's; exchanging level 2 instead of 1 moves it by >= 10 mm
    for a, b, s in shared_sessions:
        p = Params(alpha=1.0)
        base = s.synthesize(p).motion.positions
        for change in (dict(k=1), dict(f=0.05), dict(levels=1)):
            moved = pose_distance_mm(s.synthesize(p.replace(**change)).motion.positions, base)
            assert moved >= 5.0, (a, b, change, moved)
        e1 = s.synthesize(p.replace(mode="exchange", level=1)).motion.positions
        e2 = s.synthesize(p.replace(mode="exchange", level=2)).motion.positions
        assert pose_distance_mm(e1, e2) >= 10.0, (a, b)


#: what the default misses on the shared pairs, measured (benchmarks/style_transfer.py; docs/method.md),
#: since the DTW follows B's walk (the pose DTW held B on a standing frame on both CMU pairs, so
#: their shares were measured against a statue)
_N = "dataset-1_walk_normal_001"
KNOWN_MISSES = {
    # knee asymmetry, a difference of two knee ranges, reaches 0.76-0.77 of its gap at alpha = 1 (the
    # ranges themselves 0.9-1.05); angry's step width 0.77 of a 2.3 cm gap; old's pelvis bob first
    # moves 0.13 of its 5 mm gap away from B's
    (_N, "dataset-1_walk_angry_001"): {"knee_asymmetry", "step_width"},
    (_N, "dataset-1_walk_old_001"): {"knee_asymmetry", "pelvis_bob"},
    # the long CMU takes (turns, pauses): the ranges of blends of curves still out of phase after the
    # warp dip part way (the interpolation baseline misses the same features); B's own capture shakes
    # 2.1-2.6x A's (142_09 1.90x A's), and 142_02's weighted skating is 1.9 mm/frame over its bound
    ("142_08", "142_02"): {"arm_swing", "knee_range_l", "knee_range_r", "skating", "jitter"},
    ("142_08", "142_09"): {"knee_range_r", "jitter"},
}


def test_quality_holds_on_every_shared_pair(shared_sessions):
    from motionviewer.core.quality import measure, monotone

    for a, b, s in shared_sessions:
        known = KNOWN_MISSES.get((a, b), set())
        m = measure(s, Params())
        shares = {k: [r["gap_share"][k] for r in m["rows"]] for k in m["rows"][-1]["gap_share"]
                  if m["rows"][-1]["gap_share"][k] is not None}
        for k, v in shares.items():
            if k not in known:
                assert monotone(v) and v[-1] >= 0.8, (a, b, k, v)
        p = Params()
        prep = s.prepared(p)
        names, fps = prep.joint_names, p.fps
        worst = 1.2 * max(skating_mm(prep.a.positions, names, fps), skating_mm(prep.b.positions, names, fps)) + 0.5
        gap = pose_distance_mm(prep.b_warped.positions, prep.a.positions)
        r0 = s.synthesize(p.replace(alpha=0.0))
        assert r0.metrics["distance_to_a_mm"] <= 1.0, (a, b)
        for alpha in (0.25, 0.5, 0.75, 1.0):
            r = s.synthesize(p.replace(alpha=alpha))
            m = r.metrics
            assert m["skating_mm"] <= worst or "skating" in known, (a, b, alpha)
            # where B's own capture shakes more than A's, 1.5x A's would mean smoothing B away
            shake = max(m["jitter_a_mm"], jitter_mm(prep.b.positions)) if "jitter" in known else m["jitter_a_mm"]
            assert m["jitter_mm"] <= 1.5 * shake, (a, b, alpha)
            assert m["floor_penetration_mm"] <= 1.0, (a, b, alpha)
            assert m["bone_error_after_mm"] < 1e-6 and m["restore_max_mm"] < 1e-6, (a, b, alpha)
        for level in range(1, p.levels + 1):
            r = s.synthesize(p.replace(mode="exchange", level=level, alpha=1.0))
            assert r.metrics["distance_to_a_mm"] <= gap + 10.0, (a, b, level)


def test_pentadiagonal_solver_kernel_and_python_agree():
    from motionviewer.core import contacts

    rng = np.random.default_rng(1)
    for n in (1, 2, 3, 7, 50):
        A = np.zeros((n, n))
        for i in range(n):  # a positive-definite pentadiagonal matrix
            for j in range(max(0, i - 2), min(n, i + 3)):
                A[i, j] = A[j, i] = 0.1 * rng.normal() if i != j else 0.0
        A += np.diag(np.abs(A).sum(axis=1) + 1.0 + rng.uniform(size=n))
        b = rng.normal(size=(n, 3))
        o1, o2 = np.diag(A, 1).copy(), np.diag(A, 2).copy()
        x = contacts.solve_pentadiagonal(np.diag(A).copy(), o1, o2, b)
        assert np.allclose(A @ x, b, atol=1e-10)
        D, l1, l2 = np.empty(n), np.empty(max(n - 1, 1)), np.empty(max(n - 2, 1))
        xp = contacts._penta_python(np.diag(A).copy(), o1, o2, b.copy(), D, l1, l2)
        assert np.allclose(xp, x, atol=1e-12)


def test_the_compiled_leg_solve_is_the_numpy_one(demo_session, monkeypatch):
    from motionviewer.core import contacts

    if contacts._plant_kernel() is None:
        pytest.skip("the compiled kernels are not built here (the numpy path is the only one)")
    p = Params().validate()
    prep = demo_session.prepared(p)
    floor = demo_session._feet_data(p)[0]
    sa, sb = demo_session._slides(p, prep)
    for alpha in (0.0, 0.4, 1.0):
        before = demo_session.synthesize(p.replace(alpha=alpha)).before_restoration
        slides = contacts.blend_slides(sa, sb, alpha)
        fast = contacts.plant_feet(before, prep.joint_names, prep.lengths, floor, slides)
        monkeypatch.setenv("MOTIONVIEWER_NO_PLANT_KERNEL", "1")
        slow = contacts.plant_feet(before, prep.joint_names, prep.lengths, floor, slides)
        monkeypatch.delenv("MOTIONVIEWER_NO_PLANT_KERNEL")
        assert np.abs(fast - slow).max() < 1e-12
        assert alpha > 0 or np.abs(fast - before).max() < 1e-9


def test_b_in_a_timing_walks_as_b_does_on_every_shared_pair(shared_sessions):
    # the default DTW once held 602 of CMU 142_08's 759 frames on one standing frame of 142_02: B
    # "in A's timing" stood still, the alpha = 1 result walked 0.5 m in 25 s, and every gap share
    # was measured against a statue. Warped B must keep B's own gait, and the alpha = 1 result
    # must travel about as far as B does.
    from motionviewer.core.quality import b_kept

    for a, b, s in shared_sessions:
        p = Params(alpha=1.0)
        prep = s.prepared(p)
        assert b_kept(prep) >= 0.8, (a, b, b_kept(prep))
        hips = prep.joint_names.index("hips")

        def travel(pos):
            return float(np.linalg.norm(np.diff(pos[:, hips][:, [0, 2]], axis=0), axis=1).sum())

        # B's own travel over the frames the warp uses (an open-ended warp uses part of B)
        idx = prep.warp_index
        lo, hi = int(np.floor(idx.min())), int(np.ceil(idx.max())) + 1
        ratio = travel(s.synthesize(p).motion.positions) / travel(prep.b.positions[lo:hi])
        assert 0.7 <= ratio <= 1.4, (a, b, ratio)


def test_z_scored_feet_align_on_phase_not_amplitude():
    from motionviewer.core import dtw

    t = np.arange(240) / 30.0
    names = ["l_ankle", "r_ankle"]

    def clip(amplitude, phase, start=0):
        local = np.zeros((len(t) + start, 2, 3))
        for j, off in enumerate((0.0, np.pi)):
            local[start:, j, 1] = 0.1 + amplitude * np.maximum(0.0, np.sin(2 * np.pi * t + off + phase))
        local[:start, :, 1] = 0.1  # standing first
        return local

    a = clip(0.08, 0.0)
    b = clip(0.25, 0.0, start=60)  # a high-stepping walk that stands for 2 s first
    sa = dtw.foot_signal(a, names, feature="feet-z")
    sb = dtw.foot_signal(b, names, feature="feet-z")
    assert np.allclose(sa.mean(axis=0), 0.0) and np.allclose(sa.std(axis=0), 1.0)
    al = dtw.align(sa, sb, open_end=True)
    # A's walk is matched to B's walk, in step (the raw heights hold A on B's standing frames)
    assert np.median(np.abs(al.index_b - (np.arange(240) + 60))) <= 1.0
    # a foot that never moves does not divide by zero
    still = np.zeros((10, 2, 3))
    assert np.all(np.isfinite(dtw.foot_signal(still, names, feature="feet-z")))
