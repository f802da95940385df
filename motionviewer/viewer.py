"""The viewer's state and rules, without Qt (napari's ``components/`` is the model followed).

:class:`ViewerModel` owns the two clips, the :class:`~motionviewer.params.Params`, the
:class:`~motionviewer.core.pipeline.Session` and the current result; it decides which stages
re-run for a change (from the parameter table), how the cameras behave and what a demo scene
resets, and tells whoever listens through plain dataclass events (:data:`Event`). The Qt window
(:mod:`motionviewer.gui.main_window`) subscribes to them and turns them into widget updates; it
holds no rule of its own. Everything here is tested without a display (tests/test_viewer_model.py).

The rules, each a fixed bug of the window that held them before:

* a new pair or a demo resets all three cameras, the synthesised one included (it used to keep
  the old view, seen from the other side);
* switching to exchange sets alpha to 1 (the exchange swaps the basic motion) and switching back
  gives the user's own blend alpha back; the caption names ``m`` whenever there is more than one
  basic motion;
* a demo resets every parameter and view setting it does not set (the inspector's "colour
  joints by energy" no longer leaks from one demo into the next);
* with clip B chosen in the inspector, its weight curves are drawn over B's own frames and the
  cursor sits at B's frame matched to A's (:meth:`ViewerModel.inspector_frame`);
* basic motions are counted from 1 in every caption, as on the CLI and in JSON.

Decompositions are slow, so they run through the ``submit`` callable the model is given (the
window's worker thread; by default they run at once, as in the tests); everything else is quick
and runs in the caller's thread.
"""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Sequence, TypeVar, Union, overload

import numpy as np

from motionviewer.core.errors import MotionViewerError
from motionviewer.core.motion import Motion
from motionviewer.core.pipeline import Prepared, Result, Session
from motionviewer.params import Params, exchange_alpha, invalidated

__all__ = ["ViewerModel", "ViewOptions", "Layer", "LAYER_NAMES", "LAYER_TITLES", "GHOST_COLORS", "default_layer",
           "check_layer", "nice_ceiling", "InspectorState", "DemoScene", "PairOpened", "ParamsChanged",
           "AlignmentChanged", "DecompositionStarted", "ResultReady", "CamerasReset", "CameraPreset", "OptionsChanged",
           "InspectorChanged", "DemoApplied", "HistoryChanged", "Failed", "Event", "VIEW_NAMES", "caption", "push_recent",
           "matched_index", "prepare_pair", "scene_of", "StyleCurve", "StyleCurveReady", "style_curve", "CURVE_KS"]

log = logging.getLogger(__name__)

VIEW_NAMES = ("a", "b", "synth")
#: the layer list's skeletons, in its order: the synthesised view's three (the result and the
#: ghosts of A and of B) and then A and B in their own viewports
LAYER_NAMES = ("synth", "ghost_a", "ghost_b", "a", "b")
LAYER_TITLES = {"synth": "result", "ghost_a": "ghost of A", "ghost_b": "ghost of B", "a": "A", "b": "B"}
#: ghost colours: A's blue-grey, B's orange, translucent behind the result
GHOST_COLORS = {"ghost_a": (120, 190, 255), "ghost_b": (255, 170, 90)}
#: errors of the method that are not the project's own types still must not crash the viewer
FALLBACK_ERRORS = (ValueError, np.linalg.LinAlgError, OSError)


# -- state -----------------------------------------------------------------------------------
RGB = tuple  # (r, g, b), each 0-255


@dataclass(frozen=True)
class Layer:
    """How one skeleton of the layer list is drawn.

    Attributes
    ----------
    visible : bool
    opacity : float
        0 (invisible) to 1 (opaque).
    color : tuple of 3 int or None
        One colour (0-255) for the whole skeleton; None keeps the left/right/centre colours.
    """

    visible: bool = True
    opacity: float = 1.0
    color: RGB | None = None


def default_layer(name: str) -> Layer:
    """A layer's default look: ghosts hidden, translucent and of one colour; the rest by side."""
    if name in GHOST_COLORS:
        return Layer(False, 0.3, GHOST_COLORS[name])
    if name not in LAYER_NAMES:
        raise MotionViewerError(f"unknown layer {name!r}; layers are {', '.join(LAYER_NAMES)}")
    return Layer()


def check_layer(name: str, layer: Layer) -> Layer:
    """``layer`` with its values checked (opacity in [0, 1], a colour of three 0-255 integers).

    Raises
    ------
    MotionViewerError
        For an unknown layer name or a value out of range.
    """
    default_layer(name)
    opacity = float(layer.opacity)
    if not 0.0 <= opacity <= 1.0:
        raise MotionViewerError(f"layer {name}: opacity must be between 0 and 1, got {layer.opacity!r}")
    color = layer.color
    if color is not None:
        try:
            color = tuple(int(c) for c in color)
        except (TypeError, ValueError):
            raise MotionViewerError(f"layer {name}: colour must be three integers 0-255, got {layer.color!r}") from None
        if len(color) != 3 or not all(0 <= c <= 255 for c in color):
            raise MotionViewerError(f"layer {name}: colour must be three integers 0-255, got {layer.color!r}")
    return Layer(bool(layer.visible), opacity, color)


