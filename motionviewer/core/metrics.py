"""Measures of a result: reconstruction error and its SVD bound, sparsity, bone-length error,
foot skating, and what restoration changed.

Units and definitions:

* **RMSE** is over every coordinate of ``X`` (n_frames x 3N entries), in millimetres after
  denormalisation; the rank-K truncated-SVD error in the same unit is the bound no rank-K ``W C``
  can beat (METHOD.md quotes 3.5 mm for the Bandai normal walk at K = 10 in this unit).
* **Bone-length error**: mean over frames and bones of ``| length - reference length |`` (mm).
* **Foot skating**: for each foot (toe if present, else ankle), frames in contact are those whose
  height is within 2.5 cm of the foot's lowest height in the clip *and* whose horizontal speed is
  below 1 m/s; skating is the mean horizontal displacement per frame over those frames (mm per
  frame at the clip's rate).
"""

from __future__ import annotations

import numpy as np

from motionviewer.core.motion import bone_lengths

__all__ = ["rmse_mm", "bone_error_mm", "foot_skate_mm", "displacement_mm"]


def rmse_mm(X, Y, std=1.0) -> float:
    """RMSE between two (n_frames, 3N) arrays in normalised units times ``std`` metres, in mm."""
    d = np.asarray(X) - np.asarray(Y)
    return float(np.sqrt(np.mean(d * d)) * std * 1000.0)


def bone_error_mm(positions, parents, lengths) -> float:
    """Mean absolute bone-length error (mm) of ``positions`` (n_frames, n_joints, 3) against ``lengths`` (n_joints,)."""
    bl = bone_lengths(positions, parents)[:, 1:]
    return float(np.mean(np.abs(bl - np.asarray(lengths)[1:])) * 1000.0)


def _foot_index(joint_names, side):
    for n in (f"{side}_toe", f"{side}_ankle"):
        if n in joint_names:
            return joint_names.index(n)
    return None


def foot_skate_mm(positions, joint_names, fps, height_tol=0.025, max_speed=1.0) -> float:
    """Mean horizontal slide per frame (mm) of the feet while in contact with the ground.

    Parameters
    ----------
    positions : ndarray, shape (n_frames, n_joints, 3)
        World positions, Y up.
    joint_names : sequence of str
        Canonical names.
    fps : float

    Returns
    -------
    float
        0 where no foot is ever in contact.
    """
    pos = np.asarray(positions)
    if pos.shape[0] < 2:
        return 0.0
    slides = []
    for side in ("l", "r"):
        j = _foot_index(list(joint_names), side)
        if j is None:
            continue
        p = pos[:, j]
        step = np.linalg.norm(np.diff(p[:, [0, 2]], axis=0), axis=1)
        h = p[:, 1]
        contact = (h[1:] <= h.min() + height_tol) & (h[:-1] <= h.min() + height_tol) & (step * fps < max_speed)
        if contact.any():
            slides.append(step[contact])
    if not slides:
        return 0.0
    return float(np.mean(np.concatenate(slides)) * 1000.0)


def displacement_mm(a, b):
    """Mean and max per-joint distance (mm) between two (n_frames, n_joints, 3) arrays."""
    d = np.linalg.norm(np.asarray(a) - np.asarray(b), axis=-1)
    return float(d.mean() * 1000.0), float(d.max() * 1000.0)
