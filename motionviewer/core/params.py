"""The method's parameters: one table, and :class:`Params` made from it.

Every parameter is one :class:`Spec` row of :data:`TABLE` (scikit-learn's
``_parameter_constraints`` is the model): its name, type, default, range or choices, help text,
the stage a change invalidates, and how it is shown on the command line and in the viewer's
panel. Everything else is made from the table: :class:`Params` and its validation, the CLI options
(:mod:`motionviewer.commands._params`), the panel's widgets and ranges
(:mod:`motionviewer.gui.controls`), presets and demos (checked by :meth:`Params.from_dict`) and
the JSON sidecars (:meth:`Params.as_record` / :meth:`Params.from_record`). To add a parameter or
change a default, edit its row here, once.

Basic-motion levels are counted from 1 everywhere a person reads or writes them: ``level = 1``
is the first (largest) basic motion, ``level = levels`` the last; on the CLI (``--level``), in
the panel, in captions, JSON and error messages. Only the method's code takes a 0-based index,
:attr:`Params.level_index`. Sidecars written before this convention (no ``level_base`` key)
held a 0-based level; :meth:`Params.from_record` reads them as they were meant.

The table lives in ``core`` because :class:`~motionviewer.core.pipeline.Session` needs
:class:`Params` and core may import nothing outside core; :mod:`motionviewer.params` re-exports it
as the public home.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Iterable, Mapping

from motionviewer.core.errors import ParameterError, check_range

__all__ = ["Spec", "TABLE", "SPECS", "STAGES", "Params", "PARAM_RANGES", "stage_of", "invalidated", "solver_used",
           "exchange_alpha", "LEVEL_BASE", "parse_carry"]

#: stages of the method in order; a change of a parameter re-runs its stage and every later one
STAGES = ("prepare", "decompose", "blend", "alpha")

#: the first basic motion's number in every user-facing place (see the module docstring)
LEVEL_BASE = 1


@dataclass(frozen=True)
class Spec:
    """One parameter.

    Attributes
    ----------
    name : str
        The :class:`Params` field.
    type : {float, int, str, bool}
    default : object
    help : str
        One line for the CLI help and the panel's tooltip.
    stage : {"prepare", "decompose", "blend", "alpha"}
        What a change of it invalidates (see :data:`STAGES`).
    low, high : float or None
        Inclusive range of a number (``high`` of ``level`` is ``levels``, checked in
        :meth:`Params.validate`).
    choices : tuple of str or None
        Allowed values of a string.
    labels : tuple of str or None
        Panel text of each choice (the choices themselves when None).
    optional : bool
        None is allowed (e.g. ``dtw_window``: no window).
    flags : tuple of str
        CLI option strings; empty for a parameter with no option.
    label : str or None
        Panel row label; None keeps it off the panel.
    widget : {"slider", "spin", "combo", "check", None}
    """

    name: str
    type: type
    default: Any
    help: str
    stage: str
    low: float | None = None
    high: float | None = None
    choices: tuple | None = None
    labels: tuple | None = None
    optional: bool = False
    flags: tuple = ()
    label: str | None = None
    widget: str | None = None

    def range_text(self) -> str:
        """``"1-100"``, ``"0-1"``, or the choices joined by ``|``."""
        if self.choices is not None:
            return "|".join(self.choices)
        if self.low is None:
            return ""
        return f"{self.low:g}-{self.high:g}" if self.high is not None else f">= {self.low:g}"

    def check(self, value: Any, high: float | None = None) -> Any:
        """``value`` coerced to this parameter's type, or :class:`ParameterError` naming the range."""
        if value is None and self.optional:
            return None
        if self.choices is not None:
            if value not in self.choices:
                raise ParameterError(f"{self.name} must be one of {', '.join(self.choices)}, got {value!r}")
            return value
        if self.type is str:
            if not isinstance(value, str):
                raise ParameterError(f"{self.name} must be text, got {value!r}")
            return value
        if self.type is bool:
            if not isinstance(value, bool) and type(value).__name__ != "bool_":
                raise ParameterError(f"{self.name} must be true or false, got {value!r}")
            return bool(value)
        return check_range(self.name, value, self.low, self.high if high is None else high,
                           integer=self.type is int)


