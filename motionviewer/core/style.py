"""Gait style as numbers: heading-free features from joint positions, and the share of the A->B gap.

Every feature is computed on root-relative motion (the root's ground-plane translation and its
heading removed, :func:`motionviewer.core.preprocess.split_root`), so it does not depend on where
or in which direction the walker goes: +Y is up, +Z forward, +X the walker's left. They are
statistics over the whole clip (means or robust ranges), so they do not depend on timing either,
and a clip can be compared with another of a different length.

=================  ======  ============================================================================
feature            unit    definition
=================  ======  ============================================================================
trunk_lean         deg     mean forward tilt of the hips->neck line from vertical (positive forward)
head_pitch         deg     mean forward tilt of the neck->head line from vertical (positive: head down)
knee_range_l/_r    deg     range (5th to 95th percentile) of knee flexion, 0 = straight leg
knee_asymmetry     deg     knee_range_l - knee_range_r (a limp makes it large)
arm_swing          m       fore-aft range (5th-95th percentile) of the wrists, mean of both sides
step_width         m       mean sideways distance between the ankles
pelvis_bob         m       range (5th-95th percentile) of the hips' height after removing its slow
                           drift (a 1 s Gaussian): the vertical bob of each step
elbow_flexion      deg     mean elbow flexion, both sides, 0 = straight arm
=================  ======  ============================================================================

The *share of the gap* for a feature is ``(f(out) - f(A)) / (f(B) - f(A))``: 0 at A's value, 1 at
B's. The pipeline measures B in A's timing (DTW-warped), the motion ``alpha = 1`` aims at: its
means are then taken over A's frames like the result's (B's own frames would weigh the phases
where B is slow more). It is only defined where A and B clearly differ: by at least :data:`MIN_GAP` (3 degrees,
1.5 cm, 5 mm of bob); elsewhere it is ``None``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from motionviewer.core.errors import MotionViewerError
from motionviewer.core.lite import gaussian_filter1d  # scipy.ndimage costs 0.1-0.25 s of start-up
from motionviewer.core.preprocess import split_root

__all__ = ["FEATURES", "UNITS", "MIN_GAP", "gait_features", "gap_share", "style_block", "FeatureInfo"]


@dataclass(frozen=True)
class FeatureInfo:
    """What a feature is: its unit, the smallest A-B difference that counts, and a sentence."""

    unit: str
    min_gap: float
    help: str


FEATURES = {
    "trunk_lean": FeatureInfo("deg", 3.0, "forward tilt of the trunk (hips to neck) from vertical"),
    "head_pitch": FeatureInfo("deg", 3.0, "forward tilt of the head (neck to head) from vertical"),
    "knee_range_l": FeatureInfo("deg", 3.0, "range of left-knee flexion over the clip"),
    "knee_range_r": FeatureInfo("deg", 3.0, "range of right-knee flexion over the clip"),
    "knee_asymmetry": FeatureInfo("deg", 3.0, "left minus right knee-flexion range (a limp)"),
    "arm_swing": FeatureInfo("m", 0.015, "fore-aft range of the wrists"),
    "step_width": FeatureInfo("m", 0.015, "sideways distance between the ankles"),
    "pelvis_bob": FeatureInfo("m", 0.005, "vertical bob of the pelvis within each step"),
    "elbow_flexion": FeatureInfo("deg", 3.0, "mean bend of the elbows"),
}
UNITS = {k: v.unit for k, v in FEATURES.items()}
MIN_GAP = {k: v.min_gap for k, v in FEATURES.items()}

_NEEDED = ("hips", "neck", "head", "l_shoulder", "l_elbow", "l_wrist", "r_shoulder", "r_elbow", "r_wrist",
           "l_hip", "l_knee", "l_ankle", "r_hip", "r_knee", "r_ankle")


def _angle_deg(u, v):
    """Angle between row vectors u and v (F, 3), degrees."""
    c = np.einsum("fc,fc->f", u, v) / np.maximum(np.linalg.norm(u, axis=1) * np.linalg.norm(v, axis=1), 1e-12)
    return np.degrees(np.arccos(np.clip(c, -1.0, 1.0)))


def _flexion_deg(p, a, b, c):
    """Flexion at joint b of the chain a-b-c, 0 when straight, shape (F,)."""
    return 180.0 - _angle_deg(p[:, a] - p[:, b], p[:, c] - p[:, b])


def _tilt_deg(v):
    """Forward tilt of vectors v (F, 3) from +Y in the sagittal (Y-Z) plane, degrees."""
    return np.degrees(np.arctan2(v[:, 2], v[:, 1]))


def _range(x):
    lo, hi = np.percentile(x, [5.0, 95.0])
    return float(hi - lo)


def gait_features(local: npt.NDArray[np.float64], joint_names: Sequence[str], fps: float = 30.0) -> dict[str, float]:
    """Gait features of one clip (see the module docstring).

    Parameters
    ----------
    local : ndarray, shape (n_frames, n_joints, 3)
        Root-relative positions (Y up, facing +Z), metres; see :func:`features_of_positions` for
        world positions.
    joint_names : sequence of str
        Canonical names; the clip needs at least the hips, neck, head, both arms to the wrists and
        both legs to the ankles.
    fps : float
        Frame rate (for the pelvis drift filter).

    Returns
    -------
    dict
        Feature name -> float, in the units of :data:`UNITS`.
    """
    names = list(joint_names)
    missing = [n for n in _NEEDED if n not in names]
    if missing:
        raise MotionViewerError(f"gait features need the joints {', '.join(missing)}")
    p = np.asarray(local, dtype=float)
    if p.ndim != 3 or p.shape[0] < 2:
        raise MotionViewerError("gait features need at least 2 frames of (n_frames, n_joints, 3) positions")
    j = {n: names.index(n) for n in _NEEDED}
    knee_l = _flexion_deg(p, j["l_hip"], j["l_knee"], j["l_ankle"])
    knee_r = _flexion_deg(p, j["r_hip"], j["r_knee"], j["r_ankle"])
    elbows = np.concatenate([_flexion_deg(p, j["l_shoulder"], j["l_elbow"], j["l_wrist"]),
                             _flexion_deg(p, j["r_shoulder"], j["r_elbow"], j["r_wrist"])])
    hips_y = p[:, j["hips"], 1]
    bob = hips_y - gaussian_filter1d(hips_y, max(1.0, fps * 0.5), mode="nearest")
    wrist_z = [p[:, j[w], 2] - p[:, j["hips"], 2] for w in ("l_wrist", "r_wrist")]
    out = {
        "trunk_lean": float(np.mean(_tilt_deg(p[:, j["neck"]] - p[:, j["hips"]]))),
        "head_pitch": float(np.mean(_tilt_deg(p[:, j["head"]] - p[:, j["neck"]]))),
        "knee_range_l": _range(knee_l),
        "knee_range_r": _range(knee_r),
        "arm_swing": 0.5 * (_range(wrist_z[0]) + _range(wrist_z[1])),
        "step_width": float(np.mean(np.abs(p[:, j["l_ankle"], 0] - p[:, j["r_ankle"], 0]))),
        "pelvis_bob": _range(bob),
        "elbow_flexion": float(np.mean(elbows)),
    }
    out["knee_asymmetry"] = out["knee_range_l"] - out["knee_range_r"]
    return {k: out[k] for k in FEATURES}


def features_of_positions(positions: npt.NDArray[np.float64], joint_names: Sequence[str],
                          fps: float = 30.0) -> dict[str, float]:
    """:func:`gait_features` of world positions (n_frames, n_joints, 3): the root is split off first."""
    from motionviewer.core.motion import Motion
    from motionviewer.core.skeleton import CANONICAL_JOINTS, CANONICAL_PARENTS

    names = tuple(joint_names)
    parents = tuple(-1 if CANONICAL_PARENTS[CANONICAL_JOINTS.index(n)] < 0
                    else names.index(CANONICAL_JOINTS[CANONICAL_PARENTS[CANONICAL_JOINTS.index(n)]])
                    for n in names)
    local, _ = split_root(Motion(np.asarray(positions, dtype=float), fps, names, parents))
    return gait_features(local, names, fps)


def gap_share(f_a: dict, f_b: dict, f_out: dict) -> dict:
    """Share of the A->B gap each feature of the result covers.

    Parameters
    ----------
    f_a, f_b, f_out : dict
        Features (:func:`gait_features`) of A, B and the result.

    Returns
    -------
    dict
        Feature -> ``(f_out - f_a) / (f_b - f_a)``, or ``None`` where A and B differ by less than
        :data:`MIN_GAP` (the share would be noise).
    """
    out = {}
    for k, info in FEATURES.items():
        gap = f_b[k] - f_a[k]
        out[k] = None if abs(gap) < info.min_gap else float((f_out[k] - f_a[k]) / gap)
    return out


def style_block(f_a: dict, f_b: dict, f_out: dict) -> dict:
    """The JSON ``style`` block: features of A, B and the result, the gap share, and the units."""
    r = lambda d: {k: round(float(v), 5) for k, v in d.items()}  # noqa: E731 - a local formatter
    share = gap_share(f_a, f_b, f_out)
    return {"a": r(f_a), "b": r(f_b), "result": r(f_out),
            "gap_share": {k: (None if v is None else round(v, 4)) for k, v in share.items()},
            "units": dict(UNITS)}
