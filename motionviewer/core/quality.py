"""How good a synthesis is, measured: fidelity to A, style carried from B, and artefacts.

One function, :func:`measure`, runs a :class:`~motionviewer.core.pipeline.Session` over a list
of ``alpha`` values and returns, per alpha, the numbers the style benchmark
(``benchmarks/style_transfer.py``) prints and the tests assert:

* ``distance_to_a_mm``: mean joint distance from A with each clip's root ground position
  removed (pose, not place: a walker whose stride grows toward B's walks further);
* ``gap_share``: per gait feature (:mod:`motionviewer.core.style`), the share of the A->B gap;
* ``foot_skate_mm``, ``skating_mm`` (:func:`~motionviewer.core.metrics.skating_mm` on A's floor),
  ``floor_penetration_mm`` (below A's floor), ``jitter_mm``,
  ``restore_max_mm`` (what bone-length restoration moved);
* ``peak_offset_l`` / ``peak_offset_r``: the largest distance (frames) from one of the result's
  swing peaks to A's nearest, per foot (peaks within 3 frames of the ends left out);
* ``blend_ms``: the time of the alpha change (blend, denormalise, restore, feet), decomposition cached.

:func:`naive_interpolation` is the baseline a user could do without the method: per-frame
interpolation of A's and warped B's world joint positions, on A's trajectory.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from motionviewer.core.metrics import (
    displacement_mm, floor_heights, floor_penetration_mm, foot_skate_mm, jitter_mm, peak_offsets, pose_distance_mm, skating_mm,
    swing_peaks,
)
from motionviewer.core.style import features_of_positions, gap_share
from motionviewer.core.synthesis import restore_bone_lengths

if TYPE_CHECKING:  # the pipeline imports this module
    from motionviewer.core.params import Params
    from motionviewer.core.pipeline import Prepared, Session

__all__ = ["measure", "naive_interpolation", "monotone", "b_kept", "KEPT_FEATURES", "ALPHAS"]

ALPHAS = (0.0, 0.25, 0.5, 0.75, 1.0)


def naive_interpolation(prepared: Prepared, alpha: float) -> np.ndarray:
    """``(1 - alpha) A + alpha B_warped`` of world positions, shape (F1, N, 3) (no restoration)."""
    a = prepared.a.positions
    return a + alpha * (prepared.b_warped.positions - a)


def _row(prep, positions, f_a, f_b, floor, peaks_a, fps) -> dict:
    names = prep.joint_names
    f_out = features_of_positions(positions, names, fps)
    offs = {}
    for side in ("l", "r"):
        # each swing of the result against A's nearest (a swing too low to count as a peak is style:
        # a limping leg barely lifts; a swing at another time is a timing error)
        o = peak_offsets(_interior_peaks(positions, names, side, fps), peaks_a[side])
        offs[f"peak_offset_{side}"] = float(o.max()) if len(o) else 0.0
    return {
        "distance_to_a_mm": pose_distance_mm(positions, prep.a.positions),
        "distance_to_b_mm": pose_distance_mm(positions, prep.b_warped.positions),
        "features": f_out, "gap_share": gap_share(f_a, f_b, f_out),
        "foot_skate_mm": foot_skate_mm(positions, names, fps),
        "skating_mm": skating_mm(positions, names, fps, floor),
        "floor_penetration_mm": floor_penetration_mm(positions, names, floor),
        "jitter_mm": jitter_mm(positions), **offs,
    }


def _interior_peaks(positions, names, side, fps, margin=3):
    p = swing_peaks(positions, names, side, fps)
    return p[(p >= margin) & (p < len(positions) - margin)]


def measure(session: Session, params: Params, alphas: Sequence[float] = ALPHAS,
            naive: bool = False) -> dict[str, Any]:
    """Quality of one pair's synthesis at each ``alpha``.

    Parameters
    ----------
    session : Session
    params : Params
        Everything but ``alpha``.
    alphas : sequence of float
    naive : bool
        Measure :func:`naive_interpolation` instead of the session's synthesis.

    Returns
    -------
    dict
        ``{"a": features of A, "b": features of B, "reference": {skate, jitter of A and of warped
        B}, "rows": [per-alpha dict (see the module docstring) with "alpha"]}``.
    """
    params = params.validate()
    prep = session.prepared(params)
    names, fps = prep.joint_names, params.fps
    f_a = features_of_positions(prep.a.positions, names, fps)
    # B in A's timing is what alpha = 1 aims at; its means are over A's frames like the result's
    f_b = features_of_positions(prep.b_warped.positions, names, fps)
    floor = floor_heights(prep.a.positions, names)
    peaks_a = {s: _interior_peaks(prep.a.positions, names, s, fps) for s in ("l", "r")}
    rows = []
    if not naive:
        session.synthesize(params.replace(alpha=float(alphas[0])))  # warm every cached stage
    for alpha in alphas:
        t0 = time.perf_counter()
        if naive:
            pos = naive_interpolation(prep, alpha)
            restore = displacement_mm(pos, restore_bone_lengths(pos, prep.parents, prep.lengths))[1]
        else:
            res = session.synthesize(params.replace(alpha=float(alpha)))
            pos, restore = res.motion.positions, res.metrics["restore_max_mm"]
        ms = (time.perf_counter() - t0) * 1e3
        if not naive:
            ms = sum(res.timings_ms.get(k, 0.0) for k in ("blend", "denormalise", "restore", "feet"))
        row = _row(prep, pos, f_a, f_b, floor, peaks_a, fps)
        row.update(alpha=float(alpha), restore_max_mm=restore, blend_ms=ms)
        rows.append(row)
    ref = {"foot_skate_a_mm": foot_skate_mm(prep.a.positions, names, fps),
           "foot_skate_b_mm": foot_skate_mm(prep.b.positions, names, fps),  # B's own, in its own world
           "skating_a_mm": skating_mm(prep.a.positions, names, fps),
           "skating_b_mm": skating_mm(prep.b.positions, names, fps),
           "jitter_a_mm": jitter_mm(prep.a.positions),
           "jitter_b_mm": jitter_mm(prep.b.positions),
           "jitter_b_warped_mm": jitter_mm(prep.b_warped.positions),
           "b_kept": b_kept(prep)}
    return {"a": f_a, "b": f_b, "reference": ref, "rows": rows}


#: the gait features whose size does not depend on timing: B in A's timing should keep B's own
KEPT_FEATURES = ("knee_range_l", "knee_range_r", "arm_swing")


def b_kept(prep: Prepared) -> float:
    """How much of B's own gait B in A's timing keeps: the smallest ratio, over the timing-free
    features :data:`KEPT_FEATURES`, of warped B's value to B's own (1: all of it).

    Every gap share is measured against warped B, so a warp that holds B on a few frames makes a
    standing B the target and every share look fine; this is the check on the warp itself. The
    pose DTW that was the default held 602 of A's 759 frames on one standing frame of CMU 142_02
    (0.08 here); the z-scored feet that replaced it keep 0.84-0.99 on the 13 benchmark pairs.

    Parameters
    ----------
    prep : Prepared
        A session's preparation (``prep.b``: B at the working rate, ``prep.b_warped``: in A's timing).

    Returns
    -------
    float
        The smallest of the ratios.
    """
    names, fps = prep.joint_names, prep.a.fps
    own = features_of_positions(prep.b.positions, names, fps)
    warped = features_of_positions(prep.b_warped.positions, names, fps)
    return float(min(warped[k] / own[k] if abs(own[k]) > 1e-9 else 1.0 for k in KEPT_FEATURES))


def monotone(shares: Sequence[float], tol: float = 0.1) -> bool:
    """True when a feature's gap shares (one per increasing alpha) never fall back by more than ``tol``.

    The default allows a tenth of the gap: the features are percentiles and means over a few
    hundred frames, and interpolating two walks whose curves are out of phase moves a range a
    little past its end value before it settles (the limp's knee asymmetry reaches 1.08 of the gap
    at alpha = 0.75 and 1.0 at alpha = 1).
    """
    s = [x for x in shares if x is not None]
    return all(b >= a - tol for a, b in zip(s, s[1:]))
