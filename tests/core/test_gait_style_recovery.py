"""What the method recovers from walks whose style difference is known.

``demo:limp-left`` differs from ``demo:neutral`` by construction in its left knee (a stiff,
guarded knee: 43-47 degrees of flexion range against 63-65). So exchanging the basic motion that
carries the style (paper eq. 7) into the neutral walk should move the synthesised left-knee curve
toward the limp's, compared with the ``alpha = 0`` result (the neutral walk's own reconstruction).

Measured at the paper's settings (k = 10, f = 0.1) on five seed pairs (neutral seed, limp seed),
99th-percentile left-knee flexion (the swing peak) and RMS distance of the left-knee curve to the
limp's (DTW-warped into the neutral's timing), exchange at alpha = 1 against alpha = 0, with the
default exact component step:

========================  ================================  ===================================
exchange                  peak drop toward the limp (deg)   RMS to the limp's curve (deg)
========================  ================================  ===================================
m = 1, level 0            1.4 2.5 4.4 4.4 2.1 (mean 3.0;    12.2 -> 14.4 (per pair: closer by
                          the gap is 16.2: 61.6 vs 45.4)    0.5 1.3, farther by 5.2 8.8, closer 0.8)
m = 2, level 0 / 1        mean 3.8 / 1.8                    12.4 -> 14.3 / 12.3
m = 3, level 0 / 1 / 2    mean 2.8 / 1.8 / -0.1             12.4 -> 14.6 / 12.3 / 12.3
========================  ================================  ===================================

With the paper's IHT step (``solver="iht"``) the m = 1 exchange drops the peak by 4.6 5.9 3.4 0.7
4.8 (mean 3.9) and the RMS goes 12.1 -> 12.7: the more accurate decomposition recovers this style
a little less well here, a reminder that reconstruction error is not the measure of style.

Since empty components are re-seeded after each decomposition (``core/repair.py``; the exact
step's allocation had left one of ten empty on these walks), the m = 1 drops are 0.08 0.58 3.18
4.90 3.65 (mean 2.5) and the m = 3 level-0 drops -0.22 0.16 2.97 5.85 3.43 (mean 2.4).

What holds: exchanging the first basic motion lowers the left knee's swing peak toward the
limp's on four of five pairs or all five (the first pair's change is within noise), and the first level moves it more than the deepest one. What does not: the
whole left-knee curve does not come closer to the limp's on average (two of five pairs end
farther, the knee held more bent through stance), and the exchange is not side-selective (the
right knee's peak drops too, away from the limp's sound right knee). With an earlier version of
the generator whose knee snapped straight at every toe off, the same exchange looked better
(peak 7.2 degrees closer, RMS 11.5 -> 10.2, closer on 4 of 5 pairs): the style difference the
method finds depends on details of the walks, not only on the stiff knee. These tests assert what
holds; the rest is reported here rather than tested into passing.
"""

from __future__ import annotations

import numpy as np
import pytest

from motionviewer.sources import demo_motion
from motionviewer.core.pipeline import Params, Session

PAIRS = ((0, 0), (1, 2), (3, 4), (5, 6), (7, 8))
# the paper's own exchange (reconstruction-only, left-ankle DTW with pinned ends, no foot locking)
PAPER = Params(k=10, f=0.1, levels=1, mode="exchange", synthesis="paper", feet="off", dtw_feature="height", dtw_open=False)


def knee_flexion(positions, names, side="l"):
    """Knee flexion in degrees (0 = straight), shape (n_frames,), from joint positions."""
    i = names.index
    hip, knee, ankle = (positions[:, i(f"{side}_{j}")] for j in ("hip", "knee", "ankle"))
    u, v = hip - knee, ankle - knee
    cos = np.sum(u * v, axis=1) / np.linalg.norm(u, axis=1) / np.linalg.norm(v, axis=1)
    return 180.0 - np.degrees(np.arccos(np.clip(cos, -1, 1)))


@pytest.fixture(scope="module")
def exchanges():
    """Per (levels, level): rows of (peak before, peak after, limp's peak, RMS before, RMS after)."""
    out = {}
    for seed_a, seed_b in PAIRS:
        session = Session(demo_motion(f"demo:neutral?seed={seed_a}"), demo_motion(f"demo:limp-left?seed={seed_b}"))
        for levels in (1, 2, 3):
            params = PAPER.replace(levels=levels)
            before = session.synthesize(params.replace(alpha=0.0, level=1))
            prep = before.prepared
            limp = knee_flexion(prep.b_warped.positions, prep.joint_names)
            k0 = knee_flexion(before.motion.positions, prep.joint_names)
            for level in range(levels):
                after = session.synthesize(params.replace(alpha=1.0, level=level + 1))  # levels count from 1
                k1 = knee_flexion(after.motion.positions, prep.joint_names)
                out.setdefault((levels, level), []).append((
                    np.percentile(k0, 99), np.percentile(k1, 99), np.percentile(limp, 99),
                    np.sqrt(np.mean((k0 - limp) ** 2)), np.sqrt(np.mean((k1 - limp) ** 2))))
    return {key: np.array(rows) for key, rows in out.items()}


def test_alpha_zero_is_the_neutral_walk_and_the_limp_differs_in_its_left_knee(exchanges):
    rows = exchanges[(1, 0)]
    peak_before, limp_peak = rows[:, 0], rows[:, 2]
    # the starting point: the neutral walk's reconstruction bends its left knee far more than the limp
    assert np.all(peak_before - limp_peak > 10)


@pytest.mark.parametrize("levels", [1, 2, 3])
def test_exchanging_the_first_basic_motion_lowers_the_left_knee_peak_toward_the_limp(exchanges, levels):
    rows = exchanges[(levels, 0)]
    peak_before, peak_after, limp_peak, rms_before, rms_after = rows.T
    drop = peak_before - peak_after
    # the swing peak comes down toward the limp's on (nearly) every pair, and never past it. Since
    # empty components are re-seeded (core/repair.py) the drops are 0.08 0.58 3.18 4.90 3.65 degrees
    # at levels = 1 and -0.22 0.16 2.97 5.85 3.43 at levels = 3: the first pair's is now within noise
    assert np.sum(drop > 0.0) >= 4, drop
    assert np.all(peak_after > limp_peak)
    assert drop.mean() > 2.0, drop


@pytest.mark.parametrize("levels", [2, 3])
def test_the_first_basic_motion_carries_more_of_the_limp_than_the_deepest(exchanges, levels):
    drops = [float(np.mean(exchanges[(levels, lv)][:, 0] - exchanges[(levels, lv)][:, 1])) for lv in range(levels)]
    assert drops[0] == max(drops), drops
    assert drops[0] > drops[-1] + 1.0, drops
