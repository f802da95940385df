"""``motionviewer view [A B]``: the desktop viewer (the default command).

With ``--screenshot OUT.png`` it renders the window (or one viewport) at ``--frame N`` and exits
without showing anything on screen; on a machine without a display it starts its own Xvfb.
"""

from __future__ import annotations


def register(sub):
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
    p.add_argument("--preset", metavar="NAME", help="a named preset (clips and parameters) from the demo presets")
    p.add_argument("--mode", choices=["blend", "exchange"])
    p.add_argument("--alpha", type=float)
    p.add_argument("--k", type=int)
    p.add_argument("--f", type=float)
    p.add_argument("--levels", "-m", type=int, dest="levels", help="number of basic motions")
    p.add_argument("--level", type=int, help="exchanged basic motion, 1-based")
    p.add_argument("--reading", choices=["consistent", "literal"])
    p.set_defaults(func=run)


def _preset(name):
    """(a, b, params dict) of a named preset."""
    from motionviewer.core.errors import ParameterError
    from motionviewer.core.gait import load_presets

    presets = load_presets()
    items = presets if isinstance(presets, dict) else {getattr(p, "name", str(i)): p for i, p in enumerate(presets)}
    if name not in items:
        raise ParameterError(f"unknown preset {name!r}; known: {', '.join(sorted(items))}")
    pr = items[name]
    get = (lambda k, d=None: pr.get(k, d)) if isinstance(pr, dict) else (lambda k, d=None: getattr(pr, k, d))
    params = pr.params_dict() if hasattr(pr, "params_dict") else (get("params") or {})
    if not isinstance(params, dict):
        import dataclasses

        params = dataclasses.asdict(params)
    return get("a"), get("b"), dict(params)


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


def run(args):
    from motionviewer.core.errors import ParameterError
    from motionviewer.core.pipeline import Params
    from motionviewer.gui.app import run_viewer

    a, b = args.a, args.b
    changes = {}
    if args.preset:
        pa, pb, changes = _preset(args.preset)
        if a is None and b is None:
            a, b = pa, pb
    for key in ("mode", "alpha", "k", "f", "levels", "reading"):
        v = getattr(args, key)
        if v is not None:
            changes[key] = v
    if args.level is not None:
        if args.level < 1:
            raise ParameterError(f"--level is 1-based, got {args.level}")
        changes["level"] = args.level - 1
    params = Params().replace(**changes).validate() if changes else None
    return run_viewer(a, b, params=params, screenshot=args.screenshot, frame=args.frame,
                      viewport=args.viewport, size=_size(args.size))
