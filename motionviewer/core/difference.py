"""The style as the sparse basic motions of the A-to-B difference (the default synthesis).

Why this form (issue 26, METHOD.md 9): a synthesis that slerps A's bones toward B's meets every
quality target without ever reading ``W`` or ``C``, so ``k``, ``f``, the levels and the exchanged
basic motion change nothing. Here the decomposition *is* the style:

1. Each clip is written as one row per frame, :func:`style_rep`: every bone's vector (its unit
   direction, parent to joint, times A's length of that bone) in the walker's heading-free root
   frame, and for the root (the pelvis, which has no bone) its height and its ground-plane step
   of that frame (in the walker's own frame). Bones of a fixed length make a row's size the
   skeleton's, whatever the clip; the heading-free frame makes it independent of where the walker
   goes. Group ``j`` (3 columns) is joint ``j``'s bone, so the decomposition's joint-group
   thresholding keeps whole bones, and a component's joints are the bones it moves.
2. ``D = rep(B in A's timing) - rep(A)``, decomposed by the project's own sparse decomposition
   (:func:`~motionviewer.core.decomposition.decompose_levels`: joint groups, the repair step) into
   ``levels`` basic motions of ``k`` components at sparsity ``f``. ``D`` is not centred: its mean
   (B's posture minus A's: a lean, a bent knee) is style too, and a component may carry it.
3. The result at ``alpha`` is ``rebuild(rep(A) + alpha * sum of the carried levels' W C)``: each
   bone's vector renormalised and given A's length, the body built from the root down, the root
   at the rebuilt height, walking A's path (A's heading) with the rebuilt steps. ``alpha = 0`` is
   A exactly (A's own bones, height and steps); a level not carried contributes nothing, so the
   exchange of basic motion ``i`` is A plus ``alpha`` times that level alone.

Root weight (:data:`ROOT_WEIGHT`): the pelvis's height and step differ between two walks by a
centimetre or two, a limb's bone vector by a decimetre or more; unweighted, the root's group
holds well under 1% of ``D``'s energy, a sparse component never selects it, and the pelvis bob
and the stride would never move. Weighted x10 (the pelvis measured in decimetres) it is on the
limbs' scale and a component carries it where it is style. The weight only changes what the
decomposition sees; the rebuild divides it out.

Energies (``style_components``) are shares of ``||D||^2`` in this weighted representation.
Cancellation: where components overlap with opposite signs, the sum of their energies exceeds
the energy of their sum and no single component means anything on its own;
:data:`CANCEL_LIMIT` (3x) is where the output says so.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from motionviewer.core.decomposition import BasicMotions, decompose_levels
from motionviewer.core.lite import gaussian_filter1d
from motionviewer.core.params import parse_carry

__all__ = ["ROOT_WEIGHT", "CANCEL_LIMIT", "WEIGHT_SMOOTH", "style_rep", "rebuild_rep", "StyleDifference", "parse_carry"]

#: weight of the root's group (height and step) inside the decomposition, see the module docstring
ROOT_WEIGHT = 10.0
#: Gaussian width (frames at 30 fps) of the low-pass on the style's weight curves. B in A's timing
#: carries B's capture noise and the warp's stair steps (B's own jitter is up to 2.3x A's on the
#: Bandai walks), which the difference would otherwise hand on to the result (1.7-1.8x A's jitter
#: unsmoothed, on Bandai normal vs angry). A Gaussian of 0.75 frame at 30 fps (its gain is 0.5 at
#: 7.5 Hz) passes the gait, a stride at about 1 Hz with harmonics to 5 Hz, and stops most of the
#: frame-to-frame shake: measured over the 13 benchmark pairs, 1 frame kept jitter at 1.23x A's
#: but cost the knees' ranges (6 pairs under 0.8 of their gap), 0.5 frame 1.41x, 0.75 frame 1.31x.
#: Applied to ``W``, so ``W C`` is still what the result adds.
WEIGHT_SMOOTH = 0.75
#: sum of the components' energies over the energy of their sum above which they cancel
CANCEL_LIMIT = 3.0


def _root(parents: Sequence[int]) -> int:
    return int(np.flatnonzero(np.asarray(parents) < 0)[0])


def style_rep(local: npt.NDArray[np.float64], steps: npt.NDArray[np.float64], parents: Sequence[int],
              lengths: npt.NDArray[np.float64], root_weight: float = ROOT_WEIGHT) -> npt.NDArray[np.float64]:
    """One clip as bone vectors on fixed lengths, plus the root's height and step.

    Parameters
    ----------
    local : ndarray, shape (n_frames, n_joints, 3)
        Root-relative, heading-free positions (:func:`motionviewer.core.preprocess.split_root`).
    steps : ndarray, shape (n_frames, 2)
        The root's ground-plane step of each frame in the walker's frame, (left, forward) metres
        (:func:`motionviewer.core.synthesis.trajectory_steps`).
    parents : sequence of int
    lengths : ndarray, shape (n_joints,)
        Bone lengths to put on every frame (A's).
    root_weight : float

    Returns
    -------
    ndarray, shape (n_frames, 3 n_joints)
        Joint ``j``'s three columns hold its bone's vector; the root's hold
        ``root_weight * (step_left, height, step_forward)``.
    """
    pos = np.asarray(local, dtype=float)
    par = np.asarray(parents)
    root = _root(parents)
    bones = pos - pos[:, np.where(par < 0, root, par)]
    n = np.linalg.norm(bones, axis=-1, keepdims=True)
    rep = np.divide(bones, n, out=np.zeros_like(bones), where=n > 1e-12) * np.asarray(lengths, float)[:, None]
    st = np.asarray(steps, dtype=float)
    rep[:, root] = root_weight * np.column_stack([st[:, 0], pos[:, root, 1], st[:, 1]])
    return rep.reshape(pos.shape[0], -1)


def rebuild_rep(rep: npt.NDArray[np.float64], parents: Sequence[int], lengths: npt.NDArray[np.float64],
                root_weight: float = ROOT_WEIGHT) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Inverse of :func:`style_rep`: bones renormalised to ``lengths``, the body built from the root.

    Parameters
    ----------
    rep : ndarray, shape (n_frames, 3 n_joints)
    parents : sequence of int
    lengths : ndarray, shape (n_joints,)
    root_weight : float

    Returns
    -------
    local : ndarray, shape (n_frames, n_joints, 3)
        Root-relative positions, the root at ``(0, height, 0)``.
    steps : ndarray, shape (n_frames, 2)
        The root's steps (left, forward).
    """
    from motionviewer.core.synthesis import build_from_directions

    F = rep.shape[0]
    r = np.asarray(rep, dtype=float).reshape(F, -1, 3)
    root = _root(parents)
    n = np.sqrt(np.einsum("fjc,fjc->fj", r, r))
    # a bone the sum shrinks to nothing has no direction (between two real poses only a bone
    # turned half way round does that): it stays (nearly) zero, the child on its parent for that
    # frame, rather than pointing in an arbitrary direction
    d = r * (1.0 / np.maximum(n, 1e-9))[..., None]
    rw = r[:, root] / root_weight
    root_pos = np.zeros((F, 3))
    root_pos[:, 1] = rw[:, 1]
    return build_from_directions(root_pos, d, parents, lengths), rw[:, [0, 2]]


#: share of a level's input energy a non-cancelling fit may leave beyond the best fit's
CANCEL_SLACK = 0.10
#: initialisations tried for a level whose components cancel (the decomposition's own choices)
_INITS = ("best", "greedy", "greedy-dense")


def _part_energies(d) -> float:
    """The sum of one decomposition's component energies, ``sum_k ||w_k||^2 ||c_k||^2``."""
    return float(np.sum(np.sum(d.W ** 2, axis=0) * np.sum(d.C ** 2, axis=1)))


def _ratio(parts: float, S: np.ndarray) -> float:
    total = float(np.einsum("ij,ij->", S, S))
    return parts / total if total > 1e-300 else 1.0


def _cancel(d) -> float:
    """Sum of one level's component energies over the energy of their sum."""
    return _ratio(_part_energies(d), d.reconstruct())


def _levels(X, levels, k, f, options, smooth=0.0) -> BasicMotions:
    """The chain of basic motions, each level's fit taken among equally good ones that does not cancel.

    An unregularised sparse fit is free to write a small difference as the sum of large opposite
    components (their weight curves nearly collinear): the residual is a hair smaller, and each
    component alone means nothing (measured: up to 60x the energy of their sum at k = 3). Where a
    level's components cancel (:data:`CANCEL_LIMIT`), the decomposition's other initialisations
    and fewer components are tried, and a fit that does not cancel is kept if it leaves at most
    :data:`CANCEL_SLACK` more of the level's input than the best fit (measured on Bandai normal vs tired, k = 3, f = 0.4: the
    best fit's components summed to 18x the energy of their sum; the dense-start fit, 1.0x, left
    2.4% more, which the next levels take up). 10%, not the 5% first chosen: on Bandai normal vs
    proud at the defaults (with the 2-frame warp smoothing of then) every start cancelled
    (3.9-17x) and three components, 1.0x, left 7.5% more. Where none fits within the slack, the fit that cancels least is kept (not the tightest:
    the greedy start there was 0.3% tighter and 17x) and the output says so.
    """
    R = np.asarray(X, dtype=float)
    total = float(np.einsum("ij,ij->", R, R))
    out, shares = [], []
    init = options.pop("init", "best")

    def fit(kk, i):
        d = decompose_levels(R, 1, kk, f, init=i, **options).levels[0]
        W = gaussian_filter1d(d.W, smooth, axis=0) if smooth > 0 else d.W
        if kk < k:  # fewer components, the rest left unused (k is the most a level may use)
            W = np.hstack([W, np.zeros((W.shape[0], k - kk))])
            d = dataclasses.replace(d, C=np.vstack([d.C, np.zeros((k - kk, d.C.shape[1]))]))
        return dataclasses.replace(d, W=W)

    for _ in range(levels):
        before = float(np.einsum("ij,ij->", R, R))
        fits = [fit(k, init)]
        if _cancel(fits[0]) > CANCEL_LIMIT:
            fits += [fit(k, i) for i in _INITS if i != init] + [fit(kk, init) for kk in range(k - 1, 0, -1)]
        left = [float(np.sum((R - d.reconstruct()) ** 2)) for d in fits]
        best = min(left)
        ok = [i for i, e in enumerate(left) if e <= best + CANCEL_SLACK * max(before, 1e-300)]
        # no fit that means something within the slack: the one that cancels least (not the tightest)
        pick = min(ok, key=lambda i: (_cancel(fits[i]) > CANCEL_LIMIT, max(_cancel(fits[i]), CANCEL_LIMIT), left[i]))
        d = fits[pick]
        R = R - d.reconstruct()
        after = float(np.einsum("ij,ij->", R, R))
        out.append(d)
        shares.append((before - after) / total if total > 0 else 0.0)
    return BasicMotions(out, R, np.array(shares))


@dataclass(frozen=True, eq=False)
class StyleDifference:
    """The A-to-B difference and its basic motions, with everything ``alpha`` does not change.

    Attributes
    ----------
    rep_a : ndarray, shape (n_frames, 3N)
        :func:`style_rep` of A.
    D : ndarray, shape (n_frames, 3N)
        ``rep(B in A's timing) - rep(A)``.
    basic_motions : BasicMotions
        The decomposition of ``D / scale`` (scale-free, so the solver's tolerances mean the same
        on every pair).
    scale : float
        RMS of ``D``: each level's reconstruction is ``scale * W C``.
    level_parts : list of ndarray, shape (n_frames, 3N)
        Each level's ``W C`` in ``D``'s units.
    """

    rep_a: np.ndarray
    D: np.ndarray
    basic_motions: BasicMotions
    scale: float
    level_parts: list = field(repr=False)

    @classmethod
    def build(cls, rep_a: npt.NDArray[np.float64], rep_b: npt.NDArray[np.float64], levels: int, k: int, f: float,
              smooth: float = 0.0, **options: object) -> "StyleDifference":
        """Decompose ``rep_b - rep_a`` into ``levels`` basic motions of ``k`` components at sparsity ``f``.

        Parameters
        ----------
        rep_a, rep_b : ndarray, shape (n_frames, 3N)
            :func:`style_rep` of A and of B in A's timing.
        levels, k : int
        f : float
        smooth : float
            Gaussian width (frames) the weight curves are low-passed with; 0 keeps them as solved.
        **options
            Passed to :func:`~motionviewer.core.decomposition.decompose_levels` (thresholding,
            solver...).
        """
        rep_a = np.asarray(rep_a, dtype=float)
        D = np.asarray(rep_b, dtype=float) - rep_a
        scale = float(np.sqrt(np.mean(D * D)))
        if scale < 1e-12:
            scale = 1.0  # identical clips: every level is zero, every alpha gives A
        # the weight curves are low-passed (a Gaussian of ``smooth`` frames, see WEIGHT_SMOOTH) level
        # by level, so that each level fits what the smoothed ones before it left
        bm = _levels(D / scale, levels, k, f, options, smooth)
        parts = [scale * d.reconstruct() for d in bm.levels]
        return cls(rep_a, D, bm, scale, parts)

    def carried(self, levels: Sequence[int]) -> np.ndarray:
        """Sum of the given levels' ``W C`` (1-based), shape (n_frames, 3N)."""
        out = np.zeros_like(self.D)
        for i in levels:
            out += self.level_parts[i - 1]
        return out

    def energy(self) -> float:
        """``||D||^2``."""
        return float(np.einsum("ij,ij->", self.D, self.D))

    def captured(self, levels: Sequence[int] | None = None) -> float:
        """Share of ``||D||^2`` the levels (all by default) reproduce, ``1 - ||D - sum||^2 / ||D||^2``."""
        levels = range(1, len(self.level_parts) + 1) if levels is None else levels
        e = self.energy()
        if e <= 0:
            return 1.0
        r = self.D - self.carried(levels)
        return float(1.0 - np.einsum("ij,ij->", r, r) / e)

    def cancellation(self) -> float:
        """Sum of every component's energy over the energy of their sum (1: no overlap; see CANCEL_LIMIT)."""
        parts = sum(_part_energies(d) for d in self.basic_motions.levels)
        return _ratio(parts, self.carried(range(1, len(self.level_parts) + 1)) / self.scale)

    def components(self, joint_names: Sequence[str]) -> list[list[dict]]:
        """Per level, per component: the joints (bones) it moves and its share of ``||D||^2``.

        Returns
        -------
        list of list of dict
            ``[[{"joints": [...], "energy_share": float}, ...], ...]``, components in the
            decomposition's order, unused (zero) components left out.
        """
        e = self.energy() / self.scale ** 2
        out = []
        for d in self.basic_motions.levels:
            rows = []
            groups = np.abs(d.C).reshape(d.C.shape[0], -1, 3).sum(axis=2) > 0
            for kk in range(d.W.shape[1]):
                en = float(np.sum(d.W[:, kk] ** 2) * np.sum(d.C[kk] ** 2))
                if en <= 0 or not groups[kk].any():
                    continue
                rows.append({"joints": [joint_names[int(j)] for j in np.flatnonzero(groups[kk])],
                             "energy_share": en / e if e > 0 else 0.0})
            out.append(rows)
        return out
