"""Command-line options shared by the commands that run the method (synth, decompose, video, sweep)."""

from __future__ import annotations

import argparse
import json
import os
from typing import TYPE_CHECKING

from motionviewer.core.errors import MotionViewerError

if TYPE_CHECKING:  # for annotations only (imported where used, to keep start-up short)
    from motionviewer.core.motion import Motion
    from motionviewer.params import Params


def _option(g, spec) -> None:
    """One CLI option made from a row of the parameter table."""
    default = "none" if spec.default is None else f"{spec.default:g}" if isinstance(spec.default, float) else spec.default
    rng = spec.range_text()
    text = spec.help + (f" ({rng}; default {default})" if rng and spec.choices is None else f" (default {default})")
    kw = dict(dest=spec.name, default=None, help=text.replace("%", "%%"))
    if spec.type is bool:
        # --dtw-open / --no-dtw-open: a default that is on must be able to be turned off
        g.add_argument(*spec.flags, action=argparse.BooleanOptionalAction, **kw)
    elif spec.choices is not None and len(spec.choices) <= 8:
        g.add_argument(*spec.flags, choices=list(spec.choices), **kw)
    else:
        g.add_argument(*spec.flags, type=spec.type, metavar=spec.name.upper(), **kw)


def add_method_options(p: argparse.ArgumentParser, *, synthesis: bool = True) -> None:
    """Add the method's parameters to parser ``p``, one option per row of
    :data:`motionviewer.params.TABLE` that has flags (defaults come from the table).

    With ``synthesis=False`` (``decompose``) only the decomposition's options are added.
    """
    from motionviewer.params import TABLE

    # the defaults are each option's own, from the table (they are not all the paper's: see docs/method.md)
    g = p.add_argument_group("method parameters (each default from the parameter table, motionviewer/params.py; "
                             "basic motions are counted from 1)")
    for spec in TABLE:
        if spec.flags and (synthesis or spec.stage == "decompose"):
            _option(g, spec)
    p.add_argument("--mapping", metavar="TOML", help="user joint mapping file (for both clips)" if synthesis
                   else "user joint mapping file for the clip")


def explicit_params(args: argparse.Namespace) -> bool:
    """True when the command line sets any method parameter."""
    from motionviewer.params import TABLE

    return any(getattr(args, s.name, None) is not None for s in TABLE)


def params_from_args(args: argparse.Namespace, base: Params | None = None) -> Params:
    """:class:`Params` from parsed options (over ``base``, e.g. a ``--params`` file); validated once."""
    from motionviewer.params import TABLE, Params, exchange_alpha

    changes = {s.name: getattr(args, s.name) for s in TABLE if getattr(args, s.name, None) is not None}
    params = base or Params()
    params = params.replace(**exchange_alpha(params.mode, changes)).validate()
    note_solver(params, getattr(args, "command", None))
    return params


def note_solver(params: Params, command: str | None = None) -> None:
    """One line on stderr when ``solver auto`` switches to the paper's IHT (k above the exact
    solver's limit), so the slower, less accurate run is not a surprise."""
    import sys

    from motionviewer.params import solver_used

    if params.solver == "auto" and solver_used(params) == "iht":
        from motionviewer.core.decomposition import solver_note

        print(f"motionviewer{' ' + command if command else ''}: note: {solver_note(params.solver, params.k)}",
              file=sys.stderr)


def load_params_file(path: str | os.PathLike[str]) -> tuple[dict[str, str], Params]:
    """Inputs and :class:`Params` from a JSON sidecar written by ``synth --out``.

    Returns
    -------
    (dict, Params)
        ``{"a": spec, "b": spec}`` (may be empty) and the parameters.
    """
    from motionviewer.params import Params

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
    inputs = data.get("inputs", {})
    if not isinstance(inputs, dict) or not all(isinstance(inputs.get(k, ""), str) for k in ("a", "b")):
        raise MotionViewerError(f"{path}: 'inputs' must be an object like {{\"a\": \"demo:neutral\", \"b\": ...}}")
    # older sidecars counted basic motions from 0: from_record reads them as meant
    return inputs, Params.from_record(data.get("params", {}), str(path))


def load_user_mapping(args: argparse.Namespace) -> dict[str, str] | None:
    from motionviewer.core.skeleton import load_mapping_file

    return load_mapping_file(args.mapping) if getattr(args, "mapping", None) else None


def open_pair(args: argparse.Namespace) -> tuple[Motion, Motion, Params, dict[str, str], dict[str, str] | None]:
    """Clips, parameters, inputs and user mapping from the command's arguments."""
    from motionviewer.core.errors import MotionViewerError
    from motionviewer.sources import open_motion

    inputs: dict[str, str] = {}
    base: Params | None = None
    if getattr(args, "params", None):
        inputs, base = load_params_file(args.params)
    a = args.a or inputs.get("a")
    b = args.b or inputs.get("b")
    if not a or not b:
        raise MotionViewerError("give two clips A and B (or --params with their names)")
    params = params_from_args(args, base)
    return open_motion(a), open_motion(b), params, {"a": str(a), "b": str(b)}, load_user_mapping(args)
