"""Foot contacts: detect them, and keep contact feet planted and on the floor with two-bone IK.

A foot is in contact on the frames where its lower point (toe, or ankle where there is no toe) is
within ``height_tol`` of the clip's floor for that joint *and* moves horizontally slower than
``max_speed``; blips shorter than ``min_frames`` are dropped and gaps as short are filled.

:func:`plant_feet` (the default, ``feet="lock"``) holds each foot still as much as it is near the
floor, one banded least-squares problem per foot, with no contact threshold; the contacts are
reported (``contact_frames``), not planted. :func:`keep_feet_above_floor` (``feet="floor"``) only
keeps ankles and toes at or above the floor (the reference clip's lowest height of each kind of
joint, see :func:`motionviewer.core.metrics.floor_heights`). The leg then swings about the hip to
the new ankle where it can (the knee keeps its flexion); otherwise analytic two-bone IK in the
plane of hip, target and current knee bends it, thigh and shank keeping their lengths. This is
position-based IK on the canonical joints (the gait generator's rotation-based IK works on its own
rig's local rotations, so it is not shared).
"""

from __future__ import annotations

import functools
import os
from collections.abc import Mapping, Sequence

import numpy as np
import numpy.typing as npt

from motionviewer.core.lite import binary_closing, binary_opening  # scipy.ndimage costs 0.1-0.25 s of start-up

__all__ = ["detect_contacts", "blend_contacts", "keep_feet_above_floor", "two_bone_ik", "SIDES", "plant_corrections", "plant_feet", "foot_slides", "blend_slides", "PLANT_HOLD", "PLANT_FADE",
           "PLANT_SMOOTH", "PLANT_MOST", "solve_pentadiagonal"]

SIDES = ("l", "r")


def _norm(v):
    """Euclidean norm over the last axis (np.linalg.norm's general path costs 10-20 us a call)."""
    return np.sqrt(np.einsum("...c,...c->...", v, v))


def _idx(names, n):
    return names.index(n) if n in names else None


def detect_contacts(positions: npt.ArrayLike, joint_names: Sequence[str], fps: float,
                    floor: Mapping[str, float] | None = None, height_tol: float = 0.04, max_speed: float = 0.6,
                    min_frames: int = 3) -> npt.NDArray[np.bool_]:
    """Ground contacts of both feet.

    Parameters
    ----------
    positions : ndarray, shape (n_frames, n_joints, 3)
        World positions, Y up, metres.
    joint_names : sequence of str
        Canonical names (``l_ankle``, ``l_toe``, ...).
    fps : float
    floor : dict, optional
        ``{"ankle": h, "toe": h}``; default the clip's own lowest heights.
    height_tol : float
        Metres above the floor that still count as touching it.
    max_speed : float
        Largest horizontal speed (m/s) of a planted foot.
    min_frames : int
        Shorter contacts are dropped, shorter gaps filled.

    Returns
    -------
    ndarray, shape (n_frames, 2), bool
        Column 0 the left foot, 1 the right.
    """
    from motionviewer.core.metrics import floor_heights

    pos = np.asarray(positions, dtype=float)
    names = list(joint_names)
    floor = floor if floor is not None else floor_heights(pos, names)
    F = pos.shape[0]
    out = np.zeros((F, 2), dtype=bool)
    for c, side in enumerate(SIDES):
        points = [(j, kind) for kind in ("toe", "ankle") if (j := _idx(names, f"{side}_{kind}")) is not None]
        if not points or F < 2:
            continue
        low = np.zeros(F, dtype=bool)
        slow = np.ones(F, dtype=bool)
        for j, kind in points:
            p = pos[:, j]
            low |= p[:, 1] <= floor.get(kind, p[:, 1].min()) + height_tol
            v = np.gradient(p[:, [0, 2]], axis=0) * fps
            slow &= np.linalg.norm(v, axis=1) <= max_speed
        c_ = low & slow
        if min_frames > 1 and F > 2 * min_frames:
            st = np.ones(min_frames, dtype=bool)
            c_ = binary_opening(binary_closing(c_, st, border_value=0), st, border_value=0) | (c_ & _edges(c_, min_frames))
        out[:, c] = c_
    return out


def _edges(c, n):
    """Frames within n of either end (morphology would eat contacts that touch the clip's ends)."""
    e = np.zeros_like(c)
    e[:n] = True
    e[-n:] = True
    return e