@dataclass(frozen=True)
class ViewOptions:
    """How the viewports are drawn (View menu and the layer list)."""

    follow: bool = True
    link: bool = True
    trails: bool = True
    #: translucent ghosts of clip A and of clip B (in A's timing) in the synthesised view: the
    #: ghost layers' visibility (one flag, shared by the View menu and the layer list)
    ghost_a: bool = False
    ghost_b: bool = False
    #: colour the result's joints by their distance from clip "a" or "b" (None: the usual colours)
    distance_from: str | None = None
    #: the layer list's look of each skeleton, ((name, Layer), ...) for those not at their default
    styles: tuple = ()

    def layer(self, name: str) -> Layer:
        """Layer ``name`` as drawn (a ghost's visibility is :attr:`ghost_a` / :attr:`ghost_b`)."""
        layer = dict(self.styles).get(name) or default_layer(name)
        if name in GHOST_COLORS:
            layer = dataclasses.replace(layer, visible=bool(getattr(self, name)))
        return layer

    def with_layer(self, name: str, **changes: Any) -> "ViewOptions":
        """These options with layer ``name`` changed (``visible``, ``opacity``, ``color``), checked
        by :func:`check_layer`."""
        layer = check_layer(name, dataclasses.replace(self.layer(name), **changes))
        styles = dict(self.styles)
        styles[name] = dataclasses.replace(layer, visible=default_layer(name).visible) if name in GHOST_COLORS \
            else layer
        if styles[name] == default_layer(name):
            del styles[name]
        out = dataclasses.replace(self, styles=tuple((n, styles[n]) for n in LAYER_NAMES if n in styles))
        if name == "ghost_a":
            return dataclasses.replace(out, ghost_a=layer.visible)
        return dataclasses.replace(out, ghost_b=layer.visible) if name == "ghost_b" else out

    def as_record(self) -> dict:
        """Plain JSON-able values (what the settings keep)."""
        out: dict = {k: getattr(self, k) for k in ("follow", "link", "trails", "ghost_a", "ghost_b", "distance_from")}
        layers = {n: self.layer(n) for n in LAYER_NAMES}
        out["layers"] = {n: {"visible": lay.visible, "opacity": lay.opacity,
                             "color": None if lay.color is None else list(lay.color)} for n, lay in layers.items()}
        return out

    @classmethod
    def from_record(cls, data: Mapping) -> "ViewOptions":
        """The options of :meth:`as_record`; a missing or unreadable value keeps its default
        (settings written by an older or damaged viewer still open)."""
        out = cls()
        if not isinstance(data, Mapping):
            return out
        flags: dict[str, Any] = {k: data[k] for k in ("follow", "link", "trails", "ghost_a", "ghost_b")
                 if isinstance(data.get(k), bool)}
        out = dataclasses.replace(out, **flags)
        if data.get("distance_from") in ("a", "b"):
            out = dataclasses.replace(out, distance_from=data["distance_from"])
        layers = data.get("layers")
        for name, value in (layers.items() if isinstance(layers, Mapping) else ()):
            if name not in LAYER_NAMES or not isinstance(value, Mapping):
                continue
            changes = {k: value[k] for k in ("visible", "opacity", "color") if k in value}
            if name in GHOST_COLORS:
                changes.pop("visible", None)  # the ghost flags above say it
            try:
                out = out.with_layer(name, **changes)
            except (MotionViewerError, TypeError, ValueError) as exc:
                log.warning("ignoring the saved look of layer %s: %s", name, exc)
        return out


@dataclass(frozen=True)
class InspectorState:
    """What the component inspector shows.

    Attributes
    ----------
    enabled : bool
        "colour joints by energy" on the chosen clip's skeleton.
    clip : {"a", "b", "style"}
        ``"style"``: the basic motions of the style (B's difference from A, the difference
        synthesis), their weights over A's frames, lit on the synthesised skeleton.
    level : int
        Basic motion, counted from 1.
    component : int or None
        0-based component, None for all.
    """

    enabled: bool = False
    clip: str = "a"
    level: int = 1
    component: int | None = None


@dataclass(frozen=True)
class DemoScene:
    """Everything a demo sets: a scene leaves nothing of the one before.

    Attributes
    ----------
    name, title : str
    a, b : str or None
        Clips to open (None keeps the current pair).
    params : Params
        The demo's parameters over the table's defaults.
    options : ViewOptions
    inspector : InspectorState
    highlight : str or None
        A key of :data:`motionviewer.demos.HIGHLIGHTS`.
    text : str
        The paragraph (numbers filled in when the demo measures them).
    demo : object
        The demo or preset it was made from.
    """

    name: str
    title: str
    a: str | None
    b: str | None
    params: Params
    options: ViewOptions = ViewOptions()
    inspector: InspectorState = InspectorState()
    highlight: str | None = None
    text: str = ""
    demo: Any = None


# -- events ----------------------------------------------------------------------------------
@dataclass(frozen=True)
class PairOpened:
    """A new pair is prepared and shown; ``names`` are the clips' names, ``specs`` how to reopen them."""

    prepared: Prepared
    names: tuple
    specs: dict


@dataclass(frozen=True)
class ParamsChanged:
    """The parameters changed; ``stages`` are those that re-run (see :data:`motionviewer.params.STAGES`)."""

    params: Params
    stages: frozenset


