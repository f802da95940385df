"""The ``motionviewer`` command line.

Each sub-command lives in its own module under :mod:`motionviewer.commands` with a
``register(subparsers)`` function that adds its parser and sets ``func``; modules are found by
name, so adding a command is adding a file. Heavy imports happen inside the commands, so
``--help`` stays fast. Errors of the project's own types (and bad arguments) print one line on
stderr and exit with status 2, never a traceback; ``-v``/``-vv`` turn on logging.

Habits: options are never abbreviated (``--alph`` is an error, not ``--alpha``: an abbreviation
that works today breaks silently when a new option shares its prefix); a mistyped option or
command gets a suggestion (``did you mean --alpha?``, by :mod:`difflib`); every error names the
sub-command (``motionviewer synth: error: ...``); a command that needs the GUI stack says in one
line how to install it when it is missing; ``motionviewer completion bash`` prints a completion
script.
"""

from __future__ import annotations

import argparse
import difflib
import importlib
import logging
import pkgutil
import re
import sys
from collections.abc import Sequence

from motionviewer import __version__

__all__ = ["main", "build_parser"]

#: order of the commands in --help; modules not listed come after, alphabetically
_ORDER = ["view", "info", "synth", "decompose", "demo", "data", "convert", "video", "sweep", "batch", "similar", "index"]


#: commands whose process runs the method and nothing else (no GUI, no child processes): their
#: BLAS libraries start with the one thread the method limits them to anyway (see
#: :mod:`motionviewer.core.blas`: OpenBLAS's second thread costs ~170 ms of CPU at start-up)
#: (``similar`` and ``index`` too: their only children are joblib or Dask workers; with BLAS's second
#: thread spinning, the index search's small products made its DTWs 6x slower on 2 cores)
_ONE_BLAS_THREAD = frozenset({"synth", "decompose", "similar", "index"})

#: commands that run the method: without the compiled kernels they say so once, on stderr, before
#: the work (motionviewer.core.kernels; the viewer also keeps it in its status bar)
_RUNS_THE_METHOD = frozenset({"synth", "decompose", "batch", "similar", "sweep", "video", "view", "demo"})

#: top-level modules of the `gui` extra: a command that imports one without it gets one line
GUI_MODULES = frozenset({"qtpy", "PySide6", "shiboken6", "pyvista", "pyvistaqt", "pyqtgraph", "vtk", "vtkmodules",
                         "imageio", "imageio_ffmpeg", "matplotlib"})


def _needs_extra(command, extra, module) -> int:
    what = "the GUI stack" if extra == "gui" else f"the {extra} extra"
    print(f"motionviewer {command}: error: this needs {what} ({module} is not installed): "
          f'pip install "motionviewer[{extra}]"', file=sys.stderr)
    return 2

_VIEWER = ("qtpy", "PySide6", "pyvista", "pyvistaqt", "pyqtgraph")
_VIDEO = ("pyvista", "imageio", "imageio_ffmpeg")


def _modules_needed(args) -> list[tuple[str, tuple[str, ...]]]:
    """(extra, modules) of each optional extra the parsed command will import: checked before it
    starts, so an install without it fails at once, in one line, not after a progress bar (or,
    for batch's Parquet table, after the whole batch)."""
    if args.command == "view" or (args.command == "demo" and getattr(args, "preset", None)
                                  and not (args.check or args.bvh or args.list)):
        return [("gui", _VIEWER)]
    if args.command == "video":
        return [("gui", _VIDEO)]
    if args.command == "sweep":  # the table alone needs no extra; the video and the plot do
        return [("gui", (_VIDEO if getattr(args, "out", None) else ()) + (("matplotlib",) if getattr(args, "plot", None)
                                                                         else ()))]
    needed: list[tuple[str, tuple[str, ...]]] = []
    if args.command == "batch" and str(getattr(args, "out", "") or "").lower().endswith(".parquet"):
        needed.append(("parquet", ("pyarrow",)))
    if args.command == "index" or (args.command == "similar" and getattr(args, "index", None)):
        needed.append(("parquet", ("pyarrow",)))
    if getattr(args, "scheduler", None):  # batch, similar, index: a Dask cluster
        needed.append(("cluster", ("dask", "distributed")))
    return needed


def missing_module(args: argparse.Namespace) -> tuple[str, str] | None:
    """``(extra, module)`` for the first module the command needs that is not installed, or ``None``."""
    import importlib.util

    for extra, names in _modules_needed(args):
        for name in names:
            try:
                if importlib.util.find_spec(name) is None:
                    return extra, name
            except (ImportError, ValueError):
                return extra, name
    return None


class _Parser(argparse.ArgumentParser):
    def __init__(self, *args, **kwargs):
        kwargs.setdefault("allow_abbrev", False)  # no silent abbreviations (see the module notes)
        super().__init__(*args, **kwargs)

    def error(self, message):  # one line and exit 2, like every other failure
        self.exit(2, f"{self.prog}: error: {message}{suggestion(self, message)}\n")


