"""Guided demos: short scenes that each explain one idea of the method on screen.

Pure data and small functions, no Qt: the viewer's Help > Demos reads :data:`DEMOS`, loads the
two clips and the parameters of the chosen scene, points at what :attr:`Demo.highlight` names,
and shows the paragraph that :func:`explain` fills with numbers measured live on those clips.
The paragraphs are written in plain words for a class; each says what to look at.

Every scene uses the built-in walks (``demo:<style>``), so the demos work on a fresh install
with no data downloaded. The numbers are never written into the text: :func:`measure` computes
them with a :class:`~motionviewer.core.pipeline.Session` each time (a second or two for all six
scenes, as the decompositions are cached per session).

Names: guided demos are named after the idea (``dtw``, ``component``, ...), the parameter presets
of :mod:`motionviewer.core.gait` after the experiment (``paper``, ``ageing``, ...); the two name
sets are kept disjoint (a test checks it) so that ``motionviewer demo NAME`` can take either.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from motionviewer.core.errors import ParameterError

if TYPE_CHECKING:  # for annotations only (imported where used, to keep start-up short)
    from motionviewer.core.pipeline import Session
    from motionviewer.params import Params

__all__ = ["Demo", "DEMOS", "HIGHLIGHTS", "get_demo", "measure", "explain", "demo_names", "path_summary"]

log = logging.getLogger(__name__)

#: what a scene asks the viewer to point at
HIGHLIGHTS = {
    "alignment": "the DTW alignment plot (both ankle-height signals, the warped one, the matched frames)",
    "component": "one sparse component: its joints lit on skeleton A by their energy",
    "sparsity": "the f (sparsity) slider and the reconstruction error beside it",
    "alpha": "the alpha slider, the synthesised skeleton and the style meter",
    "level": "the exchanged basic motion (mode exchange, the level selector) and the style meter",
    "bones": "the bone-length error before and after restoration, and foot skating",
}


@dataclass(frozen=True)
class Demo:
    """One guided scene.

    Attributes
    ----------
    name : str
        Short identifier (``motionviewer demo NAME``, Help > Demos).
    title : str
        One line for a menu.
    text : str
        The paragraph, with ``{placeholders}`` that :func:`measure` fills.
    params : dict
        :class:`~motionviewer.core.pipeline.Params` fields the scene sets (the rest stay default).
    a, b : str
        The two clips (``demo:<style>`` names or files).
    highlight : str
        A key of :data:`HIGHLIGHTS`: what the viewer points at.
    options : dict
        Extra settings of the scene (``component``: which component to light, 0-based;
        ``compare``: the parameter values the text compares).
    shown_at : dict
        Placeholder -> the parameter changes under which the viewer shows that number (the
        text compares the scene with another setting: "at f = 1 ..."); every other number the
        text quotes is on screen in the scene itself (tests/gui/test_issue23.py checks both).
    """

    name: str
    title: str
    text: str
    params: dict
    a: str = "demo:neutral"
    b: str = "demo:limp-left"
    highlight: str = "alpha"
    options: dict = field(default_factory=dict)
    shown_at: dict = field(default_factory=dict)

    def make_params(self) -> Params:
        """The scene's :class:`~motionviewer.core.pipeline.Params`, validated."""
        from motionviewer.core.pipeline import Params

        return Params(**self.params).validate()