# The choices are written out rather than imported from the modules that define them
# (synthesis.MODES, decomposition.SOLVERS, dtw.FEATURES, skeleton.CANONICAL_JOINTS...): importing
# those pulls in scipy and costs 0.5-0.7 s on every ``motionviewer --help``, since the CLI builds
# its options from this table. tests/core/test_params.py checks that the two agree.
_MODES = ("blend", "exchange")
_READINGS = ("consistent", "literal")
_SYNTHESES = ("difference", "interpolate", "paper")
_FEET = ("lock", "floor", "off")
THRESHOLDINGS = ("joint", "entry")
WEIGHTS = ("signed", "nonneg")
SOLVERS = ("auto", "exact", "iht")
STEPS = ("adaptive", "fixed")
INITS = ("best", "greedy", "greedy-dense")
DTW_FEATURES = ("height", "height+velocity", "feet", "feet-z", "position", "pose")
EXACT_MAX_K = 12
_CANONICAL = ("hips", "spine", "neck", "head", "l_shoulder", "l_elbow", "l_wrist", "l_hand", "r_shoulder",
              "r_elbow", "r_wrist", "r_hand", "l_hip", "l_knee", "l_ankle", "l_toe", "r_hip", "r_knee", "r_ankle",
              "r_toe")

#: every parameter of the method, in the order the CLI and the panel list them
TABLE: tuple[Spec, ...] = (
    Spec("mode", str, "blend", "components blend (eq. 5) or basic-motion exchange (eq. 7)", "blend",
         choices=_MODES, labels=("components blend", "basic-motion exchange"), flags=("--mode",),
         label="mode", widget="combo"),
    Spec("alpha", float, 0.5, "blend amount: 0 is clip A, 1 clip B's style in A's timing (in exchange mode: "
         "how far the chosen basic motion moves; 1 in exchange mode unless given)", "alpha", 0.0, 1.0,
         flags=("--alpha",), label="alpha", widget="slider"),
    Spec("k", int, 4, "sparse components per basic motion (groups of bones moving together; re-runs the decomposition)", "decompose", 1, 100,
         flags=("-k",), label="k (components)", widget="spin"),
    Spec("f", float, 0.4, "sparsity: the fraction of the bones each component may move (re-runs the decomposition)", "decompose", 0.0, 1.0, flags=("-f",),
         label="f (sparsity)", widget="slider"),
    Spec("levels", int, 7, "number of basic motions m: the style is split into this many, each a decomposition of what the previous ones left", "decompose", 1, 10,
         flags=("--levels", "-m"), label="m (basic motions)", widget="spin"),
    Spec("level", int, 1, "the basic motion exchanged in exchange mode, 1 (the first, largest) to --levels",
         "blend", 1, 10, flags=("--level",), label="exchanged motion", widget="spin"),
    Spec("reading", str, "consistent", "reading of eq. 5: B's components in A's basis, or Kc2 = U2 S2",
         "blend", choices=_READINGS, labels=("consistent (B in A's basis)", "literal (Kc2 = U2 S2)"),
         flags=("--reading",), label="reading", widget="combo"),
    Spec("synthesis", str, "difference", "difference: the style is the sparse basic motions of B's difference "
         "from A (bones, pelvis height and stride), A plus alpha times the carried ones (the default, see "
         "docs/method.md); interpolate: A's bones turned toward warped B's by alpha, never reading the "
         "decomposition (the baseline); paper: the paper's reconstruction-only synthesis", "blend",
         choices=_SYNTHESES, labels=("style's basic motions (difference)", "bones toward B (interpolate, baseline)",
                                     "reconstruction (the paper's)"),
         flags=("--synthesis",), label="synthesis", widget="combo"),
    Spec("carry", str, "all", "the basic motions of the style the result carries in blend mode: all, none, or "
         "numbers like 1,3 (difference synthesis; exchange mode carries --level alone)", "blend",
         flags=("--carry",)),
    Spec("feet", str, "lock", "lock: plant the feet (the default): every frame a foot is on or within 3 cm of the "
         "floor it is held still (the share 1 - alpha of A's own foot motion kept, so alpha = 0 is A) and the legs "
         "are solved by IK, the correction faded over the swing; floor: only keep feet out of the floor; off: as "
         "the blend leaves them", "blend",
         choices=_FEET, labels=("planted (IK)", "kept out of the floor", "as blended"), flags=("--feet",),
         label="feet", widget="combo"),
    Spec("thresholding", str, "joint", "threshold whole joint groups or single entries", "decompose",
         choices=THRESHOLDINGS, labels=("whole joints", "single entries"), flags=("--thresholding",),
         label="thresholding", widget="combo"),
    Spec("weights", str, "signed", "weight projection", "decompose", choices=WEIGHTS,
         labels=("signed", "non-negative (SPLOCS)"), flags=("--weights",), label="weights", widget="combo"),
    Spec("solver", str, "auto", f"component update: exact best-subset step (k <= {EXACT_MAX_K}) or the paper's "
         "IHT; auto takes exact where it can", "decompose", choices=SOLVERS,
         labels=(f"exact where k <= {EXACT_MAX_K}", "exact (best subsets)", "IHT (the paper's)"),
         flags=("--solver",), label="solver", widget="combo"),
    Spec("step", str, "adaptive", "IHT step", "decompose", choices=STEPS, flags=("--step",)),
    Spec("init", str, "best", "decomposition initialisation", "decompose", choices=INITS, flags=("--init",)),
    Spec("dtw_joint", str, "l_ankle", "canonical joint DTW aligns on", "prepare", choices=_CANONICAL,
         flags=("--dtw-joint",)),
    Spec("dtw_feature", str, "feet-z", "signal DTW aligns (feet-z: both ankle heights, each standardised over its clip, "
         "so two styles align on the stride's phase, not its height; feet: the raw heights; pose: every joint, reduced "
         "to 12 principal axes; height: the paper's left ankle)", "prepare", choices=DTW_FEATURES,
         flags=("--dtw-feature",)),
    Spec("dtw_window", int, None, "Sakoe-Chiba window half-width in frames", "prepare", 1, 100000,
         optional=True, flags=("--dtw-window",)),
    Spec("dtw_open", bool, True, "open begin and end: B's first and last matched frames are free", "prepare",
         flags=("--dtw-open",), label="open DTW ends", widget="check"),
    Spec("max_iter", int, 300, "decomposition iteration cap", "decompose", 1, 10000, flags=("--max-iter",)),
    Spec("tol", float, 1e-5, "relative energy change to stop the decomposition at", "decompose", 0.0, 0.1,
         flags=("--tol",)),
    Spec("fps", float, 30.0, "working frame rate (30 as in the paper)", "prepare", 1.0, 240.0),
)