def option_strings(parser: argparse.ArgumentParser) -> list[str]:
    """Every option string ``parser`` takes (``--alpha``, ``-k`` ...)."""
    return [s for a in parser._actions for s in a.option_strings]  # noqa: SLF001 - argparse has no public API


def suggestion(parser: argparse.ArgumentParser, message: str) -> str:
    """`` (did you mean X?)`` for an argparse error about a mistyped choice or option, else ``""``."""
    close = []
    m = re.search(r"invalid choice: '?([^'\s]+)'? \(choose from (.*)\)", message)
    if m:
        close = difflib.get_close_matches(m.group(1), re.findall(r"[\w.+-]+", m.group(2)), n=1, cutoff=0.6)
    m = re.match(r"unrecognized arguments: (.*)", message)
    if m:
        for tok in m.group(1).split():
            if tok.startswith("-"):
                close = difflib.get_close_matches(tok.split("=", 1)[0], option_strings(parser), n=1, cutoff=0.6)
                if close:
                    break
    return f" (did you mean {close[0]}?)" if close else ""


def _subparser(parser, name):
    return parser._subparsers._group_actions[0].choices.get(name)  # noqa: SLF001 - no public API for this


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The parser of every command, or of command ``only`` alone when it names one.

    ``only`` is for :func:`main`: registering all commands imports all their modules, 15-20 ms of
    a ``synth`` run's start-up (benchmarks/startup_cli.py), for parsers it never uses.
    """
    import motionviewer.commands as pkg

    parser = _Parser(prog="motionviewer", description="Explore motion style by sparse coding decomposition. "
                     "With no command, opens the viewer on the built-in demo pair.")
    parser.add_argument("--version", action="version", version=f"motionviewer {__version__}")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="log more (-vv for debug)")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    names = [m.name for m in pkgutil.iter_modules(pkg.__path__) if not m.name.startswith("_")]
    names.sort(key=lambda n: (_ORDER.index(n) if n in _ORDER else len(_ORDER), n))
    if only in names:
        names = [only]
    for name in names:
        importlib.import_module(f"motionviewer.commands.{name}").register(sub)
    return parser


def _parse(parser, argv):
    """``parse_args``, but an unknown option is reported by the sub-command it was given to (its
    name in the message, a suggestion from its own options)."""
    args, extras = parser.parse_known_args(argv)
    if extras:
        sub = _subparser(parser, args.command) if args.command else None
        (sub or parser).error(f"unrecognized arguments: {' '.join(extras)}")
    return args


def _exit_on_sigterm():
    """SIGTERM unwinds like an exception, so temporaries (``with atomic_path``, a fetch's
    ``.part`` file) are removed on the way out; Qt's event loop (view, demo) keeps the default."""
    import signal

    def stop(signum, frame):
        raise SystemExit(128 + signum)

    signal.signal(signal.SIGTERM, stop)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    from motionviewer.core.errors import MotionViewerError

    argv = list(sys.argv[1:] if argv is None else argv)
    # the first word that is not an option is the command (the top-level options take no value);
    # anything else (no command, a mistyped one, --help) gets the parser of every command
    command = next((a for a in argv if not a.startswith("-")), None)
    if command in _ONE_BLAS_THREAD:
        from motionviewer.core.blas import one_thread_at_load

        one_thread_at_load()  # before the parser: building it imports numpy
    parser = build_parser(command)
    args = _parse(parser, argv)
    logging.basicConfig(level=[logging.WARNING, logging.INFO, logging.DEBUG][min(args.verbose, 2)],
                        format="%(levelname)s %(name)s: %(message)s")
    if args.command is None:
        if _subparser(parser, "view") is not None:
            args = _parse(parser, ["view"] + argv)
        else:
            parser.print_help()
            return 0
    missing = missing_module(args)
    if missing:
        return _needs_extra(args.command, *missing)
    if args.command not in ("view", "demo"):
        _exit_on_sigterm()
    if args.command in _RUNS_THE_METHOD:
        from motionviewer.core.kernels import slow_path_notice

        notice = slow_path_notice()
        if notice:
            print(f"motionviewer {args.command}: note: {notice}", file=sys.stderr)
    try:
        return int(args.func(args) or 0)
    except ModuleNotFoundError as exc:
        root = (exc.name or "").split(".")[0]
        if root in GUI_MODULES:
            return _needs_extra(args.command, "gui", exc.name)
        if root == "pyarrow":
            return _needs_extra(args.command, "parquet", exc.name)
        raise
    except MotionViewerError as exc:
        from motionviewer.commands._output import printable  # a name from a file may hold escapes

        print(f"motionviewer {args.command}: error: {printable(exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"motionviewer {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0
    except OSError as exc:
        # e.g. writing --out into a folder that does not exist
        where = f" {exc.filename}:" if getattr(exc, "filename", None) else ""
        print(f"motionviewer {args.command}: error:{where} {exc.strerror or exc}", file=sys.stderr)
        return 2
