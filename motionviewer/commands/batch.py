"""``motionviewer batch CLIPS...``: the method over many pairs, one results row per pair."""

from __future__ import annotations

import json
from typing import TYPE_CHECKING

from motionviewer.commands._params import add_method_options

if TYPE_CHECKING:  # for annotations only (imported where used, to keep start-up short)
    import argparse


def add_execution_options(p: argparse.ArgumentParser) -> None:
    """``--jobs`` and ``--scheduler`` (shared with ``similar``)."""
    g = p.add_argument_group("where it runs")
    g.add_argument("--jobs", "-j", type=int, default=1, metavar="N",
                   help="local worker processes (joblib); with --scheduler local, the Dask workers (default 1)")
    g.add_argument("--scheduler", metavar="local|ADDRESS",
                   help="run on Dask: 'local' starts a small local cluster, an address (tcp://host:8786) uses "
                        "a running one whose workers see the same files")
    g.add_argument("--pair-timeout", type=float, default=None, metavar="S",
                   help="seconds one pair (for similar: one clip) may take before it is an error row "
                        "(default 300; 0: no limit)")
    g.add_argument("--no-progress", dest="progress", action="store_false", help="no progress bar")


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "batch", help="run the method over many pairs into a CSV or Parquet table",
        description="Run the whole pipeline (as synth) on every ordered pair of CLIPS, or every clip against "
                    "--reference (clip A of each pair), or the pairs of --pairs FILE.csv; one row per pair with "
                    "every metric of `synth --json`. Resumable: a re-run skips the pairs already in --out. A bad "
                    "file is a row with its error. CLIPS: files, folders, globs ('walks/*.bvh'), names "
                    "(demo:neutral, bandai:walk_old_001) or collections (demo:*, bandai, cmu142:142_0*).")
    p.add_argument("clips", nargs="*", metavar="CLIPS", help="clips, folders, globs or dataset names")
    how = p.add_mutually_exclusive_group()
    how.add_argument("--reference", "-r", metavar="A", help="pair every clip (as B) with this clip A")
    how.add_argument("--pairs", metavar="CSV", help="a CSV of pairs a,b (header optional) instead of CLIPS")
    p.add_argument("--out", "-o", required=True, metavar="FILE", help="results table, .csv or .parquet")
    p.add_argument("--save-dir", metavar="DIR", help="also write each synthesised motion (and its JSON sidecar) there")
    p.add_argument("--save-format", choices=["npz", "bvh", "csv"], default="npz", help="format of --save-dir files")
    p.add_argument("--no-resume", dest="resume", action="store_false",
                   help="start the table again instead of skipping the pairs already in --out")
    p.add_argument("--json", action="store_true", help="print the run's summary as JSON")
    add_execution_options(p)
    add_method_options(p)
    p.set_defaults(func=run)


def check_execution(args: argparse.Namespace) -> None:
    """Check ``--jobs`` (clamped to the CPUs, with a note), ``--pair-timeout`` and ``--out``;
    sets ``args.timeout`` (seconds, or None for no limit)."""
    import math
    import sys

    from motionviewer.batch import DEFAULT_PAIR_TIMEOUT, usable_cpus
    from motionviewer.core.errors import MotionViewerError

    if args.jobs < 1:
        raise MotionViewerError(f"--jobs must be >= 1, got {args.jobs}")
    cpus = usable_cpus()
    if args.jobs > cpus and args.scheduler in (None, "local"):
        # more local workers than CPUs only thrash (--jobs 100000 forked a thousand processes)
        print(f"note: --jobs {args.jobs} is more than the {cpus} CPUs here; using {cpus}", file=sys.stderr)
        args.jobs = cpus
    t = args.pair_timeout
    if t is not None and not (math.isfinite(t) and t >= 0):
        raise MotionViewerError(f"--pair-timeout must be a number of seconds >= 0 (0: no limit), got {t}")
    args.timeout = DEFAULT_PAIR_TIMEOUT if t is None else (t or None)
    out = getattr(args, "out", None)
    if out and not str(out).lower().endswith((".csv", ".parquet")):
        raise MotionViewerError(f"{out}: the results file must end in .csv or .parquet")


def _inputs(args: argparse.Namespace, pairs: list) -> list:
    """Every file the run reads: its clips, the pairs file, the mapping and parameter files."""
    files = {p for pair in pairs for p in pair}
    files.update(getattr(args, k, None) for k in ("pairs", "mapping", "params"))
    return sorted(str(f) for f in files if f)


def run(args: argparse.Namespace) -> int:
    from motionviewer import batch
    from motionviewer.commands._params import load_user_mapping, params_from_args
    from motionviewer.core.errors import MotionViewerError
    from motionviewer.core.io.atomic import check_outputs

    check_execution(args)
    params = params_from_args(args).as_dict()
    if args.pairs:
        if args.clips:
            raise MotionViewerError("give either CLIPS or --pairs, not both")
        pairs = batch.read_pairs_csv(args.pairs)
    else:
        if not args.clips:
            raise MotionViewerError("give the clips to pair (files, folders, globs or names), or --pairs FILE.csv")
        clips = batch.expand_clips(args.clips)
        ref = batch.expand_clips([args.reference])[0] if args.reference else None
        pairs = batch.make_pairs(clips, ref)
    # the same check as synth's and convert's: `--pairs P.csv --out P.csv` replaced the pairs, and
    # `CLIP.csv ... --out CLIP.csv` read the motion as old results and overwrote it
    check_outputs([args.out, args.out + ".part.jsonl"], _inputs(args, pairs))
    summary = batch.run_batch(pairs, args.out, params=params, user_mapping=load_user_mapping(args), jobs=args.jobs,
                              scheduler=args.scheduler, save_dir=args.save_dir, save_format=args.save_format,
                              resume=args.resume, progress=args.progress, pair_timeout=args.timeout)
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(f"{summary['n_pairs']} pairs: {summary['ran']} run ({summary['ok']} ok, {summary['errors']} errors), "
              f"{summary['skipped']} already in {summary['out']}; {summary['seconds']:.1f} s"
              + (f", {summary['pairs_per_s']:.2f} pairs/s" if summary["ran"] else ""))
    return 0
