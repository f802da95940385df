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

from collections.abc import Mapping, Sequence

import numpy as np
import numpy.typing as npt

from motionviewer.core.motion import bone_lengths

__all__ = ["rmse_mm", "bone_error_mm", "foot_skate_mm", "skating_mm", "SKATE_HEIGHT", "displacement_mm"]

#: the height scale ``H`` of :func:`skating_mm` (metres): full weight on the floor, none from 2 H up
SKATE_HEIGHT = 0.03


def rmse_mm(X: npt.ArrayLike, Y: npt.ArrayLike, std: float = 1.0) -> float:
    """RMSE between two (n_frames, 3N) arrays in normalised units times ``std`` metres, in mm."""
    d = np.asarray(X) - np.asarray(Y)
    return float(np.sqrt(np.mean(d * d)) * std * 1000.0)


def bone_error_mm(positions: npt.NDArray[np.float64], parents: Sequence[int], lengths: npt.ArrayLike) -> float:
    """Mean absolute bone-length error (mm) of ``positions`` (n_frames, n_joints, 3) against ``lengths`` (n_joints,)."""
    bl = bone_lengths(positions, parents)[:, 1:]
    return float(np.mean(np.abs(bl - np.asarray(lengths)[1:])) * 1000.0)


def _foot_index(joint_names, side):
    for n in (f"{side}_toe", f"{side}_ankle"):
        if n in joint_names:
            return joint_names.index(n)
    return None


def foot_skate_mm(positions: npt.ArrayLike, joint_names: Sequence[str], fps: float, height_tol: float = 0.025,
                  max_speed: float = 1.0) -> float:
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


def skating_mm(positions: npt.ArrayLike, joint_names: Sequence[str], fps: float,
               floor: Mapping[str, float] | None = None, height: float = SKATE_HEIGHT) -> float:
    """Foot skating with no contact threshold: horizontal speed weighted by nearness to the floor.

    Each foot joint (ankles and toes) moves ``v`` per frame horizontally, in mm per frame at
    30 fps (a clip at another rate is scaled to it); the frame's weight is
    ``w = clip(2 - 2^(h / H), 0, 1)`` with ``h`` the joint's height above the floor and
    ``H`` = :data:`SKATE_HEIGHT`: 1 on the floor, 0.59 at 1 cm, 0 from 3 cm up. The figure is the
    weighted mean ``sum(w v) / sum(w)`` over both feet's joints and every frame: how fast a foot
    slides while it is on or near the floor. No hard contact threshold means no contact detector
    to fool: a foot that hovers a centimetre while it slides still counts.

    Parameters
    ----------
    positions : ndarray, shape (n_frames, n_joints, 3)
        World positions, Y up, metres.
    joint_names : sequence of str
    fps : float
    floor : dict, optional
        ``{"ankle": h, "toe": h}`` (:func:`floor_heights`); the clip's own by default (a result is
        measured on A's floor, which it stands on).
    height : float
        ``H`` in metres.

    Returns
    -------
    float
        mm per frame at 30 fps; 0 where no foot joint ever nears the floor.
    """
    pos = np.asarray(positions, dtype=float)
    if pos.shape[0] < 2:
        return 0.0
    floor = floor_heights(pos, joint_names) if floor is None else floor
    num = den = 0.0
    for kind, js in _foot_joints(joint_names).items():
        if not js or kind not in floor:
            continue
        p = pos[:, js]
        v = np.linalg.norm(np.diff(p[:, :, [0, 2]], axis=0), axis=2) * (fps / 30.0)
        h = 0.5 * (p[1:, :, 1] + p[:-1, :, 1]) - floor[kind]
        w = np.clip(2.0 - np.exp2(np.maximum(h, 0.0) / height), 0.0, 1.0)
        num += float(np.sum(w * v))
        den += float(np.sum(w))
    return num / den * 1000.0 if den > 0 else 0.0


def displacement_mm(a: npt.ArrayLike, b: npt.ArrayLike) -> tuple[float, float]:
    """Mean and max per-joint distance (mm) between two (n_frames, n_joints, 3) arrays."""
    d = np.linalg.norm(np.asarray(a) - np.asarray(b), axis=-1)
    return float(d.mean() * 1000.0), float(d.max() * 1000.0)