@dataclass(frozen=True)
class AlignmentChanged:
    """A DTW setting changed: a new alignment (and B's matched frames)."""

    prepared: Prepared


@dataclass(frozen=True)
class DecompositionStarted:
    """A decomposition was submitted; the last result stays on screen until it is done."""

    params: Params


@dataclass(frozen=True)
class ResultReady:
    """A new result to show.

    Attributes
    ----------
    result : Result
    caption : str
    reset_camera : bool
        The synthesised view starts from its default camera (first result of a new pair or demo).
    new_decomposition : bool
        The basic motions differ from the last result's (the inspector reloads).
    """

    result: Result
    caption: str
    reset_camera: bool
    new_decomposition: bool


@dataclass(frozen=True)
class CamerasReset:
    """These viewports go back to their default camera."""

    views: tuple


@dataclass(frozen=True)
class CameraPreset:
    """These viewports take a side, front or top view of the walk."""

    kind: str
    views: tuple


@dataclass(frozen=True)
class OptionsChanged:
    options: ViewOptions


@dataclass(frozen=True)
class InspectorChanged:
    state: InspectorState


@dataclass(frozen=True)
class DemoApplied:
    scene: DemoScene


@dataclass(frozen=True)
class HistoryChanged:
    """What Edit > Undo and Redo can do now."""

    can_undo: bool
    can_redo: bool


@dataclass(frozen=True)
class StyleCurve:
    """Share of the style gap covered against ``k`` for one pair at one ``f`` and ``levels``.

    Attributes
    ----------
    ks : tuple of int
    captured : tuple of float
        Share of the energy of B's difference from A that all basic motions reproduce
        (:meth:`motionviewer.core.difference.StyleDifference.captured`), one per ``k``.
    median_share : tuple of float or None
        Median over the gait features where A and B differ of the share of their A-to-B gap that
        A plus every basic motion covers at alpha = 1, before the feet are planted (None: no
        such feature, or a joint the features need is absent).
    key : Params
        The parameters it was computed for, with ``k = 1`` (the cache's key).
    """

    ks: tuple
    captured: tuple
    median_share: tuple
    key: Any = None


@dataclass(frozen=True)
class StyleCurveReady:
    """The k plot of the style panel for the shown pair (None: the synthesis form has none)."""

    curve: StyleCurve | None


@dataclass(frozen=True)
class Failed:
    """Something the user asked for cannot be done; nothing changed. ``title`` and ``text`` for a dialog."""

    title: str
    text: str


Event = Union[PairOpened, ParamsChanged, AlignmentChanged, DecompositionStarted, ResultReady, CamerasReset, CameraPreset,
              OptionsChanged, InspectorChanged, DemoApplied, HistoryChanged, StyleCurveReady, Failed]
_E = TypeVar("_E")  # one kind of event, for subscribe


# -- pure helpers ----------------------------------------------------------------------------
def caption(p: Params) -> str:
    """The synthesised viewport's caption: the mode and every parameter that shapes the result.

    Basic motions are counted from 1 (``exchange 1/3``); ``m`` is named whenever it is above 1,
    in blend mode too; the carried basic motions when they are not all of them.
    """
    common = f"alpha={p.alpha:.2f}  k={p.k}  f={p.f:.2f}"
    if p.mode == "exchange":
        head = f"exchange {p.level}/{p.levels} {common}"
    else:
        head = f"blend {common}" + (f"  m={p.levels}" if p.levels > 1 else "")
        if p.synthesis == "difference" and p.carry != "all":  # the style panel's ticks shape it too
            head += f"  carry {p.carry}"
    return f"synthesised ({p.synthesis})\n{head}"


def status_notes(params: Params | None = None) -> list[tuple[str, str]]:
    """The viewer's lasting notes as ``(short, full)`` lines: the slow numpy path where the compiled
    kernels are not built, and solver auto's switch to the paper's IHT for ``params`` with k above
    12 (either makes a run slower with no other sign on screen); empty when there is nothing to say.

    Parameters
    ----------
    params : Params, optional
        Those of the result shown (no solver note without them).

    Returns
    -------
    notes : list of (str, str)
        The status bar's short text and the tooltip's full line of each note.
    """
    from motionviewer.core.decomposition import EXACT_MAX_K, solver_note
    from motionviewer.core.kernels import SLOWDOWN, slow_path_notice

    notes = []
    slow = slow_path_notice()
    if slow:
        notes.append((f"slow path: compiled kernels not built (synth {SLOWDOWN} as long)", slow))
    switch = solver_note(params.solver, params.k) if params is not None else None
    if switch and params is not None:
        notes.append((f"k {params.k} > {EXACT_MAX_K}: solver auto runs the paper's IHT", switch))
    return notes


def push_recent(items: Sequence[str], spec: str | None, limit: int = 10) -> list:
    """``items`` with ``spec`` moved to the front, at most ``limit`` long."""
    if not spec:
        return list(items)[:limit]
    return ([spec] + [s for s in items if s != spec])[:limit]


