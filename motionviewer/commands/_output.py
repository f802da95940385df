"""Output options shared by the commands that write motions (synth, convert, decompose, demo --bvh).

One default everywhere, the viewer's export included: metres, Y up, facing +Z, BVH rotations
only (see :mod:`motionviewer.core.io.axes`).
"""

from __future__ import annotations

import os
import sys
from typing import TYPE_CHECKING, Any, TextIO

from motionviewer.core.io.axes import DEFAULT_FORWARD, DEFAULT_UNIT, DEFAULT_UP

if TYPE_CHECKING:  # for annotations only (imported where used, to keep start-up short)
    import argparse
    from motionviewer.core.motion import Motion

__all__ = ["add_output_options", "output_kwargs", "report_fixed_length", "frame_given", "printable"]


def add_output_options(p: argparse.ArgumentParser, *, bvh: bool = True) -> None:
    """Add ``--unit``, ``--up``, ``--forward`` (and the BVH options ``--stretch``, ``--order``) to ``p``."""
    g = p.add_argument_group("output file (defaults: metres, Y up, facing +Z, as Blender, glTF and engines expect)")
    g.add_argument("--unit", choices=["m", "cm", "mm"], default=None,
                   help=f"length unit of the file (default {DEFAULT_UNIT}; npz/CSV record it and read back in metres)")
    g.add_argument("--up", choices=["y", "z"], default=None, help=f"up axis of the file (default {DEFAULT_UP})")
    g.add_argument("--forward", choices=["+z", "-z", "+x", "-x", "+y", "-y"], default=None,
                   help=f"axis the figure faces in the file (default {DEFAULT_FORWARD}, or -y with --up z, "
                        "Blender's front view)")
    if bvh:
        g.add_argument("--stretch", action="store_true",
                       help="BVH/glTF: also write per-joint position channels where a bone's length drifts (exact "
                            "positions; pybvh and some other readers refuse such files). Default: rotations "
                            "only, bones at their median length, the position error this costs reported")
        g.add_argument("--order", default="ZXY", choices=["ZXY", "ZYX"], help="BVH rotation channel order (default ZXY)")


def frame_given(args: argparse.Namespace) -> bool:
    """Whether any of ``--unit``, ``--up``, ``--forward`` was given (a BVH copied as it is keeps its
    own unit and axes unless one is)."""
    return any(getattr(args, k, None) is not None for k in ("unit", "up", "forward"))


def output_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    """The keyword arguments of :func:`~motionviewer.core.io.export.save_motion` from parsed options."""
    up = getattr(args, "up", None) or DEFAULT_UP
    forward = getattr(args, "forward", None) or ("-y" if up == "z" else DEFAULT_FORWARD)
    out = {"unit": getattr(args, "unit", None) or DEFAULT_UNIT, "up": up, "forward": forward}
    if hasattr(args, "stretch"):
        out.update(stretch=bool(args.stretch), order=args.order)
    return out


def report_fixed_length(motion: Motion, path: str | os.PathLike[str], stretch: bool,
                        out: TextIO | None = None) -> dict[str, Any] | None:
    """For a rotations-only BVH or glTF, the position error fixing the bone lengths costs (and say it on
    stderr when it is over 0.01 mm, with how to avoid it); ``None`` for other files."""
    import os

    if stretch or os.path.splitext(os.fspath(path))[1].lower() not in (".bvh", ".glb"):
        return None
    from motionviewer.core.io.bvh_export import fixed_length_error

    err = fixed_length_error(motion)
    if err["max_mm"] > 0.01:
        print(f"note: {path}: rotations only, bones at their median length: joints up to {err['max_mm']:.2f} mm "
              f"from the motion (RMS {err['rms_mm']:.2f} mm, worst at {err['joint']}); --stretch keeps them exact",
              file=out or sys.stderr)
    return err


def printable(text: object) -> str:
    """``text`` with control characters (terminal escape codes, newlines) shown as ``\\x1b``-style
    escapes: names from files (glTF nodes, CSV headers, layouts) reach the terminal this way, so
    a file cannot clear the screen or retitle the window, and an error stays one line."""
    text = str(text)
    if text.isprintable():
        return text
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)
