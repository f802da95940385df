"""Foot contacts: detect them, and keep contact feet planted and on the floor with two-bone IK.

A foot is in contact on the frames where its lower point (toe, or ankle where there is no toe) is
within ``height_tol`` of the clip's floor for that joint *and* moves horizontally slower than
``max_speed``; blips shorter than ``min_frames`` are dropped and gaps as short are filled.

Locking (:func:`lock_feet`) works on world positions. For each contact interval the ankle and
the toe are held at their mean ground-plane position over the interval; a lock weight eases in
and out over ``ease`` frames (a smoothstep) so the foot does not pop. Every frame, ankles and toes
are kept at or above the floor (the reference clip's lowest height of each kind of joint, see
:func:`motionviewer.core.metrics.floor_heights`). The knee is then placed by analytic two-bone IK
in the plane of hip, target and the current knee, so the thigh and shank keep their lengths.
This is position-based IK on the canonical joints (the gait generator's rotation-based IK works on
its own rig's local rotations, so it is not shared).
"""

from __future__ import annotations

import numpy as np

from motionviewer.core.lite import binary_closing, binary_opening  # scipy.ndimage costs 0.1-0.25 s of start-up

__all__ = ["detect_contacts", "blend_contacts", "contact_correction", "lock_feet", "two_bone_ik", "SIDES"]

SIDES = ("l", "r")


def _idx(names, n):
    return names.index(n) if n in names else None


def detect_contacts(positions, joint_names, fps, floor=None, height_tol=0.04, max_speed=0.6, min_frames=3):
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


def blend_contacts(contacts_a, contacts_b, alpha) -> np.ndarray:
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


