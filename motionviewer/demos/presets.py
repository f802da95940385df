"""Parameter presets: two clips and the method's parameters to open them with (``resources/demos.toml``).

``motionviewer demo NAME`` and ``motionviewer view --preset NAME`` open one. Every key besides
``a``, ``b`` and ``description`` is a parameter of :data:`motionviewer.params.TABLE`, checked by
the table's own validation, so a preset can set any parameter and knows every range the CLI
knows (basic-motion levels counted from 1).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from motionviewer.core.errors import MotionViewerError, ParameterError
from motionviewer.params import Params

__all__ = ["Preset", "presets_path", "load_presets"]


@dataclass(frozen=True)
class Preset:
    """Two clips and the parameters to open them with.

    Attributes
    ----------
    name : str
    a, b : str
        Clip names or paths (``demo:neutral``, ``bandai:walk_old_001`` ...); ``a`` sets the timing.
    params : Params
        Validated; the fields the file does not set are the table's defaults.
    description : str
    """

    name: str
    a: str
    b: str
    params: Params = field(default_factory=Params)
    description: str = ""

    def params_dict(self) -> dict:
        """The parameters that differ from the defaults (what the preset sets)."""
        return self.params.changed_fields()

    def __getattr__(self, name):
        # preset.mode, preset.alpha ...: the parameters read as attributes
        if name != "params" and name in Params.__dataclass_fields__:
            return getattr(self.params, name)
        raise AttributeError(name)


def presets_path() -> Path:
    """``demos.toml`` of the project's ``resources/`` folder.

    The folder ships as the package ``motionviewer.resources`` (see pyproject.toml), so it is found
    from an installed wheel and from an editable checkout alike; a plain source tree on
    ``sys.path`` falls back to ``<repo>/resources``.
    """
    try:
        p = Path(str(resources.files("motionviewer.resources").joinpath("demos.toml")))
        if p.is_file():
            return p
    except (ModuleNotFoundError, TypeError):
        pass
    import motionviewer

    return Path(motionviewer.__file__).resolve().parents[1] / "resources" / "demos.toml"


def _read(path: Path) -> dict:
    from motionviewer.core.io.files import load_toml_file

    if not path.exists():
        raise MotionViewerError(f"{path}: demo presets file not found")
    # size-capped, regular files only, nesting bounded (a 100,000-deep table is an error)
    data = load_toml_file(str(path), "demo presets (TOML)", limit=2**20)
    table = data.get("presets")
    if not isinstance(table, dict) or not table:
        raise MotionViewerError(f"{path}: needs [presets.<name>] tables")
    return table


def _entry(path: Path, name: str, entry) -> Preset:
    """One checked :class:`Preset` of :func:`load_presets`'s file."""
    where = f"{path}: preset {name!r}"
    if not name.isprintable():
        raise MotionViewerError(f"{where}: the name holds control characters")
    if not isinstance(entry, dict):
        raise MotionViewerError(f"{where} must be a table")
    entry = dict(entry)
    clips = {key: entry.pop(key, None) for key in ("a", "b")}
    for key, clip in clips.items():
        if not isinstance(clip, str) or not clip.strip():
            raise MotionViewerError(f"{where}: {key} must name a clip, e.g. \"demo:neutral\"")
    description = str(entry.pop("description", ""))
    try:
        params = Params.from_dict(entry, where)
    except ParameterError as exc:
        raise MotionViewerError(f"{exc}; the keys are a, b, description and the parameters") from None
    return Preset(name, clips["a"].strip(), clips["b"].strip(), params, description)


def load_presets(path: str | os.PathLike[str] | None = None,
                 problems: dict[str | None, str] | None = None) -> dict[str, Preset]:
    """Read the demo presets.

    Parameters
    ----------
    path : path, optional
        A TOML file with ``[presets.<name>]`` tables; :func:`presets_path` by default.
    problems : dict, optional
        When given, a broken preset is left out and its error stored under its name (an
        unreadable file under ``None``) instead of raised, so one bad entry (or a bad file) does
        not take the guided demos and the other presets down with it.

    Returns
    -------
    dict of str to Preset
        In file order.

    Raises
    ------
    MotionViewerError
        If the file is missing or invalid, naming the preset and key at fault.
    """
    path = Path(path) if path is not None else presets_path()
    try:
        table = _read(path)
    except MotionViewerError as exc:
        if problems is None:
            raise
        problems[None] = str(exc)
        return {}
    out = {}
    for name, entry in table.items():
        try:
            out[name] = _entry(path, name, entry)
        except MotionViewerError as exc:
            if problems is None:
                raise
            problems[name] = str(exc)
    return out