#: the table by name
SPECS: dict[str, Spec] = {s.name: s for s in TABLE}

#: documented ranges of the numeric parameters (inclusive), from the table
PARAM_RANGES = {s.name: (s.low, s.high) for s in TABLE if s.low is not None and s.name not in ("dtw_window", "level")}


def solver_used(params: Params) -> str:
    """The component update that actually runs for ``params``: ``"exact"`` or ``"iht"``
    (``auto`` takes exact where k <= EXACT_MAX_K, as :func:`motionviewer.core.decomposition.decompose`)."""
    if params.solver == "exact" or (params.solver == "auto" and params.k <= EXACT_MAX_K):
        return "exact"
    return "iht"


def parse_carry(carry: str, levels: int) -> tuple[int, ...]:
    """The carried basic motions (1-based) from ``"all"`` or ``"1,3"``, sorted.

    Raises
    ------
    ParameterError
        For a level outside ``1..levels`` or text that is not a list of levels.
    """
    text = str(carry).strip().lower()
    if text in ("all", ""):
        return tuple(range(1, levels + 1))
    if text == "none":
        return ()
    out = set()
    for part in text.split(","):
        part = part.strip()
        if not part.isdigit():
            raise ParameterError(f"carry must be 'all', 'none' or basic-motion numbers like '1,3', got {carry!r}")
        i = int(part)
        if not 1 <= i <= levels:
            raise ParameterError(f"carry names basic motion {i}, but there are {levels} (--levels {levels}); "
                                 f"basic motions are numbered 1 to {levels}")
        out.add(i)
    return tuple(sorted(out))