def matched_index(path: Any, n_a: int) -> np.ndarray:
    """B's own frame shown with each of A's frames, shape (n_a,) of int: the first pair of the
    DTW path for that frame of A, never going back (what viewport B and the plot's dot show)."""
    path = np.asarray(path, dtype=int).reshape(-1, 2)
    match = np.zeros(n_a, dtype=int)
    seen = np.zeros(n_a, dtype=bool)
    for i, j in path:
        if 0 <= i < n_a and not seen[i]:
            match[i], seen[i] = j, True
    return np.maximum.accumulate(match) if n_a else match


#: the distance colouring's bar reaches at least this far (mm): with a 1 mm floor, at alpha = 1 the
#: result's sub-millimetre noise from B was drawn bright yellow, like a hot spot (issue 23)
DISTANCE_FLOOR_MM = 5.0


def nice_ceiling(values_mm: Any, floor_mm: float = DISTANCE_FLOOR_MM) -> tuple:
    """A colour bar's range for distances ``values_mm`` (any shape, mm): 0 to the 95th percentile
    rounded up to a round tick step (1, 2, 2.5 or 5 times a power of ten, 3-5 steps), so that the
    bar's labels are round numbers and one odd frame does not wash the colours out; at least
    ``floor_mm`` (at alpha = 0 the distances are rounding noise).

    Returns
    -------
    (float, float)
        The top of the range and the tick step, both in mm.
    """
    v = np.asarray(values_mm, dtype=float)
    v = v[np.isfinite(v)]
    top = max(float(np.percentile(v, 95)) if v.size else 0.0, float(floor_mm))
    raw = top / 4.0
    mag = 10.0 ** np.floor(np.log10(raw))
    step = next(m * mag for m in (1.0, 2.0, 2.5, 5.0, 10.0) if m * mag >= raw * (1 - 1e-9))
    return float(np.ceil(top / step - 1e-9) * step), float(step)


def prepare_pair(ma: Motion, mb: Motion, params: Params, user_mapping: dict | None = None) -> tuple:
    """A new :class:`Session` of two clips and its prepared pair (no GUI: may run on any thread).

    Raises
    ------
    MotionViewerError
        For any reason the pair cannot be prepared (too short, no common joints...).
    """
    try:
        session = Session(ma, mb, user_mapping=user_mapping)
        return session, session.prepared(params)
    except FALLBACK_ERRORS as exc:
        raise MotionViewerError(str(exc)) from exc


#: the k of the style panel's plot: a walk's style needs a few components per basic motion, and
#: past 6 the curve is flat (the first basic motion holds 75-95% of the difference's energy)
CURVE_KS = (1, 2, 3, 4, 5, 6)


def curve_key(params: Params) -> Params:
    """What the k plot depends on: ``params`` (validated) with ``k = 1``, alpha 1, every level
    carried, blend mode (canonical values: no second validation on an alpha change)."""
    return params.replace(k=1, alpha=1.0, mode="blend", level=1, carry="all")


def style_curve(session: Session, params: Params, ks: Sequence[int] = CURVE_KS) -> StyleCurve:
    """The :class:`StyleCurve` of ``session``'s pair at ``params``' f, levels and options (one
    decomposition of the difference per ``k``: the viewer runs it off the GUI thread).

    The median feature share is measured on A plus every basic motion at alpha = 1 before the
    feet are planted, as ``style_components``' per-level ``feature_shares`` are: a full
    synthesis would also decompose A and B on their own for each ``k`` (measured on the demo,
    Bandai and CMU pairs: 40-100 ms a point against 15-30 ms, for medians within 0.03 of the
    planted result's), and filling the Session with those would make a later change of ``k``
    skip the decomposition the window shows as running.
    """
    base = curve_key(params)
    captured, median = [], []
    for kk in ks:
        p = base.replace(k=int(kk)).validate()
        captured.append(session.style_difference(p).captured())
        got = session.carried_gap_shares(p)  # None where a joint the gait features need is absent
        shares = [v for v in (got or {}).values() if v is not None]
        median.append(float(np.median(shares)) if shares else None)
    return StyleCurve(tuple(int(k) for k in ks), tuple(captured), tuple(median), base)


def scene_of(demo: Any) -> DemoScene:
    """The :class:`DemoScene` of a guided demo (:class:`motionviewer.demos.Demo`) or a preset
    (:class:`motionviewer.demos.presets.Preset`): its parameters over the defaults, the view and
    inspector settings it asks for over theirs.

    Raises
    ------
    ParameterError
        If the demo's parameters are invalid.
    """
    params = demo.params if isinstance(demo.params, Params) else Params.from_dict(demo.params, demo.name)
    highlight = getattr(demo, "highlight", None)
    options = dict(getattr(demo, "options", {}) or {})
    inspector = InspectorState()
    if highlight in ("component", "sparsity"):  # both texts talk about the joints lit on skeleton A
        inspector = InspectorState(enabled=True, clip="a", level=1, component=options.get("component"))
    text = getattr(demo, "text", None) or getattr(demo, "description", "") or ""
    return DemoScene(demo.name, getattr(demo, "title", None) or demo.name, demo.a, demo.b, params,
                     ViewOptions(), inspector, highlight, text, demo)


