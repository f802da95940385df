"""``motionviewer demo``: the built-in styled walks, the demo presets and the guided demos.

``demo --list`` lists the clips (styles), presets and guided demos; ``demo NAME`` opens the viewer
on a preset or, when no preset has that name, on a guided demo (:mod:`motionviewer.demos`: its
clips, parameters and explaining paragraph; the two sets of names are disjoint, a test checks it);
``demo NAME`` for a preset (``--screenshot OUT.png`` renders it headless instead); ``demo PRESET --check`` opens both clips and validates the parameters without a window;
``demo --bvh SPEC OUT.bvh`` writes a built-in walk as the generator's own BVH (joint rotations, not
a fit to positions).
"""

from __future__ import annotations

import sys
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # for annotations only (imported where used, to keep start-up short)
    import argparse


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("demo", help="list or open the built-in demos",
                       description="Built-in styled walks (demo:<style>[?seed=..&speed=..]) and demo presets "
                       "(two clips and the method's parameters).")
    p.add_argument("preset", nargs="?", metavar="NAME", help="preset or guided demo to open in the viewer (see --list)")
    p.add_argument("--list", action="store_true", help="list the built-in clips and the presets")
    p.add_argument("--check", action="store_true",
                   help="open the preset's clips and validate its parameters, print them, and exit (no window)")
    p.add_argument("--screenshot", metavar="OUT.png",
                   help="render the viewer on the preset to a PNG and exit without showing a window")
    p.add_argument("--bvh", nargs=2, metavar=("SPEC", "OUT"),
                   help="write built-in clip SPEC (e.g. demo:limp-left?seed=2) as a BVH file")
    from motionviewer.commands._output import add_output_options

    add_output_options(p, bvh=False)
    p.set_defaults(func=run)


def _list():
    from motionviewer.core.gait import OPTION_RANGES, STYLES
    from motionviewer.demos.presets import load_presets

    print("built-in clips (open as demo:<style>, e.g. demo:neutral?seed=3&speed=1.2):")
    for name, st in STYLES.items():
        print(f"  demo:{name:<10} {st.description}")
    print("  options: " + ", ".join(f"{k} in [{lo}, {hi}]" if integer else f"{k} in [{lo:g}, {hi:g}]"
                                    for k, (lo, hi, integer) in OPTION_RANGES.items()))
    print("presets (motionviewer demo NAME):")
    problems: dict[str | None, str] = {}
    presets = load_presets(problems=problems)
    for name, pr in presets.items():
        p = pr.params
        params = f"{p.mode} alpha={p.alpha:g} k={p.k} f={p.f:g}"
        if p.mode == "exchange" or p.levels > 1:
            params += f" levels={p.levels} level={p.level}"
        print(f"  {name:<15} {_printable(pr.a)} vs {_printable(pr.b)}  [{params}]")
        if pr.description:
            print(f"  {'':<15} {_printable(pr.description)}")
    for key, msg in problems.items():  # the rest of the list stays usable
        print(f"motionviewer demo: warning: skipped {'the presets file' if key is None else 'a preset'}: "
              f"{_printable(msg)}", file=sys.stderr)
    from motionviewer.demos import DEMOS

    print("guided demos (motionviewer demo NAME, or Help > Demos in the viewer):")
    for d in DEMOS:
        print(f"  {d.name:<15} {d.title}")
    return 0


def _printable(text) -> str:
    from motionviewer.commands._output import printable  # shared with info, similar and the error line

    return printable(text)


def _preset(name):
    from motionviewer.core.errors import MotionViewerError, ParameterError
    from motionviewer.demos.presets import load_presets

    problems: dict[str | None, str] = {}
    presets = load_presets(problems=problems)
    if name in problems:
        raise MotionViewerError(problems[name])
    if name not in presets and None in problems:
        raise MotionViewerError(problems[None])
    if name not in presets:
        from motionviewer.demos import demo_names

        raise ParameterError(f"unknown preset or demo {name!r}; the presets are {', '.join(presets)}; the guided "
                             f"demos are {', '.join(demo_names())} (motionviewer demo --list)")
    return presets[name]


def run(args: argparse.Namespace) -> int:
    from motionviewer.core.errors import ParameterError

    if args.list:
        return _list()
    if args.bvh:
        from motionviewer.commands._output import output_kwargs
        from motionviewer.core.gait import generate
        from motionviewer.core.io.axes import UNIT_SCALE, axes_matrix
        from motionviewer.core.io.bvh import write_bvh
        from motionviewer.core.io.bvh_export import transform_bvh
        from motionviewer.core.io.export import BVH_PRECISION
        from motionviewer.sources import parse_demo_spec

        spec, out = args.bvh
        style, options = parse_demo_spec(spec)
        kw = output_kwargs(args)  # the generator works in metres, Y up, facing +Z
        bvh = transform_bvh(generate(style, **options), UNIT_SCALE[kw["unit"]], axes_matrix(kw["up"], kw["forward"]))
        write_bvh(bvh, out, precision=BVH_PRECISION[kw["unit"]])
        print(f"wrote {out}")
        return 0
    if not args.preset:
        raise ParameterError("name a preset or guided demo to open (motionviewer demo --list shows them), or give --list")
    from motionviewer.demos import demo_names
    from motionviewer.demos.presets import load_presets

    if args.preset not in load_presets(problems={}) and args.preset in demo_names():
        return _run_guided(args)
    preset = _preset(args.preset)
    from motionviewer.sources import open_motion

    params = preset.params
    a = open_motion(preset.a)
    b = open_motion(preset.b)
    if args.check:
        print(f"{preset.name}: {a.name} ({a.n_frames} frames at {a.fps:g} fps) vs {b.name} "
              f"({b.n_frames} frames at {b.fps:g} fps)")
        print("  " + ", ".join(f"{k}={v}" for k, v in params.as_dict().items()))
        return 0
    from motionviewer.gui.app import run_viewer
    if args.screenshot:
        return run_viewer(a, b, params=params, screenshot=args.screenshot)
    return run_viewer(a, b, params=params)


def _run_guided(args):
    """``demo NAME`` for a guided demo: its paragraph (``--check``) or the viewer with it applied."""
    from motionviewer.demos import explain, get_demo

    demo = get_demo(args.preset)
    if args.check:
        _, text, _ = explain(demo.name)
        print(f"{demo.name}: {demo.title}")
        print(text)
        return 0
    from motionviewer.gui.app import run_viewer

    return run_viewer(demo=demo, screenshot=args.screenshot)