DEMOS = [
    Demo(
        "dtw", "Lining up two walks in time (dynamic time warping)",
        "Two people never step at the same moments, so before their motions can be compared frame "
        "by frame, one has to be stretched in time to match the other. Dynamic time warping compares "
        "the two clips' ankle heights frame by frame (the paper used the left ankle alone; both "
        "ankles keep both legs in step), each scaled to its own clip's range so that a high step "
        "and a shuffle line up on where the foot is in its stride, and finds the cheapest way to "
        "pair every frame of A with a frame of B, never going back in time. The plot shows the left ankle's height of "
        "both, B bent onto A's timeline, and a line for every matched pair. Clip A has {n_a} frames "
        "and B {n_b}; the path pairs them in {path_len} steps, and B's steps moved by up to "
        "{max_shift} frames ({max_shift_s:.2f} s) to line up. What is left, the cost of {cost:.3g}, "
        "is how different the two strides' rhythms still are after warping: the limp is a difference of shape, "
        "not only of timing.",
        {}, highlight="alignment"),  # the counts are in the viewports' captions, the shift and path under the plot
    Demo(
        "component", "What a sparse component is",
        "The decomposition writes the motion as a few components, each a fixed pattern of joint "
        "movement, switched on and off over time by its own weight curve. A sparse component uses "
        "only a few joints and leaves the rest still, so it reads as one body part doing one thing. "
        "The joints lit on skeleton A belong to component {component_1} of the {k}: it moves {lit_phrase} "
        "(the inspector lists each joint's share). Pick another component to see which part of the "
        "body it takes.",
        {"f": 0.1, "k": 10, "levels": 1}, highlight="component", options={"component": 0}),
    Demo(
        "sparsity", "What sparsity does",
        "The sparsity f says what fraction of each component may be non-zero. With f = 1 every "
        "component may use every joint, and the {k} components reproduce walk A as well as any {k} "
        "patterns can: {rmse_dense:.1f} mm of error, the limit set by the singular value "
        "decomposition ({bound:.1f} mm). Squeeze to f = 0.1 and each component keeps a tenth of "
        "its entries: the error grows to {rmse_sparse:.1f} mm ({ratio_sparse:.1f} times the "
        "limit), but each component now belongs to a body part and can be read, compared and "
        "swapped. Move the f slider and watch the error and the lit joints of skeleton A change "
        "together.",
        {"f": 0.1, "k": 10, "levels": 1}, highlight="sparsity", options={"compare": [1.0, 0.1]},
        shown_at={"rmse_dense": {"f": 1.0}}),
    Demo(
        "blend", "Core components and the alpha blend",
        "Each clip's components are boiled down to a small core (a K by K matrix, through one more "
        "singular value decomposition) that holds the style, while A's weight curves hold A's "
        "timing; the paper blends the two cores (synthesis 'paper'). Measured on real walks that "
        "form loses A at alpha = 0 and bends knees the wrong way, so by default the viewer "
        "decomposes the style itself, B's difference from A (B in A's timing), into {levels} sparse "
        "basic motions of {k} components each, and adds alpha times them to A: alpha = 0 is A itself "
        "and alpha = 1 is B's style walked to A's rhythm, as far as the components carry it. The "
        "synthesised walk's poses move on average "
        "{move_half:.0f} mm away from A's at alpha = 0.5 and {move_full:.0f} mm at alpha = 1, and "
        "at alpha = 1 they are {to_b_full:.0f} mm from B's (in A's timing), against {a_to_b:.0f} mm "
        "for A. The style meter shows these distances, and each gait feature of A, B and the "
        "result as three marks on one axis. Drag alpha and watch the synthesised skeleton.",
        {"mode": "blend", "alpha": 0.5}, highlight="alpha", options={"compare": [0.0, 0.5, 1.0]},
        shown_at={"move_full": {"alpha": 1.0}, "to_b_full": {"alpha": 1.0}, "a_to_b": {"alpha": 0.0}}),
    Demo(
        "exchange", "Exchanging one basic motion",
        "The decomposition can be repeated on what it leaves over: the first pass takes the "
        "largest movements, the next pass the finer ones in the residual, and so on. Each pass is a "
        "basic motion. Here the style, B's difference from A, is split into {levels} basic motions "
        "that carry {shares} of it. Exchange carries one of them, level {level_1}, to A and leaves "
        "the others out, so only that layer of the style changes: the result is {move:.0f} mm from A "
        "on average, against {move_blend:.0f} mm for a full blend at alpha = 1 (the style meter shows "
        "both the distance and each level's share). Choose another level to carry a finer layer.",
        {"mode": "exchange", "alpha": 1.0, "levels": 3, "level": 1}, highlight="level",
        shown_at={"move_blend": {"mode": "blend", "alpha": 1.0}}),
    Demo(
        "bones", "Why bone lengths drift, and how restoration fixes them",
        "The paper's synthesis mixes joint positions, not rotations, and nothing in a blend of "
        "positions knows that a thigh has one length. So its bones stretch and shrink a little: "
        "{bone_before:.1f} mm of bone-length error on average before post-processing. "
        "Restoration walks the skeleton from the hips outward, keeps every bone's direction and "
        "sets its length back to A's, which brings the error to {bone_after_text}. It moves the "
        "joints by {restore_mean:.1f} mm on average and {restore_max:.0f} mm at most (at the "
        "{max_joint}: corrections add up along a limb, from the hips out), and changes foot "
        "skating, a foot sliding while it should stand, from {skate_before:.1f} to "
        "{skate_after:.1f} mm a frame (walk A itself: {skate_a:.1f}). The default synthesis turns "
        "bones instead, so it never needs this.",
        {"mode": "blend", "alpha": 0.5, "synthesis": "paper", "feet": "off"}, highlight="bones"),
]


