"""The ``motionviewer`` command line.

Each sub-command lives in its own module under :mod:`motionviewer.commands` with a
``register(subparsers)`` function that adds its parser and sets ``func``; modules are found by
name, so adding a command is adding a file. Heavy imports happen inside the commands, so
``--help`` stays fast. Errors of the project's own types (and bad arguments) print one line on
stderr and exit with status 2, never a traceback; ``-v``/``-vv`` turn on logging.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import pkgutil
import sys

from motionviewer import __version__

__all__ = ["main", "build_parser"]

#: order of the commands in --help; modules not listed come after, alphabetically
_ORDER = ["view", "info", "synth", "decompose", "demo", "data", "convert", "video", "sweep", "batch", "similar"]


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line and exit 2, like every other failure
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    import motionviewer.commands as pkg

    parser = _Parser(prog="motionviewer", description="Explore motion style by sparse coding decomposition. "
                     "With no command, opens the viewer on the built-in demo pair.")
    parser.add_argument("--version", action="version", version=f"motionviewer {__version__}")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="log more (-vv for debug)")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    names = [m.name for m in pkgutil.iter_modules(pkg.__path__) if not m.name.startswith("_")]
    names.sort(key=lambda n: (_ORDER.index(n) if n in _ORDER else len(_ORDER), n))
    for name in names:
        importlib.import_module(f"motionviewer.commands.{name}").register(sub)
    return parser


def _exit_on_sigterm():
    """SIGTERM unwinds like an exception, so temporaries (``with atomic_path``, a fetch's
    ``.part`` file) are removed on the way out; Qt's event loop (view, demo) keeps the default."""
    import signal

    def stop(signum, frame):
        raise SystemExit(128 + signum)

    signal.signal(signal.SIGTERM, stop)


def main(argv=None) -> int:
    """Run the command line; returns the exit status."""
    from motionviewer.core.errors import MotionViewerError

    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=[logging.WARNING, logging.INFO, logging.DEBUG][min(args.verbose, 2)],
                        format="%(levelname)s %(name)s: %(message)s")
    if args.command is None:
        if "view" in parser._subparsers._group_actions[0].choices:  # noqa: SLF001 - argparse has no public API for this
            args = parser.parse_args(["view"] + argv)
        else:
            parser.print_help()
            return 0
    if args.command not in ("view", "demo"):
        _exit_on_sigterm()
    try:
        return int(args.func(args) or 0)
    except MotionViewerError as exc:
        print(f"motionviewer {args.command}: error: {exc}", file=sys.stderr)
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
