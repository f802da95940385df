"""Command-line options shared by the commands that run the method (synth, decompose, video, sweep)."""

from __future__ import annotations

import argparse
import json

from motionviewer.core.errors import MotionViewerError

#: option dest -> Params field
_FIELDS = {"mode": "mode", "alpha": "alpha", "k": "k", "f": "f", "levels": "levels", "level": "level",
           "reading": "reading", "synthesis": "synthesis", "feet": "feet", "dtw_open": "dtw_open", "thresholding": "thresholding", "weights": "weights", "solver": "solver", "step": "step", "init": "init",
           "dtw_joint": "dtw_joint", "dtw_feature": "dtw_feature", "dtw_window": "dtw_window",
           "max_iter": "max_iter", "tol": "tol"}


def add_method_options(p, *, synthesis=True):
    """Add the method's parameters to parser ``p`` (defaults come from :class:`Params`)."""
    g = p.add_argument_group("method parameters (defaults: the paper's f=0.1, k=10, alpha=0.5)")
    if synthesis:
        g.add_argument("--mode", choices=["blend", "exchange"], help="components blend (default) or basic-motion exchange")
        g.add_argument("--alpha", type=float, help="blend amount in [0, 1] (default 0.5; 1 in exchange mode)")
        g.add_argument("--level", type=int, help="exchanged basic motion, 0-based (default 0)")
        g.add_argument("--reading", choices=["consistent", "literal"], help="reading of eq. 5 (default consistent)")
        g.add_argument("--synthesis", choices=["delta", "paper", "interpolate"],
                       help="delta: the style change applied to A's own motion; paper: the paper's reconstruction-only "
                            "synthesis; interpolate: naive interpolation of A and warped B (a baseline)")
        g.add_argument("--feet", choices=["lock", "floor", "off"],
                       help="plant ground contacts with IK and keep feet out of the floor (lock, default), only keep "
                            "them out of the floor (floor), or leave them as blended (off)")
        g.add_argument("--dtw-open", dest="dtw_open", action=argparse.BooleanOptionalAction, default=None,
                       help="open begin and end: B's first and last matched frames are free (default on)")
        g.add_argument("--dtw-joint", dest="dtw_joint", help="canonical joint DTW aligns on (default l_ankle)")
        g.add_argument("--dtw-feature", dest="dtw_feature", choices=["height", "height+velocity", "feet", "position", "pose"],
                       help="signal DTW aligns (default feet: both ankle heights)")
        g.add_argument("--dtw-window", dest="dtw_window", type=int, help="Sakoe-Chiba window half-width in frames")
    g.add_argument("-k", type=int, help="components per basic motion, 1-100 (default 10)")
    g.add_argument("-f", type=float, help="sparsity: fraction of C non-zero, 0-1 (default 0.1)")
    g.add_argument("--levels", "-m", type=int, help="number of basic motions, 1-10 (default 1)")
    g.add_argument("--thresholding", choices=["joint", "entry"], help="threshold joint groups (default) or entries")
    g.add_argument("--weights", choices=["signed", "nonneg"], help="weight projection (default signed)")
    g.add_argument("--solver", choices=["auto", "exact", "iht"],
                   help="component update: exact best-subset step (k <= 12) or the paper's IHT; "
                        "auto (default) takes exact where it can")
    g.add_argument("--step", choices=["adaptive", "fixed"], help="IHT step (default adaptive)")
    g.add_argument("--init", choices=["best", "greedy", "greedy-dense"], help="decomposition initialisation (default best)")
    g.add_argument("--max-iter", dest="max_iter", type=int, help="iteration cap (default 300)")
    g.add_argument("--tol", type=float, help="relative energy change to stop at (default 1e-5)")
    p.add_argument("--mapping", metavar="TOML", help="user joint mapping file for both clips")


def params_from_args(args, base=None):
    """:class:`Params` from parsed options (over ``base``, e.g. a ``--params`` file); validated."""
    from motionviewer.core.pipeline import Params

    changes = {}
    for dest, fld in _FIELDS.items():
        v = getattr(args, dest, None)
        if v is not None:
            changes[fld] = v
    params = base or Params()
    if changes.get("mode") == "exchange" and getattr(args, "alpha", None) is None and (base is None or base.mode != "exchange"):
        changes["alpha"] = 1.0  # an exchange swaps the basic motion unless told otherwise
    return params.replace(**changes).validate()


def load_params_file(path):
    """Inputs and :class:`Params` from a JSON sidecar written by ``synth --out``.

    Returns
    -------
    (dict, Params)
        ``{"a": spec, "b": spec}`` (may be empty) and the parameters.
    """
    from motionviewer.core.pipeline import Params

    from motionviewer.core.io.files import load_json_file

    # regular files only, size-capped, bounded nesting, finite numbers (a FIFO or /dev/zero
    # would block or fill memory; 1e400 would become inf and overflow an int)
    from motionviewer.core.errors import MotionFormatError

    try:
        data = load_json_file(path, "parameters (JSON)")
    except MotionFormatError as exc:
        raise MotionViewerError(f"cannot read parameters file {exc}") from None
    if not isinstance(data, dict) or not isinstance(data.get("params", {}), dict):
        raise MotionViewerError(f"{path}: expected a JSON object with a 'params' object")
    fields = set(Params.__dataclass_fields__)
    raw = data.get("params", {})
    unknown = sorted(set(raw) - fields)
    if unknown:
        raise MotionViewerError(f"{path}: unknown parameters {', '.join(unknown)}")
    inputs = data.get("inputs", {})
    if not isinstance(inputs, dict) or not all(isinstance(inputs.get(k, ""), str) for k in ("a", "b")):
        raise MotionViewerError(f"{path}: 'inputs' must be an object like {{\"a\": \"demo:neutral\", \"b\": ...}}")
    return inputs, Params(**raw).validate()


def load_user_mapping(args):
    from motionviewer.core.skeleton import load_mapping_file

    return load_mapping_file(args.mapping) if getattr(args, "mapping", None) else None


def open_pair(args):
    """Clips, parameters, inputs and user mapping from the command's arguments."""
    from motionviewer.core.errors import MotionViewerError
    from motionviewer.sources import open_motion

    inputs, base = ({}, None)
    if getattr(args, "params", None):
        inputs, base = load_params_file(args.params)
    a = args.a or inputs.get("a")
    b = args.b or inputs.get("b")
    if not a or not b:
        raise MotionViewerError("give two clips A and B (or --params with their names)")
    params = params_from_args(args, base)
    return open_motion(a), open_motion(b), params, {"a": str(a), "b": str(b)}, load_user_mapping(args)