def stage_of(name: str) -> str:
    """The stage a change of parameter ``name`` invalidates."""
    return SPECS[name].stage


def invalidated(old: "Params", new: "Params") -> frozenset:
    """The stages that must re-run to go from ``old`` to ``new`` (empty when nothing changed).

    A change of a stage re-runs every later one too; the set names every stage that re-runs.
    """
    changed = [s.stage for s in TABLE if getattr(old, s.name) != getattr(new, s.name)]
    if not changed:
        return frozenset()
    first = min(STAGES.index(st) for st in changed)
    return frozenset(STAGES[first:])


def exchange_alpha(old_mode: str, changes: Mapping[str, Any]) -> dict:
    """The exchange rule, in one place: switching to exchange swaps the basic motion (alpha 1)
    unless ``changes`` sets alpha itself. Returns ``changes`` with that applied."""
    out = dict(changes)
    if out.get("mode") == "exchange" and old_mode != "exchange" and "alpha" not in out:
        out["alpha"] = 1.0
    return out


def _params_doc() -> str:
    lines = ["Every parameter of the method (made from :data:`TABLE`; see the module docstring).", "",
             "Attributes", "----------"]
    for s in TABLE:
        kind = "{" + ", ".join(f'"{c}"' for c in s.choices) + "}" if s.choices and len(s.choices) < 8 else \
            s.type.__name__ + (" or None" if s.optional else "")
        rng = f" in [{s.low:g}, {'levels' if s.name == 'level' else format(s.high, 'g')}]" if s.low is not None else ""
        lines += [f"{s.name} : {kind}{rng}", f"    {s.help} (default {s.default!r}; invalidates {s.stage})."]
    return "\n".join(lines)


def _d(name):
    return dataclasses.field(default=SPECS[name].default)