def demo_names() -> list:
    """Names of the guided demos, in menu order."""
    return [d.name for d in DEMOS]


def get_demo(name: str) -> Demo:
    """The demo called ``name``.

    Raises
    ------
    ParameterError
        Naming the demos there are.
    """
    for d in DEMOS:
        if d.name == name:
            return d
    raise ParameterError(f"unknown guided demo {name!r}; the demos are {', '.join(demo_names())}")


def _spoken(joint: str) -> str:
    """``l_ankle`` -> ``left ankle``."""
    side = {"l": "left ", "r": "right "}.get(joint[:1], "") if joint[1:2] == "_" else ""
    return side + (joint[2:] if side else joint).replace("_", " ")


def _listed(words) -> str:
    words = list(words)
    return words[0] if len(words) == 1 else ", ".join(words[:-1]) + " and " + words[-1]


def _mean_mm(a, b) -> float:
    """Mean distance between the poses of two (F, N, 3) position arrays, in millimetres (each
    clip's root ground position removed: how the poses differ, not where the walkers are)."""
    from motionviewer.core.metrics import pose_distance_mm

    return pose_distance_mm(a, b)


def path_summary(path: Any, n_a: int, n_b: int, fps: float) -> dict[str, Any]:
    """How far a DTW path moves B's frames to line them up with A's (the dtw demo's numbers, and
    what the viewer's alignment plot says under its curves).

    Parameters
    ----------
    path : array_like of int, shape (L, 2)
        Pairs (frame of A, frame of B).
    n_a, n_b : int
        The clips' frame counts.
    fps : float
        Their common rate.

    Returns
    -------
    dict
        ``path_len`` (L), ``max_shift`` (frames: the largest distance of a matched frame of B from
        where it would be with both clips simply stretched to the same length) and ``max_shift_s``.
    """
    p = np.asarray(path, dtype=float).reshape(-1, 2)
    shift = np.abs(p[:, 1] * n_a / max(n_b, 1) - p[:, 0]) if len(p) else np.zeros(1)
    return {"path_len": int(len(p)), "max_shift": int(round(float(shift.max()))),
            "max_shift_s": float(shift.max() / fps)}


def _session_for(demo, session):
    if session is not None:
        return session
    from motionviewer.core.pipeline import Session
    from motionviewer.sources import open_motion

    return Session(open_motion(demo.a), open_motion(demo.b))


