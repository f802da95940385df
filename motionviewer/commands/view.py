"""``motionviewer view [A B]``: the desktop viewer (the default command).

With ``--screenshot OUT.png`` it renders the window (or one viewport) at ``--frame N`` and exits
without showing anything on screen; on a machine without a display it starts its own Xvfb.
The method's options are the same as ``synth``'s (``-k``, ``-f``, ``--alpha``, ``--level``
counted from 1, ...: all made from :data:`motionviewer.params.TABLE`), so a command line can move
between the two.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from motionviewer.commands._params import add_method_options

if TYPE_CHECKING:  # for annotations only (imported where used, to keep start-up short)
    import argparse


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("view", help="open the viewer (the default command)",
                       description="Open the viewer on clips A and B (files, demo:<style> or <dataset>:<clip>); "
                       "with no clips, on the paper's demo pair (demo:neutral vs demo:limp-left).")
    p.add_argument("a", nargs="?", help="clip A (its timing and weights drive the result)")
    p.add_argument("b", nargs="?", help="clip B (the style source)")
    p.add_argument("--screenshot", metavar="OUT.png", help="write a PNG and exit without showing a window")
    p.add_argument("--frame", type=int, metavar="N", help="frame (of A at 30 fps) for --screenshot (default 0)")
    p.add_argument("--viewport", choices=["window", "a", "b", "synth", "plot"], default="window",
                   help="what --screenshot shows (default: the whole window)")
    p.add_argument("--size", metavar="WxH", help="window size, e.g. 1600x1000")
    p.add_argument("--preset", metavar="NAME", help="a named preset (clips and parameters): motionviewer demo --list")
    p.add_argument("--params", metavar="JSON", help="clips and parameters from a sidecar written by synth --out")
    add_method_options(p)
    p.set_defaults(func=run)


def _preset(name):
    """(a, b, Params) of a named preset of :func:`motionviewer.demos.presets.load_presets`."""
    from motionviewer.core.errors import ParameterError
    from motionviewer.demos.presets import load_presets

    presets = load_presets()
    if name not in presets:
        raise ParameterError(f"unknown preset {name!r}; known: {', '.join(sorted(presets))}")
    pr = presets[name]
    return pr.a, pr.b, pr.params


def _size(text):
    from motionviewer.core.errors import ParameterError

    if text is None:
        return None
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise ParameterError(f"--size must look like 1600x1000, got {text!r}") from None
    if not (400 <= w <= 8000 and 300 <= h <= 8000):
        raise ParameterError(f"--size must be 400..8000 x 300..8000, got {text}")
    return w, h


def run(args: argparse.Namespace) -> int:
    from motionviewer.commands._params import explicit_params, load_params_file, load_user_mapping, params_from_args
    from motionviewer.gui.app import run_viewer

    a, b, base = args.a, args.b, None
    if args.preset:
        pa, pb, base = _preset(args.preset)
        if a is None and b is None:
            a, b = pa, pb
    if args.params:
        inputs, base = load_params_file(args.params)
        if a is None and b is None:
            a, b = inputs.get("a"), inputs.get("b")
    explicit = base is not None or explicit_params(args)
    # without any parameter on the command line the interactive viewer restores the saved ones
    params = params_from_args(args, base) if explicit else None
    return run_viewer(a, b, params=params, screenshot=args.screenshot, frame=args.frame,
                      viewport=args.viewport, size=_size(args.size), user_mapping=load_user_mapping(args))
