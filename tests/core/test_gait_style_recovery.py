"""What the method recovers from walks whose style difference is known.

``demo:limp-left`` differs from ``demo:neutral`` by construction in its left knee (a stiff,
guarded knee: 43-47 degrees of flexion range against 63-65). So exchanging the basic motion that
carries the style (paper eq. 7) into the neutral walk should move the synthesised left-knee curve
toward the limp's, compared with the ``alpha = 0`` result (the neutral walk's own reconstruction).

Measured at the paper's settings (k = 10, f = 0.1) on five seed pairs (neutral seed, limp seed),
99th-percentile left-knee flexion (the swing peak) and RMS distance of the left-knee curve to the
limp's (DTW-warped into the neutral's timing):

=========================  ==============  ==================  ============================
exchange                   peak (deg)      RMS to limp (deg)   per pair: peak drop, RMS gain
=========================  ==============  ==================  ============================
m = 1, level 0             60.4 -> 53.2    11.5 -> 10.2        7.0 9.6 8.0 2.5 8.6;
                           (limp 45.4)                         2.6 3.3 1.9 -4.2 3.0
m = 2, level 0 / 1         drop 7.5 / 2.7  gain 1.7 / 0.5
m = 3, level 0 / 1 / 2     drop 6.6 / 2.9 / 0.6   gain 1.5 / 0.5 / 0.1
=========================  ==============  ==================  ============================

So the first basic motion carries the limp, and deeper levels less and less. Not everything moves
the right way: on the pair (5, 6) the left-knee curve ends *farther* from the limp's (RMS +4.2
degrees: the knee is held 4 degrees more bent throughout while its peak drops only 2.5), and the
exchange is not side-selective: the right knee's peak drops too (by 1-6 degrees), away from the
limp's sound right knee (65-68 degrees). These tests assert what holds on every pair or on
average, as stated in each.
"""

from __future__ import annotations

import numpy as np
import pytest

from motionviewer.core.gait import demo_motion
from motionviewer.core.pipeline import Params, Session

PAIRS = ((0, 0), (1, 2), (3, 4), (5, 6), (7, 8))
PAPER = Params(k=10, f=0.1, mode="exchange")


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
            before = session.synthesize(params.replace(alpha=0.0, level=0))
            prep = before.prepared
            limp = knee_flexion(prep.b_warped.positions, prep.joint_names)
            k0 = knee_flexion(before.motion.positions, prep.joint_names)
            for level in range(levels):
                after = session.synthesize(params.replace(alpha=1.0, level=level))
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
def test_exchanging_the_first_basic_motion_moves_the_left_knee_toward_the_limp(exchanges, levels):
    rows = exchanges[(levels, 0)]
    peak_before, peak_after, limp_peak, rms_before, rms_after = rows.T
    drop = peak_before - peak_after
    # on every pair the swing peak comes down toward the limp's, and never past it
    assert np.all(drop > 1.5), drop
    assert np.all(peak_after > limp_peak)
    # on average by more than a quarter of the gap (measured 6.6-7.5 degrees of 15-18)
    assert drop.mean() > 0.25 * (peak_before - limp_peak).mean()
    # the whole curve comes closer on average (not on every pair: see the module docstring)
    assert rms_after.mean() < rms_before.mean() - 0.5
    assert np.sum(rms_after < rms_before) >= 4


@pytest.mark.parametrize("levels", [2, 3])
def test_the_first_basic_motion_carries_the_limp_more_than_the_deeper_ones(exchanges, levels):
    drops = [float(np.mean(exchanges[(levels, lv)][:, 0] - exchanges[(levels, lv)][:, 1])) for lv in range(levels)]
    gains = [float(np.mean(exchanges[(levels, lv)][:, 3] - exchanges[(levels, lv)][:, 4])) for lv in range(levels)]
    assert drops == sorted(drops, reverse=True), drops
    assert drops[0] > 2 * drops[1]
    assert gains[0] == max(gains)