def _smoothstep(t):
    t = np.clip(t, 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def _intervals(c):
    """(start, stop) of each run of True in a bool vector (stop exclusive)."""
    x = np.diff(np.concatenate([[0], c.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(x == 1), np.flatnonzero(x == -1)))


def contact_correction(res, ref, ref_contact, contact, ease=4, hover=0.01, max_shift=0.06):
    """How far one foot joint must move to be planted, per frame, shape (n_frames, 3).

    Inside each contact interval the joint is held at one ground-plane point plus the small drift
    the reference clip's own foot has there (so where the result already is the reference, nothing
    moves); its height follows the reference's. The correction at an interval's first and last
    frames fades out over ``ease`` frames either side (a smoothstep), where the nearer interval wins.

    Parameters
    ----------
    res : ndarray, shape (n_frames, 3)
        The joint in the result.
    ref : ndarray, shape (n_frames, 3)
        The joint as it should move while planted (A's where A is planted, B's elsewhere), with
        its height already relative to A's floor.
    ref_contact : ndarray, shape (n_frames,), bool
        Frames where ``ref``'s ground-plane drift is followed (A's own contacts).
    contact : ndarray, shape (n_frames,), bool
        Frames to plant.
    hover : float
        Metres above the planted height a planted foot may stay.
    max_shift : float
        Largest correction (metres) of one contact; a contact that needs more is scaled down.
    """
    F = len(res)
    corr = np.zeros((F, 3))
    weight = np.zeros(F)
    for s, e in _intervals(contact):
        rc = ref_contact[s:e]
        drift = np.zeros((e - s, 2))
        if rc.any():
            drift[rc] = ref[s:e][rc][:, [0, 2]] - ref[s:e][rc][:, [0, 2]].mean(axis=0)
        anchor = (res[s:e, [0, 2]] - drift).mean(axis=0)
        c = np.empty((e - s, 3))
        c[:, [0, 2]] = anchor + drift - res[s:e][:, [0, 2]]
        # height: only pulled down where the foot hovers above the planted height (never pushed up
        # here: the floor clamp does that), so the knee's bend in stance stays the result's own
        c[:, 1] = np.minimum(0.0, ref[s:e, 1] + hover - res[s:e, 1])
        # a foot that would have to be dragged far is not standing there (a contact carried over
        # from the other clip, or the clip's first frames): plant it only as far as max_shift
        shift = np.linalg.norm(c[:, [0, 2]], axis=1).max()
        if shift > max_shift:
            c *= max_shift / shift
        corr[s:e] = c
        weight[s:e] = 1.0
        for k in range(1, ease + 1):
            w = _smoothstep(1.0 - k / (ease + 1.0))
            for f, edge in ((s - k, 0), (e - 1 + k, -1)):
                if 0 <= f < F and w > weight[f]:
                    corr[f], weight[f] = w * c[edge], w
    return corr


def lock_feet(positions, joint_names, parents, lengths, contacts, floor, reference, reference_contacts,
              alternative=None, ease=4):
    """Plant contact feet, keep feet above the floor, re-solve the knees.

    Parameters
    ----------
    positions : ndarray, shape (n_frames, n_joints, 3)
        World positions with the right bone lengths (the result).
    joint_names : sequence of str
    parents : sequence of int
    lengths : ndarray, shape (n_joints,)
        Bone lengths (from each joint's parent).
    contacts : ndarray, shape (n_frames, 2), bool
        Left and right contacts to plant (:func:`blend_contacts`).
    floor : dict
        ``{"ankle": h, "toe": h}`` (:func:`motionviewer.core.metrics.floor_heights` of A).
    reference : ndarray, shape (n_frames, n_joints, 3)
        Clip A (world): where A's own foot is planted the result's follows its small drift and its
        height, so at ``alpha = 0`` the result is A exactly.
    reference_contacts : ndarray, shape (n_frames, 2), bool
        A's contacts.
    alternative : ndarray, shape (n_frames, n_joints, 3), optional
        B in A's timing: gives the planted height where A's foot is not planted (relative to the floor).
    ease : int
        Frames over which a lock eases in and out.

    Returns
    -------
    ndarray, shape (n_frames, n_joints, 3)
        A copy; only the knees, ankles and toes move.
    """
    pos = np.array(positions, dtype=float)
    names = list(joint_names)
    for c, side in enumerate(SIDES):
        hip, knee, ankle, toe = (_idx(names, f"{side}_{k}") for k in ("hip", "knee", "ankle", "toe"))
        if hip is None or knee is None or ankle is None:
            continue
        planted = np.asarray(contacts[:, c], bool)
        ref_c = np.asarray(reference_contacts[:, c], bool)
        toe_off = pos[:, toe] - pos[:, ankle] if toe is not None else None
        targets = {}
        for j, kind in ((ankle, "ankle"), (toe, "toe")):
            if j is None:
                continue
            ref = np.array(reference[:, j], dtype=float)
            if alternative is not None:
                alt_floor = np.min(alternative[:, j, 1])
                other = alternative[:, j, 1] - alt_floor + floor.get(kind, alt_floor)
                ref[:, 1] = np.where(ref_c, ref[:, 1], other)
            t = pos[:, j] + contact_correction(pos[:, j], ref, ref_c, planted, ease)
            t[:, 1] = np.maximum(t[:, 1], floor.get(kind, -np.inf))
            targets[kind] = t
        # swing the leg about the hip rather than bend it: the ankle keeps its distance from the
        # hip (so the knee keeps its flexion, which is style) unless that would put it under the floor
        t = targets["ankle"]
        v = t - pos[:, hip]
        reach = np.linalg.norm(pos[:, ankle] - pos[:, hip], axis=1)
        swung = pos[:, hip] + v * (reach / np.maximum(np.linalg.norm(v, axis=1), 1e-9))[:, None]
        keep = swung[:, 1] >= floor.get("ankle", -np.inf)
        t = np.where(keep[:, None], swung, t)
        k_new, a_new = two_bone_ik(pos[:, hip], pos[:, knee], t, lengths[knee], lengths[ankle])
        # frames the lock leaves alone keep their leg as it is (IK keeps a straight leg a hair bent)
        same = (np.linalg.norm(t - pos[:, ankle], axis=1) < 1e-9)[:, None]
        k_new = np.where(same, pos[:, knee], k_new)
        a_new = np.where(same, pos[:, ankle], a_new)
        pos[:, knee], pos[:, ankle] = k_new, a_new
        if toe is not None:
            d = targets["toe"] - a_new
            bad = np.linalg.norm(d, axis=1) < 1e-6
            d[bad] = toe_off[bad]
            d *= (lengths[toe] / np.maximum(np.linalg.norm(d, axis=1), 1e-9))[:, None]
            # a toe under the floor turns up about the ankle until it touches it (length kept)
            f_toe = floor.get("toe", -np.inf)
            low = a_new[:, 1] + d[:, 1] < f_toe
            if low.any():
                dy = np.maximum(f_toe - a_new[low, 1], -lengths[toe])
                dy = np.minimum(dy, lengths[toe])
                h = np.sqrt(np.maximum(lengths[toe] ** 2 - dy ** 2, 0.0))
                hn = np.linalg.norm(d[low][:, [0, 2]], axis=1)
                scale = np.divide(h, hn, out=np.zeros_like(h), where=hn > 1e-9)
                d[low, 0] *= scale
                d[low, 2] *= scale
                d[low, 1] = dy
            pos[:, toe] = a_new + d
    return pos


def two_bone_ik(hip, knee, target, l1, l2):
    """Knee position that puts the ankle at ``target`` with thigh ``l1`` and shank ``l2``.

    Parameters
    ----------
    hip, knee, target : ndarray, shape (n_frames, 3)
        Hip and current knee (its bend plane is kept), and the ankle target.
    l1, l2 : float
        Thigh and shank lengths.

    Returns
    -------
    knee_new, ankle_new : ndarray, shape (n_frames, 3)
        ``ankle_new`` is the target, pulled in to the leg's reach where it is too far.
    """
    v = target - hip
    d0 = np.linalg.norm(v, axis=1)
    e = v / np.maximum(d0, 1e-9)[:, None]
    d = np.clip(d0, abs(l1 - l2) + 1e-6, (l1 + l2) * (1 - 1e-4))
    a = (l1 * l1 - l2 * l2 + d * d) / (2 * d)
    h = np.sqrt(np.maximum(l1 * l1 - a * a, 0.0))
    pole = knee - hip
    pole = pole - np.einsum("fc,fc->f", pole, e)[:, None] * e
    n = np.linalg.norm(pole, axis=1)
    # a straight leg has no bend plane: bend the knee forward (+Z of the hips' frame is unknown
    # here, so keep the previous frame's plane where there is one)
    fallback = np.cross(e, np.array([1.0, 0.0, 0.0]))
    pole = np.where(n[:, None] > 1e-6, pole / np.maximum(n, 1e-12)[:, None], fallback)
    return hip + a[:, None] * e + h[:, None] * pole, hip + d[:, None] * e