def measure(demo: Demo, session: Session | None = None) -> dict[str, Any]:
    """The live numbers a demo's paragraph refers to.

    Parameters
    ----------
    demo : Demo
    session : motionviewer.core.pipeline.Session, optional
        Of ``demo.a`` and ``demo.b`` (the viewer passes its own, so its caches are shared);
        made here when not given.

    Returns
    -------
    dict
        Every ``{placeholder}`` of ``demo.text`` (JSON-ready numbers and strings).
    """
    from motionviewer.core.decomposition import joint_energy

    s = _session_for(demo, session)
    params = demo.make_params()
    result = s.synthesize(params)
    prep = result.prepared
    m = result.metrics
    out: dict[str, Any] = {"k": params.k, "f": params.f, "n_joints": len(prep.joint_names)}
    if demo.name == "dtw":
        al = prep.alignment
        out.update(n_a=prep.a.n_frames, n_b=prep.b.n_frames, cost=float(al.cost),
                   **path_summary(al.path, prep.a.n_frames, prep.b.n_frames, params.fps))
    elif demo.name == "component":
        c = int(demo.options.get("component", 0))
        energy = joint_energy(result.basic_motions[0].levels[0].C)  # (K, N)
        e = energy[c]
        lit = np.flatnonzero(e > 0)
        order = lit[np.argsort(e[lit])[::-1]]
        top = order[:3]
        share = float(e[top].sum() / max(e.sum(), 1e-30))
        # each joint's share as the inspector's "joints used" line rounds it
        names = [f"{_spoken(prep.joint_names[j])} ({100 * e[j] / max(e.sum(), 1e-30):.0f}%)" for j in top]
        if len(lit) <= 3:
            phrase = f"only the {_listed(names)}" if len(lit) else "no joint at all (it is empty)"
        else:
            phrase = f"{len(lit)} of the {len(prep.joint_names)} joints, mostly the {_listed(names)} of its energy"
        out.update(component_1=c + 1, n_lit=int(len(lit)), lit_phrase=phrase, top_share=share,
                   mean_joints=float((energy > 0).sum(axis=1).mean()),
                   lit_joints=[prep.joint_names[j] for j in order],
                   joint_energy=[float(v) for v in e])
    elif demo.name == "sparsity":
        dense, sparse = (s.synthesize(params.replace(f=v).validate()).metrics for v in demo.options["compare"])
        out.update(rmse_dense=dense["rmse_mm"], bound=dense["svd_bound_mm"], rmse_sparse=sparse["rmse_mm"],
                   ratio_sparse=sparse["ratio_to_svd_bound"],
                   sparse_joints=sparse["joint_fraction"] * len(prep.joint_names))
    elif demo.name == "blend":
        motions = {a: s.synthesize(params.replace(alpha=a).validate()).motion.positions for a in demo.options["compare"]}
        b = prep.b_warped.positions
        out.update(move_half=_mean_mm(motions[0.5], motions[0.0]), move_full=_mean_mm(motions[1.0], motions[0.0]),
                   to_b_full=_mean_mm(motions[1.0], b), a_to_b=_mean_mm(prep.a.positions, b))
        out["closer"] = 1.0 - out["to_b_full"] / max(out["a_to_b"], 1e-9)
        sc = m.get("style_components")
        out.update(levels=params.levels, captured=float(sc["captured"]) if sc else float("nan"))
        out["distance_to_a_mm"] = m["distance_to_a_mm"]  # what the Metrics and the style meter show
    elif demo.name == "exchange":
        sc = m.get("style_components")
        shares = [float(lv["energy_share"]) for lv in sc["levels"]] if sc else [float(v) for v in m["energy_share"]]
        blend_full = s.synthesize(params.replace(mode="blend", alpha=1.0).validate()).motion.positions
        out.update(levels=params.levels, level_1=params.level,
                   shares=", ".join(f"{v:.1%}" for v in shares), energy_share=shares,
                   move=_mean_mm(result.motion.positions, prep.a.positions),
                   move_blend=_mean_mm(blend_full, prep.a.positions))
    elif demo.name == "bones":
        moved = np.linalg.norm(result.motion.positions - result.before_restoration, axis=-1)  # (F, N)
        worst = int(np.unravel_index(np.argmax(moved), moved.shape)[1])
        after = m["bone_error_after_mm"]
        out.update(max_joint=_spoken(prep.joint_names[worst]),
                   bone_after_text="zero (to rounding)" if after < 1e-6 else f"{after:.2g} mm")
        out.update(bone_before=m["bone_error_before_mm"], bone_after=m["bone_error_after_mm"],
                   restore_mean=m["restore_mean_mm"], restore_max=m["restore_max_mm"],
                   skate_before=m["foot_skate_before_mm"], skate_after=m["foot_skate_mm"],
                   skate_a=m["foot_skate_a_mm"])
    return out


def explain(name: str, session: Session | None = None) -> tuple[Demo, str, dict[str, Any]]:
    """A demo, its paragraph with the live numbers filled in, and the numbers.

    Returns
    -------
    (Demo, str, dict)
    """
    demo = get_demo(name)
    numbers = measure(demo, session)
    return demo, demo.text.format(**numbers), numbers
