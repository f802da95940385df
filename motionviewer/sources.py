"""Open a motion by file path or by name: ``demo:<style>[?seed=..&speed=..]`` for the built-in
walks, ``<dataset>:<clip>`` (e.g. ``bandai:walk_old_001``, ``cmu142:142_08``) for fetched datasets.

This sits outside :mod:`motionviewer.core` because dataset names reach the per-user cache and the
network fetcher; core stays pure computation on files and arrays.
"""

from __future__ import annotations

import functools
import os
import re
from dataclasses import replace
from typing import Any
from urllib.parse import parse_qsl

from motionviewer.core.errors import MotionFormatError, ParameterError, check_range
from motionviewer.core.motion import Motion

# The walk generator is imported where a demo: clip is made, not here: it pulls in scipy's
# interpolate/ndimage (0.55 s measured with -X importtime), which opening a BVH file never needs.

__all__ = ["open_motion", "is_named", "parse_demo_spec", "demo_motion"]

_NAME = re.compile(r"^([a-z][a-z0-9_-]*):(?!//)(.+)$", re.IGNORECASE)


def is_named(spec: str) -> bool:
    """True for ``demo:...`` or ``dataset:clip`` (not a Windows drive letter nor a URL)."""
    m = _NAME.match(str(spec))
    return m is not None and len(m.group(1)) > 1 and not os.path.exists(spec)


def open_motion(spec: str | os.PathLike[str], **kwargs: Any) -> Motion:
    """A :class:`~motionviewer.core.motion.Motion` from a path or a name.

    Parameters
    ----------
    spec : str or os.PathLike
        A file path, ``demo:...`` or ``dataset:clip``.
    **kwargs
        Passed to :func:`motionviewer.core.io.load_motion` for files.

    Raises
    ------
    MotionViewerError
        (a subclass) for an unknown name, a missing dataset, or any format error.
    """
    spec_s = os.fspath(spec)
    if is_named(spec_s):
        prefix = spec_s.split(":", 1)[0].lower()
        if prefix == "demo":
            return demo_motion(spec_s)
        from motionviewer.datasets import open_named

        return open_named(spec_s)
    if not os.path.exists(spec_s):
        raise MotionFormatError("no such file (or demo:/dataset name)", spec_s)
    from motionviewer.core.io import load_motion

    return load_motion(spec_s, **kwargs)


def parse_demo_spec(spec: str) -> tuple[str, dict[str, Any]]:
    """Split ``demo:<style>[?key=value&...]`` into the style and the options of :func:`~motionviewer.core.gait.generate`.

    Parameters
    ----------
    spec : str
        E.g. ``"demo:neutral"``, ``"demo:limp-left?seed=3&speed=1.2"``; the ``demo:`` prefix may be
        left out. Keys: ``seed``, ``speed``, ``step_length``, ``noise``, ``duration``, ``fps``.

    Returns
    -------
    style : str
    options : dict
        Validated values (ints for ``seed``, floats otherwise) of the keys given.

    Raises
    ------
    ParameterError
        For an unknown style or key, a repeated key, or a value out of range (naming the allowed
        styles, keys or range).
    """
    from motionviewer.core.gait import OPTION_RANGES, STYLES

    text = str(spec).strip()
    if text.lower().startswith("demo:"):
        text = text[5:]
    style, _, query = text.partition("?")
    style = style.strip().lower()
    if style not in STYLES:
        raise ParameterError(f"unknown demo clip {style!r} in {spec!r}; the styles are {', '.join(STYLES)}")
    options = {}
    if query:
        try:
            pairs = parse_qsl(query, keep_blank_values=True, strict_parsing=True)
        except ValueError:
            raise ParameterError(f"cannot read the options {query!r} of {spec!r}; write "
                                 "key=value pairs joined by '&', e.g. demo:neutral?seed=3&speed=1.2") from None
        for key, value in pairs:
            key = key.strip().lower().replace("-", "_")
            if key not in OPTION_RANGES:
                raise ParameterError(f"unknown demo option {key!r} in {spec!r}; the options are "
                                     + ", ".join(f"{k} in [{lo}, {hi}]" for k, (lo, hi, _) in OPTION_RANGES.items()))
            if key in options:
                raise ParameterError(f"demo option {key!r} is given twice in {spec!r}")
            low, high, integer = OPTION_RANGES[key]
            try:
                number = float(value)
            except ValueError:
                raise ParameterError(f"demo option {key} must be {'an integer' if integer else 'a number'} "
                                     f"in [{low}, {high}], got {value!r}") from None
            if integer and number.is_integer():
                number = int(number)
            options[key] = check_range(key, number, low, high, integer=integer)
    return style, options


@functools.lru_cache(maxsize=16)
def _demo_cached(style, options):
    from motionviewer.core.gait import STYLES, generate
    from motionviewer.core.io import motion_from_bvh

    opts = dict(options)
    bvh = generate(style, **opts)
    name = "demo:" + style
    if opts:
        name += "?" + "&".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in options)
    motion = motion_from_bvh(bvh, name=name, source=name, scale=1.0)
    meta = dict(motion.meta)
    meta.update({"format": "demo", "style": style, "style_description": STYLES[style].description,
                 "options": opts})
    return replace(motion, meta=meta)


def demo_motion(spec: str) -> Motion:
    """The built-in walk named by ``spec`` as a :class:`Motion` (canonical joints, metres, 30 fps).

    Parameters
    ----------
    spec : str
        ``demo:<style>[?seed=..&speed=..&step_length=..&noise=..&duration=..&fps=..]``.

    Returns
    -------
    Motion
        Named ``demo:<style>`` (with its options, in a fixed order); ``meta["style"]`` and
        ``meta["options"]`` record how it was made. Results are cached (the clip is a pure function
        of its name), so opening the same name twice costs nothing.

    Raises
    ------
    ParameterError
        For an unknown style or a bad option (the message lists the styles or the range).
    """
    style, options = parse_demo_spec(spec)
    return _demo_cached(style, tuple(sorted(options.items())))