def _foot_joints(joint_names):
    """Indices of the foot joints present, grouped by kind: {"ankle": [...], "toe": [...]}."""
    names = list(joint_names)
    return {kind: [names.index(f"{s}_{kind}") for s in ("l", "r") if f"{s}_{kind}" in names]
            for kind in ("ankle", "toe")}


def floor_heights(positions: npt.ArrayLike, joint_names: Sequence[str]) -> dict[str, float]:
    """The floor a clip stands on, per foot-joint kind: the lowest height of its ankles and of its toes (m).

    Parameters
    ----------
    positions : ndarray, shape (n_frames, n_joints, 3)
        World positions, Y up.

    Returns
    -------
    dict
        ``{"ankle": float, "toe": float}`` (a kind the skeleton lacks is left out).
    """
    pos = np.asarray(positions)
    return {kind: float(pos[:, js, 1].min()) for kind, js in _foot_joints(joint_names).items() if js}


def floor_penetration_mm(positions: npt.ArrayLike, joint_names: Sequence[str], floor: Mapping[str, float]) -> float:
    """How far the feet go below a floor (mm): the largest ``floor - height`` of any ankle or toe, 0 if none.

    Parameters
    ----------
    positions : ndarray, shape (n_frames, n_joints, 3)
    floor : dict
        :func:`floor_heights` of the reference clip (A): each kind of foot joint is held to A's
        own lowest height of that kind.
    """
    pos = np.asarray(positions)
    worst = 0.0
    for kind, js in _foot_joints(joint_names).items():
        if js and kind in floor:
            worst = max(worst, float(floor[kind] - pos[:, js, 1].min()))
    return worst * 1000.0


def jitter_mm(positions: npt.ArrayLike) -> float:
    """Mean absolute third difference of the positions (mm per frame cubed): high-frequency shake.

    Parameters
    ----------
    positions : ndarray, shape (n_frames, n_joints, 3)
    """
    pos = np.asarray(positions)
    if pos.shape[0] < 4:
        return 0.0
    return float(np.mean(np.abs(np.diff(pos, n=3, axis=0))) * 1000.0)


def swing_peaks(positions: npt.ArrayLike, joint_names: Sequence[str], side: str, fps: float = 30.0,
                min_height: float = 0.03) -> npt.NDArray[np.intp]:
    """Frames at which one foot is highest in each swing, shape (n_peaks,), int.

    A peak is a local maximum of the ankle's height that rises at least ``min_height`` metres
    above the foot's lowest height and is the highest within a third of a second either side.
    """
    from scipy.signal import find_peaks

    names = list(joint_names)
    h = np.asarray(positions)[:, names.index(f"{side}_ankle"), 1]
    peaks, _ = find_peaks(h, height=h.min() + min_height, distance=max(1, int(round(fps / 3))),
                          prominence=min_height)
    return peaks


def peak_offsets(reference: npt.ArrayLike, other: npt.ArrayLike) -> np.ndarray:
    """For each peak frame of ``reference``, the distance (frames) to the nearest peak of ``other``.

    Parameters
    ----------
    reference, other : ndarray of int
        Peak frames (:func:`swing_peaks`).

    Returns
    -------
    ndarray, shape (len(reference),)
        ``inf`` for every reference peak when ``other`` has none.
    """
    reference = np.asarray(reference)
    other = np.asarray(other)
    if len(other) == 0:
        return np.full(len(reference), np.inf)
    return np.min(np.abs(reference[:, None] - other[None, :]), axis=1).astype(float)


__all__ += ["floor_heights", "floor_penetration_mm", "jitter_mm", "swing_peaks", "peak_offsets"]


def pose_distance_mm(p: npt.NDArray[np.float64], q: npt.NDArray[np.float64]) -> float:
    """Mean joint distance (mm) of two (n_frames, n_joints, 3) motions, each clip's root ground
    position removed per frame: how far the poses differ, not where the walkers are (a walker whose
    stride grows toward B's walks further than A)."""
    p = np.asarray(p) - np.asarray(p)[:, :1] * np.array([1.0, 0.0, 1.0])
    q = np.asarray(q) - np.asarray(q)[:, :1] * np.array([1.0, 0.0, 1.0])
    return float(np.linalg.norm(p - q, axis=-1).mean() * 1000.0)


__all__ += ["pose_distance_mm"]