@dataclass(frozen=True)
class Params:
    __doc__ = _params_doc()

    # one line per row of TABLE, in its order (checked below): written out so that type checkers
    # and editors see the fields; the defaults, ranges and help live in the table only
    mode: str = _d("mode")
    alpha: float = _d("alpha")
    k: int = _d("k")
    f: float = _d("f")
    levels: int = _d("levels")
    level: int = _d("level")
    reading: str = _d("reading")
    synthesis: str = _d("synthesis")
    carry: str = _d("carry")
    feet: str = _d("feet")
    thresholding: str = _d("thresholding")
    weights: str = _d("weights")
    solver: str = _d("solver")
    step: str = _d("step")
    init: str = _d("init")
    dtw_joint: str = _d("dtw_joint")
    dtw_feature: str = _d("dtw_feature")
    dtw_window: int | None = _d("dtw_window")
    dtw_open: bool = _d("dtw_open")
    max_iter: int = _d("max_iter")
    tol: float = _d("tol")
    fps: float = _d("fps")

    def validate(self) -> "Params":
        """Check every field; returns a copy with numbers coerced to their types.

        Raises
        ------
        ParameterError
            Naming the parameter and its allowed range or values; for an impossible ``level``,
            saying to raise ``--levels``.

        Notes
        -----
        A validated Params remembers it (a flag outside the fields), so the stages of a
        :class:`~motionviewer.core.pipeline.Session`, which each call ``validate``, check a
        change once rather than six times.
        """
        if self.__dict__.get("_valid"):
            return self
        changes = {}
        for s in TABLE:
            if s.name != "level":
                changes[s.name] = s.check(getattr(self, s.name))
        levels = changes["levels"]
        level = self.level
        try:
            changes["level"] = SPECS["level"].check(level, high=levels)
        except ParameterError:
            raise ParameterError(
                f"level (the exchanged basic motion) must be in [1, {levels}] with --levels {levels}, got "
                f"{level!r}; raise --levels (m) to at least {level} to exchange that basic motion"
                if isinstance(level, int) and level > levels else
                f"level (the exchanged basic motion, 1 = the first) must be an integer in [1, {levels}], "
                f"got {level!r}") from None
        carried = parse_carry(changes["carry"], levels)
        changes["carry"] = "all" if len(carried) == levels else ",".join(map(str, carried)) or "none"
        if changes["solver"] == "exact" and changes["k"] > EXACT_MAX_K:
            raise ParameterError(f"solver 'exact' needs k <= {EXACT_MAX_K} (it tries every subset of the k "
                                 f"components), got k = {changes['k']}; use solver 'auto' or 'iht'")
        out = dataclasses.replace(self, **changes)
        object.__setattr__(out, "_valid", True)
        return out

    def replace(self, **changes: Any) -> "Params":
        """A copy with some fields changed (not validated; call :meth:`validate`)."""
        return dataclasses.replace(self, **changes)

    def as_dict(self) -> dict:
        """Every field, by name (``Params(**p.as_dict()) == p``)."""
        return dataclasses.asdict(self)

    def as_record(self) -> dict:
        """The fields for a JSON sidecar or the settings, marked with :data:`LEVEL_BASE`."""
        return {**dataclasses.asdict(self), "level_base": LEVEL_BASE}

    @property
    def carried(self) -> tuple[int, ...]:
        """The basic motions (1-based) the result carries: ``level`` alone in exchange mode, else ``carry``."""
        if self.mode == "exchange":
            return (int(self.level),)
        return parse_carry(self.carry, int(self.levels))

    @property
    def level_index(self) -> int:
        """The exchanged basic motion as the method's 0-based index."""
        return int(self.level) - LEVEL_BASE

    # which fields each stage depends on (the Session's cache keys), from the table
    def _key(self, *stages) -> tuple:
        return tuple(getattr(self, s.name) for s in TABLE if s.stage in stages)

    def _prep_key(self) -> tuple:
        return self._key("prepare")

    def _decomp_key(self) -> tuple:
        return self._key("prepare", "decompose")

    def _blend_key(self) -> tuple:
        # the exchanged level does not matter to a blend: one cached blender for every level
        p = self if self.mode == "exchange" else dataclasses.replace(self, level=LEVEL_BASE)
        return p._key("prepare", "decompose", "blend")

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], where: str = "") -> "Params":
        """Validated Params from a mapping of some fields (the rest default).

        Raises
        ------
        ParameterError
            For an unknown name (listing the known ones) or a bad value; prefixed by ``where``.
        """
        prefix = f"{where}: " if where else ""
        unknown = sorted(set(data) - set(SPECS))
        if unknown:
            raise ParameterError(f"{prefix}unknown parameters {', '.join(unknown)}; the parameters are "
                                 f"{', '.join(SPECS)}")
        try:
            return cls(**dict(data)).validate()
        except ParameterError as exc:
            raise ParameterError(f"{prefix}{exc}") from None

    @classmethod
    def from_record(cls, data: Mapping[str, Any], where: str = "") -> "Params":
        """Params from a sidecar's or the settings' ``params`` (see :meth:`as_record`).

        A record with no ``level_base`` was written when levels were counted from 0: its level is
        read as meant (0 -> 1).
        """
        data = dict(data)
        base = data.pop("level_base", 0)
        if base not in (0, 1):
            raise ParameterError(f"{where + ': ' if where else ''}level_base must be 0 or 1, got {base!r}")
        if base == 0 and isinstance(data.get("level"), int):
            data["level"] = data["level"] + 1
        return cls.from_dict(data, where)

    def changed_fields(self) -> dict:
        """The fields that differ from the defaults."""
        return {s.name: getattr(self, s.name) for s in TABLE if getattr(self, s.name) != s.default}


if tuple(f.name for f in dataclasses.fields(Params)) != tuple(SPECS):  # pragma: no cover - an editing slip
    raise RuntimeError("Params' fields must be TABLE's names in TABLE's order")


def names(stage: str | None = None) -> Iterable[str]:
    """Parameter names, of one stage or all."""
    return [s.name for s in TABLE if stage is None or s.stage == stage]