def blend_contacts(contacts_a: npt.NDArray[np.bool_], contacts_b: npt.NDArray[np.bool_], alpha: float) -> np.ndarray:
    """Contacts of a result at ``alpha``: a foot is planted where ``(1 - alpha) a + alpha b > 0.5``
    (A's contact decides a tie, at ``alpha = 0.5``).

    Parameters
    ----------
    contacts_a, contacts_b : ndarray, shape (n_frames, 2), bool
        A's contacts and B's in A's timing.

    Returns
    -------
    ndarray, shape (n_frames, 2), bool
    """
    a = np.asarray(contacts_a, bool)
    w = (1.0 - alpha) * a + alpha * np.asarray(contacts_b, float)
    return (w > 0.5 + 1e-9) | ((np.abs(w - 0.5) <= 1e-9) & a)


def keep_feet_above_floor(positions: npt.NDArray[np.float64], joint_names: Sequence[str],
                          lengths: npt.NDArray[np.float64], floor: Mapping[str, float]) -> npt.NDArray[np.float64]:
    """Keep ankles and toes at or above the floor, re-solving the legs (``feet="floor"``).

    Parameters
    ----------
    positions : ndarray, shape (n_frames, n_joints, 3)
        World positions with the right bone lengths (the result).
    joint_names : sequence of str
    lengths : ndarray, shape (n_joints,)
        Bone lengths (from each joint's parent).
    floor : dict
        ``{"ankle": h, "toe": h}`` (:func:`motionviewer.core.metrics.floor_heights` of A).

    Returns
    -------
    ndarray, shape (n_frames, n_joints, 3)
        A copy; only the knees, ankles and toes move, and only where a foot joint was under the floor.
    """
    pos = np.array(positions, dtype=float)
    for _, _, hip, knee, ankle, toe in _legs(joint_names):
        target = pos[:, ankle].copy()
        target[:, 1] = np.maximum(target[:, 1], floor.get("ankle", -np.inf))
        a_new = _place_leg(pos, hip, knee, ankle, target, lengths, floor)
        if toe is not None:
            t = pos[:, toe].copy()
            t[:, 1] = np.maximum(t[:, 1], floor.get("toe", -np.inf))
            pos[:, toe] = _place_toe(a_new, t, pos[:, toe] - positions[:, ankle], lengths[toe], floor.get("toe", -np.inf))
    return pos


def _legs(joint_names):
    """``(column, side, hip, knee, ankle, toe)`` of each leg that has a hip, knee and ankle (toe may be None)."""
    names = list(joint_names)
    for c, side in enumerate(SIDES):
        hip, knee, ankle, toe = (_idx(names, f"{side}_{k}") for k in ("hip", "knee", "ankle", "toe"))
        if hip is not None and knee is not None and ankle is not None:
            yield c, side, hip, knee, ankle, toe


def _place_leg(pos, hip, knee, ankle, target, lengths, floor):
    """Move knee and ankle (in ``pos``) so the ankle reaches ``target``; returns the new ankle (F, 3).

    The leg swings about the hip rather than bends: the ankle keeps its distance from the hip (so
    the knee keeps its flexion, which is style) unless that would put it under the floor. Frames
    whose ankle is already at its target are left as they are (most frames, with ``floor``).
    """
    moved = np.flatnonzero(np.linalg.norm(target - pos[:, ankle], axis=1) >= 1e-9)
    if len(moved):
        h, a, t = pos[moved, hip], pos[moved, ankle], target[moved]
        v = t - h
        reach = np.linalg.norm(a - h, axis=1)
        swung = h + v * (reach / np.maximum(np.linalg.norm(v, axis=1), 1e-9))[:, None]
        t = np.where((swung[:, 1] >= floor.get("ankle", -np.inf))[:, None], swung, t)
        pos[moved, knee], pos[moved, ankle] = two_bone_ik(h, pos[moved, knee], t, lengths[knee], lengths[ankle])
    return pos[:, ankle]


