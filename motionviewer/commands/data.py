"""``motionviewer data list|fetch|path``: the public datasets fetched on demand."""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:  # for annotations only (imported where used, to keep start-up short)
    import argparse


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("data", help="list, fetch and locate the public motion datasets",
                       description="Public motion-capture datasets fetched on demand into a per-user cache "
                       "(override with --dir or MOTIONVIEWER_DATA_DIR), each file checked against its SHA-256. "
                       "Fetched clips open by name: bandai:walk_old_001, cmu142:142_08.")
    dsub = p.add_subparsers(dest="data_command", metavar="ACTION", required=True, parser_class=type(p))
    lp = dsub.add_parser("list", help="the datasets, their licences, and whether they are fetched")
    lp.add_argument("--dir", metavar="D", help="data folder (default: MOTIONVIEWER_DATA_DIR or the user cache)")
    lp.add_argument("--clips", action="store_true", help="also list each dataset's clip names")
    lp.set_defaults(func=run_list)
    fp = dsub.add_parser("fetch", help="download a dataset (or 'all'), verifying each file's hash")
    fp.add_argument("name", help="dataset name, or 'all'")
    fp.add_argument("--dir", metavar="D", help="data folder (default: MOTIONVIEWER_DATA_DIR or the user cache)")
    fp.add_argument("--url", metavar="URL", help="download from this folder instead (a mirror: http(s)://... or file:///dir/ for a local one; default: the pinned "
                    "upstream commit, or MOTIONVIEWER_DATA_URL_<NAME>)")
    fp.add_argument("--no-progress", action="store_true", help="no progress bar")
    fp.set_defaults(func=run_fetch)
    pp = dsub.add_parser("path", help="print the folder of a dataset")
    pp.add_argument("name", help="dataset name")
    pp.add_argument("--dir", metavar="D", help="data folder (default: MOTIONVIEWER_DATA_DIR or the user cache)")
    pp.set_defaults(func=run_path)


def run_list(args: argparse.Namespace) -> int:
    from motionviewer.datasets import DATASETS, data_root, status

    print(f"data folder: {data_root(args.dir)}")
    for name, ds in DATASETS.items():
        st = status(name, args.dir)
        if st["fetched"]:
            state = "fetched"
        elif st["present"] or st["bad"]:
            state = f"partly fetched ({len(st['present'])} of {len(ds.files)} files)"
        else:
            state = "not fetched"
        print(f"{name:<8} {ds.title}")
        print(f"         {len(ds.clips)} clips, {ds.fps:g} fps, {ds.n_bytes / 1e6:.1f} MB; licence: {ds.licence}")
        print(f"         {state}: {st['path']}")
        if args.clips:
            print("         clips: " + ", ".join(f"{name}:{c}" for c in ds.clips))
    return 0


def run_fetch(args: argparse.Namespace) -> int:
    from motionviewer.datasets import DATASETS, DatasetError, fetch, status

    names = list(DATASETS) if args.name.strip().lower() == "all" else [args.name]
    if args.url and len(names) > 1:
        raise DatasetError("--url names one dataset's folder; fetch one dataset at a time with it")
    for name in names:
        ds = DATASETS.get(name.strip().lower())
        if ds is not None:
            print(f"{ds.name}: {ds.title}")
            print(f"  licence: {ds.licence}")
            for line in ds.citation.strip().splitlines():
                print(f"  cite:    {line}")
        if ds is not None:
            st = status(ds.name, args.dir)
            todo = st["missing"] + st["bad"]
            if todo:
                mb = sum(ds.files[f][1] for f in todo) / 1e6
                print(f"  downloading {len(todo)} of {len(ds.files)} files ({mb:.1f} MB) into {st['path']}")
        folder = fetch(name, data_dir=args.dir, base_url=args.url, progress=not args.no_progress)
        print(f"  {len(DATASETS[name.strip().lower()].files)} files verified in {folder} (LICENSE.txt and CITATION.txt beside them)")
    return 0


def run_path(args: argparse.Namespace) -> int:
    from motionviewer.datasets import DatasetError, dataset_dir, status

    st = status(args.name, args.dir)
    if not st["fetched"]:  # a path to nothing would only fail later, further from the cause
        raise DatasetError(f"{args.name} is not fetched (its folder would be {st['path']}); "
                           f"run `motionviewer data fetch {args.name}`")
    print(dataset_dir(args.name, args.dir))
    return 0
