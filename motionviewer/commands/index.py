"""``motionviewer index CLIPS... --out LIB``: prepare a collection once for fast style search.

The library is a folder of two Parquet files (format in docs/scale.md, code in :mod:`motionviewer.index`);
``motionviewer similar QUERY --index LIB`` searches it with the distances of ``similar QUERY
CLIPS...`` and ``similar --index LIB --all --out map.parquet`` tabulates every pair. This module
also holds those two ``similar`` modes (:func:`run_similar`), so that similar.py only dispatches.
"""

from __future__ import annotations

import json
import shlex
import sys
from typing import TYPE_CHECKING, Any

from motionviewer.commands.batch import add_execution_options

if TYPE_CHECKING:  # for annotations only (imported where used, to keep start-up short)
    import argparse


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "index", help="prepare clips once into a style-search library (Parquet)",
        description="Read each of CLIPS (files, folders, globs, names or collections) once, prepare it as `similar` "
                    "does (canonical joints at 30 fps, as unit bone directions so that any query can retarget it to "
                    "its own bones) and store it in the library LIB (a folder of two Parquet files) with its source's size and modification "
                    "time. Incremental: a re-run prepares only new or changed clips and drops files that vanished; "
                    "resumable after an interrupt; a bad clip is a row with its error. Search it with "
                    "`motionviewer similar QUERY --index LIB`.")
    p.add_argument("clips", nargs="+", metavar="CLIPS", help="the collection to index")
    p.add_argument("--out", "-o", required=True, metavar="LIB",
                   help="the library folder (clips.parquet and bones.parquet; made if missing)")
    p.add_argument("--mapping", metavar="TOML", help="user joint mapping file for every clip")
    p.add_argument("--json", action="store_true", help="print the run's summary as JSON")
    add_execution_options(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from motionviewer import batch, index
    from motionviewer.commands._params import load_user_mapping
    from motionviewer.core.errors import MotionViewerError

    if args.jobs < 1:
        raise MotionViewerError(f"--jobs must be >= 1, got {args.jobs}")
    summary = index.build_index(batch.expand_clips(args.clips), args.out, user_mapping=load_user_mapping(args),
                                jobs=args.jobs, scheduler=args.scheduler, progress=args.progress)
    for p in summary["dropped"]:
        print(f"dropped {p}: the file is gone", file=sys.stderr)
    if args.json:
        print(json.dumps(summary, indent=2))
        return 0
    per = f", {summary['ms_per_clip']:.0f} ms a clip" if summary["ms_per_clip"] else ""
    print(f"{summary['out']}: {summary['n_clips']} clips ({summary['added']} prepared{per}, {summary['kept']} kept, "
          f"{summary['resumed']} resumed, {len(summary['dropped'])} dropped), {summary['errors']} with an error")
    return 0


def add_similar_options(p: argparse.ArgumentParser) -> None:
    """The options of ``similar`` that search an index instead of reading every clip."""
    g = p.add_argument_group("searching an index (motionviewer index)")
    g.add_argument("--index", metavar="LIB", help="search this library instead of CLIPS: the same distances, most "
                                                  "candidates skipped by exact lower bounds")
    g.add_argument("--all", action="store_true", help="with --index: the distance of every ordered pair into --out")
    g.add_argument("--out", "-o", metavar="FILE", help="with --all: the pairs table (.parquet or .csv)")
    g.add_argument("--plot", metavar="PNG", help="with --all: also a style map (classical MDS, coloured by label)")


def run_similar(args: argparse.Namespace) -> int:
    """``similar`` with ``--index``: one query against the library, or ``--all`` pairs."""
    from motionviewer import batch, index
    from motionviewer.core.errors import MotionViewerError

    if not args.index:
        raise MotionViewerError("--all needs --index LIB")
    if args.clips:
        raise MotionViewerError("give CLIPS or --index LIB, not both")
    if args.mapping:
        raise MotionViewerError("--mapping is the index's (given to `motionviewer index`), not the search's")
    if args.all:
        if args.query:
            raise MotionViewerError("--all compares every pair of the library; it takes no QUERY")
        if not args.out:
            raise MotionViewerError("--all needs --out FILE (.parquet or .csv) for the pairs table")
        summary = index.all_pairs(args.index, args.out, window=args.dtw_window, jobs=args.jobs,
                                  scheduler=args.scheduler, progress=args.progress)
        if args.plot:
            summary["plot"] = args.plot
            summary.update(index.plot_map(list(batch.ResultStore(args.out).rows.values()), args.plot))
        print(json.dumps(summary, indent=2) if args.json else
              f"{summary['out']}: {summary['n_pairs']} pairs of {summary['n_clips']} clips"
              + (f"; style map {args.plot}" if args.plot else ""))
        return 0
    if args.out or args.plot:
        raise MotionViewerError("--out and --plot go with --all")
    if not args.query:
        raise MotionViewerError("give a QUERY clip (or --all for every pair)")
    queries = batch.expand_clips([args.query])
    if len(queries) != 1:
        raise MotionViewerError(f"the query must be one clip; {args.query} names {len(queries)}")
    query = queries[0]
    hits, errors, stats = index.search(index.read_library(args.index), query, top=args.top or None,
                                       window=args.dtw_window)
    return print_hits(query, hits, errors, args.json, {"search": stats},
                      f" (of {stats['candidates']} indexed clips; {stats['dtw']} full DTWs)")


def print_hits(query: str, hits: list[dict[str, Any]], errors: list[dict[str, Any]], as_json: bool,
               extra: dict[str, Any] | None = None, note: str = "") -> int:
    """``similar``'s report (both searches): a ``view`` line per hit, as text or JSON (with ``extra``)."""
    for h in hits:
        h["view"] = shlex.join(["motionviewer", "view", query, h["clip"]])
    if as_json:
        print(json.dumps({"query": query, "hits": hits, "errors": errors, **(extra or {})}, indent=2))
        return 0
    from motionviewer.commands._output import printable  # names and messages from files, escaped

    print(printable(f"nearest in style to {query}{note}:"))
    for h in hits:
        print(printable(f"  {h['rank']:>3}. {h['distance_mm']:9.2f} mm  {h['clip']}  ({h['n_frames']} frames)"))
        print(printable(f"       {h['view']}"))
    for e in errors:
        print(printable(f"  skipped {e['clip']}: {e['error']}"))
    return 0