def _place_toe(ankle, target, old_offset, length, floor_toe):
    """The toe at ``length`` from the ankle toward its target, turned up about the ankle where it
    would be under the floor, shape (F, 3) (``length`` and ``floor_toe`` scalars or one per row)."""
    length = np.broadcast_to(np.asarray(length, dtype=float), (len(ankle),))
    floor_toe = np.broadcast_to(np.asarray(floor_toe, dtype=float), (len(ankle),))
    d = target - ankle
    bad = _norm(d) < 1e-6
    d[bad] = old_offset[bad]
    d *= (length / np.maximum(_norm(d), 1e-9))[:, None]
    low = ankle[:, 1] + d[:, 1] < floor_toe
    if low.any():
        dy = np.clip(floor_toe[low] - ankle[low, 1], -length[low], length[low])
        h = np.sqrt(np.maximum(length[low] ** 2 - dy ** 2, 0.0))
        hn = _norm(d[low][:, [0, 2]])
        scale = np.divide(h, hn, out=np.zeros_like(h), where=hn > 1e-9)
        d[low, 0] *= scale
        d[low, 2] *= scale
        d[low, 1] = dy
    return ankle + d


def two_bone_ik(hip: npt.NDArray[np.float64], knee: npt.NDArray[np.float64], target: npt.NDArray[np.float64],
                l1: float | npt.NDArray[np.float64],
                l2: float | npt.NDArray[np.float64]) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Knee position that puts the ankle at ``target`` with thigh ``l1`` and shank ``l2``.

    Parameters
    ----------
    hip, knee, target : ndarray, shape (n_frames, 3)
        Hip and current knee (its bend plane is kept), and the ankle target.
    l1, l2 : float or ndarray, shape (n_frames,)
        Thigh and shank lengths (one per frame where several legs are solved in one batch).

    Returns
    -------
    knee_new, ankle_new : ndarray, shape (n_frames, 3)
        ``ankle_new`` is the target, pulled in to the leg's reach where it is too far.
    """
    # in place where it can be: this runs on every frame of both legs at every alpha change
    e = target - hip
    d0 = _norm(e)
    e /= np.maximum(d0, 1e-9)[:, None]
    d = np.clip(d0, np.abs(l1 - l2) + 1e-6, (l1 + l2) * (1 - 1e-4))
    a = (l1 * l1 - l2 * l2 + d * d) / (2 * d)
    h = np.sqrt(np.maximum(l1 * l1 - a * a, 0.0))
    pole = knee - hip
    pole -= np.einsum("fc,fc->f", pole, e)[:, None] * e
    n = _norm(pole)
    # a straight leg has no bend plane: bend the knee forward (+Z of the hips' frame is unknown
    # here, so keep the previous frame's plane where there is one)
    straight = n <= 1e-6
    pole /= np.maximum(n, 1e-12)[:, None]
    if straight.any():
        pole[straight] = np.cross(e[straight], np.array([1.0, 0.0, 0.0]))
    pole *= h[:, None]
    knee_new = e * a[:, None]
    knee_new += pole
    knee_new += hip
    ankle_new = e * d[:, None]
    ankle_new += hip
    return knee_new, ankle_new


#: how strongly a foot on the floor is held still, against how smoothly its correction changes
#: (:func:`plant_corrections`): a frame on the floor costs ``PLANT_HOLD`` times more per metre of
#: slide than a metre of change of the correction
PLANT_HOLD = 1000.0
#: weight of the correction's curvature (second difference) against the slide and the fade
PLANT_SMOOTH = 1.0
#: a move of a foot joint (metres) too small to re-solve the leg for
PLANT_NEGLIGIBLE = 1e-5
#: the largest ground-plane move of a planted foot joint (metres)
PLANT_MOST = 0.05
#: frames over which a correction fades back to nothing in the air: ``sqrt(1 / data weight)``
PLANT_FADE = 5.0


def _floor_weight(h, height):
    return np.clip(2.0 - np.exp2(np.maximum(h, 0.0) / height), 0.0, 1.0)


def plant_corrections(paths: npt.NDArray[np.float64], heights: npt.NDArray[np.float64],
                      height: float = 0.03, target: npt.NDArray[np.float64] | None = None) -> npt.NDArray[np.float64]:
    """Ground-plane corrections that hold a foot still wherever it is near the floor (footskate clean-up).

    The correction ``y`` of one foot's ground-plane path ``r`` minimises
    ``sum_t y_t^2 / PLANT_FADE^2 + sum_t [PLANT_HOLD w_t |dr_t + dy_t|^2 + |d2y_t|^2]``: the
    corrected foot's slide ``dr + dy`` costs in proportion to ``w``, its nearness to the floor
    (``clip(2 - 2^(h / height), 0, 1)``, the weight of the skating measure
    :func:`motionviewer.core.metrics.skating_mm`, from the lower of the foot's joints), and the
    correction itself bends smoothly (its second difference) and fades out over some ``PLANT_FADE``
    frames of swing.
    This is the classic clean-up (Kovar, Schreiner and Gleicher 2002: hold each planted foot,
    solve the legs by IK, blend the correction over the neighbouring frames) with no hard contact
    threshold: there are no contacts to misdetect, a foot is held as much as it is down. One
    tridiagonal solve per foot, all its joints and both axes at once.

    Parameters
    ----------
    paths : ndarray, shape (n_frames, n_joints_of_foot, 2)
        The foot joints' ground-plane (x, z) paths, metres.
    heights : ndarray, shape (n_frames,)
        The foot's height above the floor (its lowest joint), metres.
    height : float
        ``H`` of the weight, metres.
    target : ndarray, shape (n_frames - 1, n_joints_of_foot, 2), optional
        The slide each step should have where the foot is down (default none: held still); the
        cost is then ``w_t |dr_t + dy_t - target_t|^2``. Where ``dr`` already is ``target`` the
        correction is zero.

    Returns
    -------
    ndarray, shape like ``paths``
        ``y``: add it to the paths.
    """

    r = np.asarray(paths, dtype=float)
    F = r.shape[0]
    if F < 4:
        return np.zeros_like(r)
    h = np.asarray(heights, dtype=float)
    hold = PLANT_HOLD * _floor_weight(0.5 * (h[1:] + h[:-1]), height)  # one weight per step, like the measure's
    # the normal equations (I / FADE^2 + D1' diag(hold) D1 + SMOOTH D2' D2) y = -D1' diag(hold) (D1 r - target):
    # D1 the first difference (the slide), D2 the second (the correction's curvature: a
    # first-difference penalty let the correction kink where the hold begins, which is jitter)
    c0, c1, c2 = _curvature(F, PLANT_SMOOTH, PLANT_FADE)
    d0 = c0.copy()
    d0[:-1] += hold
    d0[1:] += hold
    o1 = c1 - hold
    dr = np.diff(r.reshape(F, -1), axis=0)  # (F-1, J*2)
    if target is not None:
        dr = dr - np.asarray(target, dtype=float).reshape(F - 1, -1)
    v = hold[:, None] * dr
    b = np.zeros((F, v.shape[1]))
    b[:-1] += v
    b[1:] -= v
    return solve_pentadiagonal(d0, o1, c2, b).reshape(r.shape)


@functools.lru_cache(maxsize=8)
def _curvature(F, smooth, fade):
    """The diagonals of ``I / fade^2 + smooth D2' D2`` for ``F`` frames (the same for every alpha)."""
    d0 = 1.0 / fade ** 2 + smooth * np.convolve(np.ones(F - 2), [1.0, 4.0, 1.0])  # 1, 5, 6, ..., 6, 5, 1
    o1 = smooth * np.convolve(np.ones(F - 2), [-2.0, -2.0])  # -2, -4, ..., -4, -2
    o2 = np.full(F - 2, smooth)
    for a in (d0, o1, o2):
        a.setflags(write=False)
    return d0, o1, o2



def solve_pentadiagonal(d0: npt.NDArray[np.float64], o1: npt.NDArray[np.float64], o2: npt.NDArray[np.float64],
                        b: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """Solve ``A x = b`` for a symmetric positive-definite pentadiagonal ``A`` (LDL^T, no pivoting).

    Parameters
    ----------
    d0 : ndarray, shape (n,)
        The diagonal.
    o1 : ndarray, shape (n - 1,)
        The first off-diagonal (``A[i, i + 1]``).
    o2 : ndarray, shape (n - 2,)
        The second (``A[i, i + 2]``).
    b : ndarray, shape (n, r)

    Returns
    -------
    ndarray, shape (n, r)

    Notes
    -----
    The compiled kernel (``core/_plant.c``) where it was built; else the same factorisation one
    frame at a time in Python (a few ms for a few hundred frames, the same result).
    """
    n = len(d0)
    x = np.array(b, dtype=np.float64, order="C")
    if x.ndim == 1:
        x = x[:, None]
    D, l1, l2 = np.empty(n), np.empty(max(n - 1, 1)), np.empty(max(n - 2, 1))
    d0c, o1c, o2c = (np.ascontiguousarray(a, dtype=np.float64) for a in (d0, o1, o2))
    kernel = _plant_kernel()
    if kernel is not None:
        kernel.penta(d0c, o1c if n > 1 else np.zeros(1), o2c if n > 2 else np.zeros(1), x, D, l1, l2, n, x.shape[1])
        return x.reshape(np.shape(b))
    return _penta_python(d0c, o1c, o2c, x, D, l1, l2).reshape(np.shape(b))


def _plant_kernel():
    try:
        from motionviewer.core import _plant
    except ImportError:
        return None
    return _plant


def _penta_python(d0c, o1c, o2c, x, D, l1, l2):
    """The kernel's factorisation and solve, one frame at a time (the path without a compiler)."""
    n = len(d0c)
    for j in range(n):
        dj = d0c[j] - (l1[j - 1] ** 2 * D[j - 1] if j >= 1 else 0.0) - (l2[j - 2] ** 2 * D[j - 2] if j >= 2 else 0.0)
        D[j] = dj
        if j + 1 < n:
            l1[j] = (o1c[j] - (l2[j - 1] * l1[j - 1] * D[j - 1] if j >= 1 else 0.0)) / dj
        if j + 2 < n:
            l2[j] = o2c[j] / dj
    for i in range(1, n):
        x[i] -= l1[i - 1] * x[i - 1] + (l2[i - 2] * x[i - 2] if i >= 2 else 0.0)
    x /= D[:, None]
    for i in range(n - 2, -1, -1):
        x[i] -= l1[i] * x[i + 1] + (l2[i] * x[i + 2] if i + 2 < n else 0.0)
    return x


def plant_feet(positions: npt.NDArray[np.float64], joint_names: Sequence[str], lengths: npt.NDArray[np.float64],
               floor: Mapping[str, float], slides: Mapping[str, npt.NDArray[np.float64]] | None = None,
               height: float = 0.03) -> npt.NDArray[np.float64]:
    """Hold feet still where they are down, keep them out of the floor, re-solve the legs by IK.

    Parameters
    ----------
    positions : ndarray, shape (n_frames, n_joints, 3)
        World positions with the right bone lengths (the result).
    joint_names : sequence of str
    lengths : ndarray, shape (n_joints,)
    floor : dict
        ``{"ankle": h, "toe": h}`` (:func:`motionviewer.core.metrics.floor_heights` of A).
    slides : dict, optional
        Per side (``"l"``, ``"r"``), how far (n_frames - 1, n_foot_joints), in metres, each step of
        that foot's ankle (and toe) may slide where the foot is down (:func:`blend_slides`): a
        step that slides more is slowed to it in its own direction, one that slides less is left
        as it is; default: held still.
    height : float
        ``H`` of the floor weight, metres.

    Returns
    -------
    ndarray, shape (n_frames, n_joints, 3)
        A copy; only the knees, ankles and toes move.
    """
    pos = np.array(positions, dtype=float, order="C")
    legs = []
    kernel = None if os.environ.get("MOTIONVIEWER_NO_PLANT_KERNEL") else _plant_kernel()
    for _, side, hip, knee, ankle, toe in _legs(joint_names):
        js = [ankle] + ([toe] if toe is not None else [])
        kinds = ["ankle"] + (["toe"] if toe is not None else [])
        above = np.min([pos[:, j, 1] - floor.get(k, pos[:, j, 1].min()) for j, k in zip(js, kinds)], axis=0)
        targets = pos[:, js]  # a copy (fancy indexing)
        xz = targets[..., [0, 2]]
        target = None if slides is None else slides.get(side)
        if target is not None:
            # the target is a speed limit, not a motion to add: a step that slides more than A's
            # and B's own is slowed to it in its own direction (B's slide turned into A's frame
            # has another direction, and followed it pushed the stance feet sideways: the step
            # width of CMU 142_08 vs 142_09 went to -1.9 of its gap), one that slides less is left
            dr = np.diff(xz, axis=0)
            n = _norm(dr)[..., None]
            target = dr * np.minimum(1.0, np.asarray(target)[..., None] / np.maximum(n, 1e-12))
        y = plant_corrections(xz, above, height, target)
        # a foot is moved at most PLANT_MOST: a result whose foot never leaves the floor (CMU 142_09
        # held standing by the old pose DTW, its left foot always down) was otherwise dragged 20 cm
        n = _norm(y)[..., None]
        targets[..., [0, 2]] += y * np.minimum(1.0, PLANT_MOST / np.maximum(n, 1e-12))
        for i, k in enumerate(kinds):
            targets[:, i, 1] = np.maximum(targets[:, i, 1], floor.get(k, -np.inf))
        if kernel is not None:  # the same frame by frame in C (core/_plant.c): 4-5x faster
            kernel.legs(pos, pos.shape[0], pos.shape[1], hip, knee, ankle, -1 if toe is None else toe,
                        np.ascontiguousarray(targets[:, 0]),
                        np.ascontiguousarray(targets[:, 1]) if toe is not None else np.zeros(3),
                        float(lengths[knee]), float(lengths[ankle]), float(lengths[toe]) if toe is not None else 0.0,
                        float(floor.get("ankle", -np.inf)), float(floor.get("toe", -np.inf)), PLANT_NEGLIGIBLE)
            continue
        # the leg swings about the hip toward the target, keeping the hip-to-ankle distance (so the
        # knee keeps its flexion, which is style); only where that would put the ankle under the
        # floor is the ankle raised to it and the knee bent. The raise is continuous (zero where
        # the swung ankle is just on the floor): switching between the swung and the unswung
        # target (keep_feet_above_floor's _place_leg) made the knees jump, 5-8x A's jitter there
        h_, a_ = pos[:, hip], pos[:, ankle]
        v = targets[:, 0] - h_
        reach = _norm(a_ - h_)
        swung = h_ + v * (reach / np.maximum(_norm(v), 1e-9))[:, None]
        swung[:, 1] = np.maximum(swung[:, 1], floor.get("ankle", -np.inf))
        # frames moved by less than a hundredth of a millimetre are left as they are
        moved = np.flatnonzero(_norm(swung - a_) >= PLANT_NEGLIGIBLE)
        legs.append((hip, knee, ankle, toe, moved, swung[moved], targets[:, 1] if toe is not None else None))
    _solve_legs(pos, positions, legs, lengths, floor)
    return pos


def _solve_legs(pos, positions, legs, lengths, floor):
    """Both legs' IK, then both toes, each in one batch of frames (in ``pos``).

    ``legs``: ``(hip, knee, ankle, toe, moved frames, ankle targets of those, toe targets (F, 3) or None)``
    per leg. One call for both legs halves the small-array overhead that was most of an alpha change.
    """
    if not legs:
        return
    rows = [(knee, ankle, moved) for _, knee, ankle, _, moved, _, _ in legs]
    hip = np.concatenate([pos[m, h] for h, _, _, _, m, _, _ in legs])
    if len(hip):
        k_new, a_new = two_bone_ik(hip, np.concatenate([pos[m, k] for _, k, _, _, m, _, _ in legs]),
                                   np.concatenate([sw for *_, sw, _ in legs]),
                                   np.concatenate([np.full(len(m), lengths[k]) for _, k, _, _, m, _, _ in legs]),
                                   np.concatenate([np.full(len(m), lengths[a]) for _, _, a, _, m, _, _ in legs]))
        at = 0
        for knee, ankle, moved in rows:
            pos[moved, knee], pos[moved, ankle] = k_new[at:at + len(moved)], a_new[at:at + len(moved)]
            at += len(moved)
    toes = [(ankle, toe, tt) for _, _, ankle, toe, _, _, tt in legs if toe is not None]
    picks = [np.flatnonzero((_norm(tt - pos[:, toe]) >= PLANT_NEGLIGIBLE)
                            | (_norm(pos[:, ankle] - positions[:, ankle]) >= PLANT_NEGLIGIBLE)) for ankle, toe, tt in toes]
    if sum(len(t) for t in picks):
        new = _place_toe(np.concatenate([pos[t, a] for (a, _, _), t in zip(toes, picks)]),
                         np.concatenate([tt[t] for (_, _, tt), t in zip(toes, picks)]),
                         np.concatenate([pos[t, toe] - positions[t, a] for (a, toe, _), t in zip(toes, picks)]),
                         np.concatenate([np.full(len(t), lengths[toe]) for (_, toe, _), t in zip(toes, picks)]),
                         floor.get("toe", -np.inf))
        at = 0
        for (_, toe, _), t in zip(toes, picks):
            pos[t, toe] = new[at:at + len(t)]
            at += len(t)


def _turn(v, cos, sin):
    """Rotate ground-plane vectors (F, J, 2) ``(x, z)`` about +Y per frame (as ``preprocess._rotate_yaw``)."""
    c, s_ = cos[:, None], sin[:, None]
    return np.stack([c * v[..., 0] + s_ * v[..., 1], c * v[..., 1] - s_ * v[..., 0]], axis=-1)


def foot_slides(positions: npt.NDArray[np.float64], joint_names: Sequence[str], heading: npt.NDArray[np.float64],
                floor: Mapping[str, float], height: float = 0.03) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """How a clip's own feet slide, per step, in the walker's frame, and how much they are down.

    Parameters
    ----------
    positions : ndarray, shape (n_frames, n_joints, 3)
        World positions (a clip's own world: its feet slide only as much as the capture did).
    joint_names : sequence of str
    heading : ndarray, shape (n_frames,)
        The walker's heading per frame (radians; :class:`~motionviewer.core.preprocess.RootTrajectory`).
    floor : dict
        The clip's own floor (:func:`motionviewer.core.metrics.floor_heights`).
    height : float

    Returns
    -------
    dict
        ``{side: (slides (n_frames - 1, n_foot_joints, 2) in the walker's frame, weights (n_frames - 1,))}``:
        the foot joints' ground-plane steps and the foot's nearness-to-the-floor weight per step.
    """
    pos = np.asarray(positions, dtype=float)
    names = list(joint_names)
    cos, sin = np.cos(heading[:-1]), np.sin(heading[:-1])
    out = {}
    for side in SIDES:
        js = [(j, k) for k in ("ankle", "toe") if (j := _idx(names, f"{side}_{k}")) is not None]
        if not js:
            continue
        p = pos[:, [j for j, _ in js]]
        above = np.min([p[:, i, 1] - floor.get(k, p[:, i, 1].min()) for i, (_, k) in enumerate(js)], axis=0)
        w = _floor_weight(0.5 * (above[1:] + above[:-1]), height)
        out[side] = (_turn(np.diff(p[..., [0, 2]], axis=0), cos, -sin), w)
    return out


def blend_slides(slides_a: Mapping[str, tuple[np.ndarray, np.ndarray]], slides_b: Mapping[str, tuple[np.ndarray, np.ndarray]],
                 alpha: float, eps: float = 1e-3) -> dict[str, np.ndarray]:
    """How far a result's planted feet may slide a step: A's and B's own, each as much as its foot is down.

    Per step, ``((1 - alpha) w_A s_A + alpha w_B s_B) / ((1 - alpha) w_A + alpha w_B)`` (``w`` the
    nearness-to-the-floor weights plus ``eps``, so a step where neither foot is down takes the plain
    blend): where A's foot stands and B's swings (two walks' stances never quite coincide), the
    result's foot follows A's, which barely moves, rather than half of B's swing. At ``alpha = 0``
    it is A's own slide, so the clean-up leaves A as it is; at 1, B's own (B's feet slide as its
    capture did, no more).

    Parameters
    ----------
    slides_a, slides_b : dict
        :func:`foot_slides` of A and of B in A's timing, per side.
    alpha : float

    Returns
    -------
    dict
        ``{side: (n_frames - 1, n_foot_joints)}`` the length of the blended slide of each step
        (metres), for :func:`plant_feet`: a speed limit, so the walker's frame it was blended in
        does not matter.
    """
    out = {}
    for side, (sa, wa) in slides_a.items():
        if side not in slides_b:
            continue
        sb, wb = slides_b[side]
        ca = (1.0 - alpha) * (wa + eps)
        cb = alpha * (wb + eps)
        g = (ca[:, None, None] * sa + cb[:, None, None] * sb) / (ca + cb)[:, None, None]
        out[side] = _norm(g)
    return out
