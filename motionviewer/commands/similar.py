"""``motionviewer similar QUERY CLIPS...``: the clips whose walking style is nearest the query's.

The distance is DTW on pre-processed pose signals (see :func:`motionviewer.batch.style_distance`),
not the component-based style features, because (measured on the Bandai and CMU walks) it needs
no decomposition: a clip costs its reading and pre-processing plus one DTW, where the component
features need a decomposition of every clip at a chosen ``k`` and ``f`` (45-219 ms each at
f = 0.3) and change with them. DTW absorbs speed and phase, so what is left is how the poses differ
(posture, arm swing, a favoured leg); retargeting every clip to the query's bone lengths keeps body
size out of it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from motionviewer.commands.batch import add_execution_options, check_execution
from motionviewer.commands.index import add_similar_options, print_hits

if TYPE_CHECKING:  # for annotations only (imported where used, to keep start-up short)
    import argparse


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "similar", help="rank clips by style distance to a query",
        description="Rank CLIPS (files, folders, globs, names or collections such as demo:*, bandai) by their "
                    "DTW style distance to QUERY: root-relative, heading-free joint positions at 30 fps, every clip "
                    "retargeted to the query's bone lengths, aligned by DTW; the distance is the RMS joint distance "
                    "along the path, in mm. Prints a `motionviewer view QUERY HIT` line per hit. With --index LIB "
                    "(built by `motionviewer index`) the same search on a prepared library, without reading CLIPS.")
    p.add_argument("query", nargs="?", metavar="QUERY", help="the clip to match: a file or a name")
    p.add_argument("clips", nargs="*", metavar="CLIPS", help="the collection to search")
    p.add_argument("--top", "-n", type=int, default=5, metavar="N", help="how many hits to show (default 5; 0: all)")
    p.add_argument("--dtw-window", dest="dtw_window", type=int, help="Sakoe-Chiba window half-width in frames")
    p.add_argument("--mapping", metavar="TOML", help="user joint mapping file for every clip")
    p.add_argument("--json", action="store_true", help="print hits and errors as JSON")
    add_execution_options(p)
    add_similar_options(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from motionviewer import batch
    from motionviewer.commands._params import load_user_mapping
    from motionviewer.core.errors import MotionViewerError

    check_execution(args)
    if args.top < 0:
        raise MotionViewerError(f"--top must be >= 0, got {args.top}")
    if args.dtw_window is not None and args.dtw_window < 1:
        raise MotionViewerError(f"--dtw-window must be >= 1 frame, got {args.dtw_window}")
    if args.index or args.all:
        from motionviewer.commands.index import run_similar

        return run_similar(args)
    if not args.query or not args.clips:
        raise MotionViewerError("give a QUERY and the CLIPS to search (or --index LIB)")
    if args.out or args.plot:
        raise MotionViewerError("--out and --plot go with --index LIB --all")
    queries = batch.expand_clips([args.query])
    if len(queries) != 1:
        raise MotionViewerError(f"the query must be one clip; {args.query} names {len(queries)}")
    query = queries[0]
    hits, errors = batch.rank_similar(query, batch.expand_clips(args.clips), top=args.top or None,
                                      user_mapping=load_user_mapping(args), window=args.dtw_window,
                                      jobs=args.jobs, scheduler=args.scheduler, progress=args.progress,
                                      timeout=args.timeout)
    return print_hits(query, hits, errors, args.json)
