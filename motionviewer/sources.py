"""Open a motion by file path or by name: ``demo:<style>[?seed=..&speed=..]`` for the built-in
walks, ``<dataset>:<clip>`` (e.g. ``bandai:walk_old_001``, ``cmu142:142_08``) for fetched datasets.

This sits outside :mod:`motionviewer.core` because dataset names reach the per-user cache and the
network fetcher; core stays pure computation on files and arrays.
"""

from __future__ import annotations

import os
import re

from motionviewer.core.errors import MotionFormatError

__all__ = ["open_motion", "is_named"]

_NAME = re.compile(r"^([a-z][a-z0-9_-]*):(?!//)(.+)$", re.IGNORECASE)


def is_named(spec: str) -> bool:
    """True for ``demo:...`` or ``dataset:clip`` (not a Windows drive letter nor a URL)."""
    m = _NAME.match(str(spec))
    return bool(m) and len(m.group(1)) > 1 and not os.path.exists(spec)


def open_motion(spec, **kwargs):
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
            from motionviewer.core.gait import demo_motion

            return demo_motion(spec_s)
        from motionviewer.datasets import open_named

        return open_named(spec_s)
    if not os.path.exists(spec_s):
        raise MotionFormatError("no such file (or demo:/dataset name)", spec_s)
    from motionviewer.core.io import load_motion

    return load_motion(spec_s, **kwargs)
