"""Batch throughput (issue 14): pairs per second on 1 process, --jobs 2 (pebble's pool since issue 22),
joblib's loky with 2 processes (what --jobs ran on before) and a local Dask cluster of 2 workers, in
the same run, on the real Bandai walks; plus the cost of one pair by
stage and the memory of one worker.

Every mode starts from nothing (its worker start-up is in its time) and runs the same pairs into
its own results table. The machine has 2 cores shared with other work: the ratios to the
1-process run of the same run are the figures to read. Run: python benchmarks/batch.py [--clips 4]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _common import SHARED_DATA, shared  # noqa: E402

from motionviewer import batch  # noqa: E402


def worker_memory(a, b):
    """Peak RSS in MiB of a fresh process that runs one pair (what a worker holds)."""
    code = ("import resource, sys; from motionviewer.batch import run_pair; "
            "r = run_pair(sys.argv[1], sys.argv[2]); assert r['status'] == 'ok', r; "
            "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)")
    out = subprocess.run([sys.executable, "-c", code, a, b], capture_output=True, text=True, check=True)
    return float(out.stdout.split()[-1])


def loky_run(pairs):
    """The pairs on joblib's loky with 2 processes, as ``--jobs 2`` ran before issue 22 (no
    table): the number of ok rows."""
    from joblib import Parallel, delayed

    chunks = batch.chunked(pairs, 2)
    rows = [r for res in Parallel(n_jobs=2, return_as="generator_unordered")(delayed(batch.run_pairs)(c) for c in chunks)
            for r in res]
    return sum(r["status"] == "ok" for r in rows)


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--clips", type=int, default=6, help="Bandai walks to pair (all ordered pairs)")
    args = p.parse_args()
    shared("bandai-walks/dataset-1_walk_normal_001.bvh")
    clips = batch.expand_clips([SHARED_DATA / "bandai-walks"])[:args.clips]
    pairs = batch.make_pairs(clips)
    print(f"batch: {len(pairs)} ordered pairs of {len(clips)} Bandai walks, defaults (synth's), same run")
    results = {}
    # twice: the first start also imports dask.distributed (1-2.4 s), which the run below does not
    # pay again; subtracting that cold start from the run gave a negative rate (-7.95 pairs/s)
    starts = []
    for _ in range(2):
        t0 = time.perf_counter()
        with batch._dask_client("local", 2):
            pass
        starts.append(time.perf_counter() - t0)
    dask_start = starts[-1]
    print(f"  worker start-up: a local Dask cluster of 2 workers {starts[0]:.2f} s cold, {dask_start:.2f} s warm "
          "(started again in its run); --jobs 2 (pebble) and loky start theirs inside their times")
    with tempfile.TemporaryDirectory() as tmp:
        for label, kw in (("1 process", {"jobs": 1}), ("--jobs 2 (pebble pool)", {"jobs": 2}),
                          ("joblib loky, 2 processes", None),
                          ("local Dask cluster, 2 workers", {"jobs": 2, "scheduler": "local"})):
            out = os.path.join(tmp, f"{len(results)}.csv")
            t0 = time.perf_counter()
            if kw is None:  # what --jobs 2 ran on before issue 22, for the comparison
                n_ok = loky_run(pairs)
            else:
                n_ok = batch.run_batch(pairs, out, progress=False, **kw)["ok"]
            dt = time.perf_counter() - t0
            assert n_ok == len(pairs), n_ok
            results[label] = dt
            note = ""
            if kw and "scheduler" in kw:
                note = (f"; without its start-up {len(pairs) / (dt - dask_start):.2f} pairs/s" if dt > dask_start
                        else f"; the run ({dt:.2f} s) took no longer than a cluster start: no rate without it")
            print(f"  {label:<32} {dt:7.2f} s  {len(pairs) / dt:6.2f} pairs/s  "
                  f"ratio to 1 process {results['1 process'] / dt:4.2f}x{note}")
        rows = batch.ResultStore(os.path.join(tmp, "0.csv"), resume=True).rows.values()
    stages = {}
    for r in rows:
        for k, v in r.items():
            if k.startswith("timings_ms.") and v not in (None, ""):
                stages.setdefault(k[len("timings_ms."):], []).append(float(v))
    print("  one pair, median ms by stage (1 process): "
          + ", ".join(f"{k} {np.median(v):.1f}" for k, v in stages.items()))
    print(f"  memory of one worker (peak RSS of a fresh process running one pair): "
          f"{worker_memory(clips[0], clips[1]):.0f} MiB")


if __name__ == "__main__":
    main()