# -- the model -------------------------------------------------------------------------------
class ViewerModel:
    """The viewer's state: two clips, their Session, the parameters, the result, view settings.

    Parameters
    ----------
    params : Params, optional
        Starting parameters (the table's defaults).
    submit : callable, optional
        ``submit(fn, params)`` runs ``fn()`` (a decomposition) somewhere and then calls
        :meth:`decomposed` (or :meth:`decomposition_failed`); by default ``fn`` runs at once.
    cancel : callable, optional
        Drops a decomposition that was submitted and not yet done.
    user_mapping : dict, optional
        Joint-mapping overrides for every clip opened.
    background : callable, optional
        ``background(fn)`` runs ``fn()`` (the style panel's k plot) off the caller's thread and
        hands its value to :meth:`style_curve_done`; by default ``fn`` runs at once.
    """

    def __init__(self, params: Params | None = None, submit: Callable | None = None,
                 cancel: Callable | None = None, user_mapping: dict | None = None,
                 background: Callable | None = None) -> None:
        self.params: Params = (params or Params()).validate()
        self.motions: dict = {"a": None, "b": None}
        self.specs: dict = {"a": None, "b": None}
        self.session: Session | None = None
        self.prepared: Prepared | None = None
        self.result: Result | None = None
        self.options = ViewOptions()
        self.inspector = InspectorState()
        self.scene: DemoScene | None = None
        self.user_mapping = user_mapping
        #: the user's own alpha in blend mode, given back when an exchange is left
        self.blend_alpha: float = self.params.alpha if self.params.mode == "blend" else 0.5
        self._submit = submit
        self._cancel = cancel or (lambda: None)
        #: the k plot: the window's second worker (``background``), its curves per pair and
        #: settings (emptied for a new pair), and the curve last shown
        self.background = background
        self._curves: dict = {}
        self._curve_wanted: Params | None = None
        self.curve: StyleCurve | None = None
        self._pending: Params | None = None
        self._reset_synth_camera = True
        self._listeners: list = []
        #: parameter history for undo/redo (older first), and the gesture of the last change
        self._undo: list = []
        self._redo: list = []
        self._last_edit: Any = None

    # -- events ------------------------------------------------------------------------------
    # overloads: a callback for one kind of event is typed for that kind (mypy checks its use)
    @overload
    def subscribe(self, callback: Callable[[_E], object], kind: type[_E], /) -> None: ...

    @overload
    def subscribe(self, callback: Callable[[Event], object], *kinds: type) -> None: ...

    def subscribe(self, callback: Callable[[Any], object], *kinds: type) -> None:
        """Call ``callback(event)`` for every event (or only those of ``kinds``)."""
        self._listeners.append((callback, kinds))

    def _emit(self, event: Event) -> None:
        for callback, kinds in list(self._listeners):
            if not kinds or isinstance(event, kinds):
                callback(event)

    def fail(self, title: str, text: str) -> bool:
        """Emit :class:`Failed`; returns False (for ``return model.fail(...)``)."""
        log.warning("%s: %s", title, text)
        self._emit(Failed(title, text))
        return False

    # -- the pair ----------------------------------------------------------------------------
    def set_pair(self, ma: Motion, mb: Motion, session: Session, prepared: Prepared,
                 params: Params | None = None, specs: Mapping | None = None) -> None:
        """Show a pair prepared by :func:`prepare_pair` and synthesise it.

        All three cameras reset: the synthesised view's too, when its first result arrives.
        """
        self._cancel()
        params = (params or self.params).validate()
        self.session, self.prepared = session, prepared
        self.motions = {"a": ma, "b": mb}
        self.specs = dict(specs or {"a": ma.source or ma.name, "b": mb.source or mb.name})
        self.result = None
        self._curves, self._curve_wanted = {}, None
        self._reset_synth_camera = True
        stages = invalidated(self.params, params) | {"prepare", "decompose", "blend", "alpha"}
        self._set(params)
        self._emit(PairOpened(prepared, (ma.name, mb.name), dict(self.specs)))
        self._emit(CamerasReset(VIEW_NAMES))
        self._emit(ParamsChanged(self.params, frozenset(stages)))
        self.request_synthesis()

    def open_pair(self, a: Any, b: Any, params: Params | None = None) -> bool:
        """Open two clips (paths, ``demo:``/dataset names or Motions) in this thread (scripts, tests)."""
        from motionviewer.sources import open_motion

        try:
            ma = a if isinstance(a, Motion) else open_motion(a)
            mb = b if isinstance(b, Motion) else open_motion(b)
            p = (params or self.params).validate()
            session, prepared = prepare_pair(ma, mb, p, self.user_mapping)
        except MotionViewerError as exc:
            return self.fail("Cannot open clips", str(exc))
        self.set_pair(ma, mb, session, prepared, p, {"a": _spec(a, ma), "b": _spec(b, mb)})
        return True

    # -- parameters --------------------------------------------------------------------------
    def _set(self, params: Params) -> None:
        self.params = params
        if params.mode == "blend":
            self.blend_alpha = params.alpha

    def changes_for(self, changes: Mapping[str, Any]) -> dict:
        """The user's ``changes`` with the rules applied: an exchange swaps the basic motion
        (alpha 1) unless alpha is given; leaving it gives the user's blend alpha back; fewer basic
        motions bring the exchanged one down with them, and carry all of the new ones (a carry
        naming a basic motion above ``levels`` is invalid, and one of fewer would drop the rest)."""
        out = exchange_alpha(self.params.mode, changes)
        if out.get("mode") == "blend" and self.params.mode == "exchange" and "alpha" not in changes:
            out["alpha"] = self.blend_alpha
        if "levels" in out and "level" not in out and self.params.level > out["levels"]:
            out["level"] = max(1, out["levels"])
        if "levels" in out and "carry" not in out and out["levels"] != self.params.levels:
            out["carry"] = "all"
        return out

    def update(self, params: Params | None = None, *, record: bool = True, edit: Any = None,
               **changes: Any) -> bool:
        """Apply a whole Params or field changes (validated once); re-run what they invalidate.

        Every edit is one step of Edit > Undo (``record=False`` for undo and redo themselves).
        ``edit`` names the user's gesture a change belongs to: successive changes with the same
        ``edit`` (not None) are one step, such as the values of one drag of a slider or a spin
        box's steps without a pause (the widgets give the ids: gui/controls.py); a change with
        ``edit=None`` (a typed value, a menu, a script) is a step of its own. (Merging every run
        of changes of one field, as before, made alpha 0.2, a pause, then 0.8 one step.)
        Returns False (after :class:`Failed`) when a value is impossible; nothing changes then.
        """
        try:
            new = (params if params is not None else self.params.replace(**self.changes_for(changes))).validate()
            stages = invalidated(self.params, new)
            prepared: Prepared | None
            if self.session is not None and "prepare" in stages:
                prepared = self.session.prepared(new)
            else:
                prepared = self.prepared
        except (MotionViewerError, TypeError) as exc:
            self._emit(ParamsChanged(self.params, frozenset()))  # widgets go back to the kept values
            return self.fail("Impossible parameter", str(exc))
        except FALLBACK_ERRORS as exc:
            self._emit(ParamsChanged(self.params, frozenset()))
            return self.fail("Cannot align the clips", str(exc))
        old = self.params
        self._set(new)
        if record and new != old:
            self._remember(old, edit)
        if prepared is not self.prepared and prepared is not None:
            self.prepared = prepared
            self._emit(AlignmentChanged(prepared))
        self._emit(ParamsChanged(new, stages))
        if stages:
            self.request_synthesis()
        return True

    def reset_params(self) -> bool:
        """Every parameter back to the table's default (one step of undo)."""
        return self.update(Params())

    # -- undo and redo -----------------------------------------------------------------------
    def _remember(self, old: Params, edit: Any) -> None:
        # one gesture is one step: the value before its first change is what undo goes back to
        if not (self._undo and edit is not None and edit == self._last_edit):
            self._undo.append(old)
        self._last_edit = edit
        self._redo.clear()
        self._history_changed()

    def _history_changed(self) -> None:
        self._emit(HistoryChanged(bool(self._undo), bool(self._redo)))

    @property
    def can_undo(self) -> bool:
        return bool(self._undo)

    @property
    def can_redo(self) -> bool:
        return bool(self._redo)

    def undo(self) -> bool:
        """Go back to the parameters before the last change (False when there is none)."""
        return self._step(self._undo, self._redo)

    def redo(self) -> bool:
        """Re-apply the last change undone (False when there is none)."""
        return self._step(self._redo, self._undo)

    def _step(self, source: list, target: list) -> bool:
        if not source:
            return False
        params = source.pop()
        target.append(self.params)
        self._last_edit = None  # the next change is a step of its own
        ok = self.update(params, record=False)
        self._history_changed()
        return ok

    # -- synthesis ---------------------------------------------------------------------------
    def request_synthesis(self) -> None:
        """Synthesise now if the decomposition is cached, else submit the decomposition first."""
        if self.session is None:
            return
        params, session = self.params, self.session
        try:
            cached = session.has_decomposition(params)
        except MotionViewerError as exc:
            self.fail("Cannot synthesise", str(exc))
            return
        if cached:
            self._cancel()  # an older k/f still running must not overwrite this
            self._pending = None
            self._synthesize(params)
            return
        self._pending = params
        self._emit(DecompositionStarted(params))
        job = lambda: session.decompose(params)  # noqa: E731 - handed to a thread
        if self._submit is None:
            try:
                job()
            except (MotionViewerError,) + FALLBACK_ERRORS as exc:
                self.decomposition_failed(str(exc))
                return
            self.decomposed(params)
        else:
            self._submit(job, params)

    def decomposed(self, params: Params | None = None) -> bool:
        """A submitted decomposition finished: synthesise if it is still what the user wants."""
        wanted = self._pending
        if wanted is None or self.session is None or (params is not None and params != wanted):
            return False
        if wanted != self.params:  # the user moved on while it ran; the newer request follows
            return False
        self._pending = None
        return self._synthesize(wanted)

    def decomposition_failed(self, message: str) -> None:
        self._pending = None
        self.fail("Decomposition failed", message)

    def _synthesize(self, params: Params) -> bool:
        if self.session is None:
            return False
        try:
            result = self.session.synthesize(params)
        except (MotionViewerError,) + FALLBACK_ERRORS as exc:
            return self.fail("Cannot synthesise", str(exc))
        new_bm = self.result is None or result.basic_motions is not self.result.basic_motions
        self.result = result
        reset, self._reset_synth_camera = self._reset_synth_camera, False
        if new_bm:
            self._clamp_inspector(len(result.basic_motions[0].levels))
        self._emit(ResultReady(result, caption(params), reset, new_bm))
        self.request_style_curve()
        return True

    # -- the style panel ---------------------------------------------------------------------
    def set_carry(self, level: int, on: bool) -> bool:
        """Carry basic motion ``level`` (1-based) in the blend or not: one step of undo of its own
        (a tick is an edit, not a drag: two ticks are two steps). False in exchange mode (it
        carries ``level`` alone) or for an impossible level (after :class:`Failed`)."""
        if self.params.mode == "exchange":
            return self.fail("Cannot change the carried basic motions",
                             "exchange mode carries the exchanged basic motion alone; switch to blend mode")
        carried = set(self.params.carried)
        carried = carried | {int(level)} if on else carried - {int(level)}
        # no edit id: each tick is its own step of undo (update merges only changes of one edit)
        return self.update(carry=",".join(map(str, sorted(carried))) or "none")

    def style_basic_motions(self) -> Any:
        """The style's basic motions of the shown result (the difference synthesis's
        :class:`~motionviewer.core.decomposition.BasicMotions`, over A's frames), or None."""
        r = self.result
        if r is None or self.session is None or r.params.synthesis != "difference":
            return None
        return self.session.style_difference(r.params).basic_motions  # cached: it made the result

    def request_style_curve(self) -> None:
        """Show the k plot of the shown result's pair and settings: at once when cached, else
        computed by ``background`` (:func:`style_curve`); :class:`StyleCurveReady` either way."""
        r, session = self.result, self.session
        if r is None or session is None or r.params.synthesis != "difference":
            self._curve_wanted = None
            if self.curve is not None:
                self.curve = None
                self._emit(StyleCurveReady(None))
            return
        key = curve_key(r.params)
        if key in self._curves:
            self._curve_wanted = None
            if self.curve is not self._curves[key]:
                self.curve = self._curves[key]
                self._emit(StyleCurveReady(self.curve))
            return
        if key == self._curve_wanted:
            return  # already on its way
        self._curve_wanted = key
        if self.curve is not None:  # another pair's or f's curve must not stand for this one meanwhile
            self.curve = None
            self._emit(StyleCurveReady(None))
        job = lambda: (session, style_curve(session, key))  # noqa: E731 - handed to a thread
        if self.background is None:
            try:
                self.style_curve_done(job())
            except (MotionViewerError,) + FALLBACK_ERRORS as exc:
                self.style_curve_failed(str(exc))
        else:
            self.background(job)

    def style_curve_done(self, made: tuple) -> None:
        """A k plot computed, ``(session, curve)``: kept for its pair and settings, shown if they
        are still the shown ones (one of a pair closed since is dropped)."""
        session, curve = made
        if session is not self.session:
            return
        self._curves[curve.key] = curve
        if curve.key == self._curve_wanted:
            self._curve_wanted = None
            self.curve = curve
            self._emit(StyleCurveReady(curve))

    def style_curve_failed(self, message: str) -> None:
        """The k plot could not be made: said in the log (the plot is an aid; the result stands)."""
        self._curve_wanted = None
        log.warning("the style panel's k plot: %s", message)

    @property
    def busy(self) -> bool:
        """A decomposition is running for the current parameters."""
        return self._pending is not None

    # -- frames ------------------------------------------------------------------------------
    @property
    def n_frames(self) -> int:
        return 0 if self.prepared is None else self.prepared.a.n_frames

    def matched_frames(self) -> np.ndarray | None:
        """:func:`matched_index` of the current alignment (cached per alignment), or None."""
        if self.prepared is None:
            return None
        al = self.prepared.alignment
        if getattr(self, "_matched_for", None) is not al:
            self._matched_for, self._matched = al, matched_index(al.path, self.prepared.a.n_frames)
        return self._matched

    def matched_frame(self, frame: int) -> int:
        """B's own frame matched to A's ``frame`` by the DTW path (``frame`` without a pair)."""
        match = self.matched_frames()
        if match is None or len(match) == 0:
            return int(frame)
        return int(match[min(max(int(frame), 0), len(match) - 1)])

    def inspector_frame(self, frame: int) -> int:
        """Where the inspector's cursor goes at A's ``frame``: B's matched frame when it shows B."""
        return self.matched_frame(frame) if self.inspector.clip == "b" else int(frame)

    def weight_frames(self, clip: str | None = None) -> np.ndarray:
        """x of the inspector's weight curves, shape (F1,): A's frames, or B's own matched frames
        (B is decomposed in A's timing; each of those frames is one of B's)."""
        clip = self.inspector.clip if clip is None else clip
        n = self.n_frames
        match = self.matched_frames()
        if clip == "b" and match is not None:
            return match.astype(float)
        return np.arange(n, dtype=float)

    # -- view settings, cameras, inspector ---------------------------------------------------
    def set_options(self, **changes: Any) -> None:
        """Change view options (fields of :class:`ViewOptions`); :class:`OptionsChanged` if any did."""
        self.replace_options(dataclasses.replace(self.options, **changes))

    def set_layer(self, name: str, **changes: Any) -> bool:
        """Show/hide, fade or colour one skeleton of the layer list (``visible``, ``opacity`` in
        [0, 1], ``color`` (r, g, b) 0-255 or None for the side colours); a ghost's ``visible`` is
        View > Ghost of A/B. Returns False (after :class:`Failed`) for an impossible value."""
        try:
            new = self.options.with_layer(name, **changes)
        except (MotionViewerError, TypeError) as exc:
            return self.fail("Impossible layer setting", str(exc))
        self.replace_options(new)
        return True

    def reset_layer(self, name: str) -> None:
        """Layer ``name`` back to its default opacity and colour (its visibility stays)."""
        d = default_layer(name)
        self.set_layer(name, opacity=d.opacity, color=d.color)

    def replace_options(self, new: ViewOptions) -> None:
        """Take ``new`` view options whole (restored settings); :class:`OptionsChanged` if they differ."""
        if new != self.options:
            self.options = new
            self._emit(OptionsChanged(new))

    def joint_distances_mm(self, which: str) -> np.ndarray | None:
        """Distance of each of the result's joints from clip ``which``'s (``"a"``, or ``"b"`` in A's
        timing) at every frame, shape (F1, N), in millimetres; the root's ground position is
        taken off both, as for ``distance_to_a_mm``, so that the poses are compared. None without
        a result."""
        if self.result is None or which not in ("a", "b"):
            return None
        prep = self.result.prepared
        other = prep.a.positions if which == "a" else prep.b_warped.positions
        out = self.result.motion.positions
        n = min(len(out), len(other))
        ground = lambda p: p[:n] - np.concatenate([p[:n, :1, :1], np.zeros((n, 1, 1)), p[:n, :1, 2:]], axis=2)  # noqa: E731
        return np.linalg.norm(ground(out) - ground(other), axis=-1) * 1000.0

    def distance_colouring(self) -> tuple | None:
        """What the result's distance colouring draws: ``(which, distances, (0, top), step)`` with
        ``distances`` of :meth:`joint_distances_mm` and the colour bar's range and tick step of
        :func:`nice_ceiling` (mm); None when it is off or there is no result."""
        which = self.options.distance_from
        d = self.joint_distances_mm(which) if which else None
        if d is None:
            return None
        top, step = nice_ceiling(d)
        return which, d, (0.0, top), step

    def camera_followers(self, moved: str) -> tuple:
        """The viewports that take the camera of ``moved`` (all the others when linked)."""
        return tuple(n for n in VIEW_NAMES if n != moved) if self.options.link else ()

    def reset_cameras(self) -> None:
        self._emit(CamerasReset(VIEW_NAMES))

    def camera_preset(self, kind: str) -> None:
        """A side, front or top view in every viewport (View menu; keys 3, 1 and 7 as in Blender)."""
        if kind not in ("side", "front", "top"):
            raise ValueError(f"camera preset must be side, front or top, got {kind!r}")
        self._emit(CameraPreset(kind, VIEW_NAMES))

    def set_inspector(self, **changes: Any) -> None:
        new = dataclasses.replace(self.inspector, **changes)
        if new != self.inspector:
            self.inspector = new
            self._emit(InspectorChanged(new))

    def _clamp_inspector(self, n_levels: int) -> None:
        if self.inspector.level > n_levels:
            self.set_inspector(level=n_levels)

    # -- demos -------------------------------------------------------------------------------
    def needs_pair(self, scene: DemoScene) -> bool:
        """True when ``scene`` names clips other than the ones open."""
        return bool(scene.a and scene.b) and (scene.a, scene.b) != (self.specs["a"], self.specs["b"])

    def apply_scene(self, scene: DemoScene, measure: bool = True) -> bool:
        """Apply a demo scene to the open pair (open its clips first when :meth:`needs_pair`).

        Every parameter, view setting and inspector setting the scene does not set goes back to
        its default, and the cameras reset.
        """
        if self.needs_pair(scene):
            return self.fail("Cannot apply demo", f"open {scene.a} and {scene.b} first")
        if not self.update(scene.params):
            return False
        self.blend_alpha = scene.params.alpha if scene.params.mode == "blend" else Params().alpha
        if self.options != scene.options:
            self.options = scene.options
            self._emit(OptionsChanged(scene.options))
        self.inspector = scene.inspector
        self._emit(InspectorChanged(scene.inspector))
        self._reset_synth_camera = self.result is None
        self._emit(CamerasReset(VIEW_NAMES))
        text = self._measured_text(scene) if measure else scene.text
        self.scene = dataclasses.replace(scene, text=text)
        self._emit(DemoApplied(self.scene))
        return True

    def _measured_text(self, scene: DemoScene) -> str:
        from motionviewer.demos import DEMOS, explain

        if not any(d is scene.demo for d in DEMOS):
            return scene.text
        try:
            return explain(scene.name, session=self.session)[1]
        except (MotionViewerError, KeyError, IndexError, ValueError) as exc:
            log.warning("demo %s: could not measure its numbers: %s", scene.name, exc)
            return scene.text


def _spec(spec: Any, motion: Motion) -> str | None:
    import os

    return motion.source if not isinstance(spec, (str, os.PathLike)) else os.fspath(spec)
