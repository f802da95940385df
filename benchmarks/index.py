"""The style index (issue 25): build time per clip, query time against library size, the share of
candidates the lower bounds prune, and the exhaustive search in the same run.

1. ``motionviewer index`` on the real walks (Bandai's 8, CMU 142's 3), one process: build time
   per clip; then ``similar QUERY CLIPS...`` (the exhaustive search, reading every clip) against
   ``similar QUERY --index LIB`` on the same clips, whole processes, and that their hits agree.
2. Libraries of 2, 10, 100, 1,000 and 10,000 entries made of copies of those rows with jittered
   timing (each copy the clip's bone directions time-warped by a random speed of 0.85-1.15 and a
   slow sinusoidal wobble of up to 3 frames, so every copy is a different DTW problem); for each,
   the whole-process ``similar QUERY --index LIB --top 5`` time and its extra cost over the
   2-entry library, in turns with it (``--runs`` rounds, medians; the done-when: at most 0.5 s at
   1,000+ entries), the share pruned, and, in this process, the exhaustive DTW over the same library (``prune=False``) with
   the check that the hits and distances are the same.

The machine has 2 cores shared with other work: read the differences and ratios of the same run.
Run: python benchmarks/index.py [--sizes 2,10,100,1000,10000] [--runs 3] [--query bandai-walks/...]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _common import SHARED_DATA, row, shared  # noqa: E402

from motionviewer import index  # noqa: E402

ENV = dict(os.environ, PYTHONPATH=os.pathsep.join([str(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))),
                                                    os.environ.get("PYTHONPATH", "")]))


def cli(*args: str) -> tuple[float, str]:
    """Wall time (s) and stdout of one whole ``motionviewer`` process."""
    t = time.perf_counter()
    out = subprocess.run([sys.executable, "-m", "motionviewer", *args], capture_output=True, text=True, env=ENV)
    dt = time.perf_counter() - t
    if out.returncode:
        sys.exit(f"motionviewer {' '.join(args)} failed: {out.stderr.strip()}")
    return dt, out.stdout


def jittered(bones: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """``bones`` (F, J, 3) time-warped: a random overall speed and a slow wobble, linearly interpolated."""
    F = len(bones)
    speed = rng.uniform(0.85, 1.15)
    n = max(2, int(round((F - 1) / speed)) + 1)
    t = np.arange(n) * speed
    t = t + rng.uniform(0, 3) * np.sin(2 * np.pi * t / max(F, 2) * rng.uniform(1, 3) + rng.uniform(0, 2 * np.pi))
    t = np.clip(t, 0, F - 1)
    lo = np.floor(t).astype(int)
    hi = np.minimum(lo + 1, F - 1)
    w = (t - lo)[:, None, None]
    return bones[lo] * (1 - w) + bones[hi] * w


def synthetic(lib: index.Library, n: int, path: str, seed: int = 0) -> None:
    """A library of ``n`` jittered copies of ``lib``'s rows (round robin), written to ``path``."""
    rng = np.random.default_rng(seed)
    ok = lib.ok()
    rows = []
    for k in range(n):
        i = ok[k % len(ok)]
        r = lib.rows[i]
        b = jittered(lib.bones([i])[0], rng)
        rows.append(dict(r, path=f"{r['path']}#copy{k}", n_frames=len(b), bones=b, size=None, mtime_ns=None,
                         **index._stats(b, r["joints"], r["parents"], np.asarray(r["lengths"]))))
    index._write_library(path, rows, lib.meta)


def median_cli(runs: int, *args: str) -> tuple[float, str]:
    times, out = [], ""
    for _ in range(runs):
        dt, out = cli(*args)
        times.append(dt)
    return float(np.median(times)), out


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--sizes", default="2,10,100,1000,10000")
    p.add_argument("--runs", type=int, default=6, help="rounds of whole-process queries per size, in turns with the smallest")
    p.add_argument("--query", default="bandai-walks/dataset-1_walk_normal_001.bvh")
    p.add_argument("--exhaustive-max", type=int, default=1000,
                   help="largest library the in-process exhaustive DTW runs on (it is linear in the size)")
    args = p.parse_args()
    query = str(shared(args.query))
    clips = sorted(str(x) for d in ("bandai-walks", "cmu-142") for x in (SHARED_DATA / d).glob("*.bvh"))
    tmp = tempfile.mkdtemp(prefix="mv-index-bench-")
    real = os.path.join(tmp, "real.mvindex")

    print(f"build: motionviewer index on {len(clips)} real walks (one process)")
    dt, out = cli("index", *clips, "--out", real, "--json", "--no-progress")
    s = json.loads(out)
    row("whole process", dt * 1e3, "ms")
    row("per clip (the run's own time / clips)", s["ms_per_clip"], "ms")
    dt2, _ = cli("index", *clips, "--out", real, "--json", "--no-progress")
    row("re-run, nothing changed (whole process)", dt2 * 1e3, "ms")

    print(f"\nthe real clips, query {os.path.basename(query)}, whole processes (median of {args.runs})")
    t_ex, out_ex = median_cli(args.runs, "similar", query, *clips, "--top", "5", "--json", "--no-progress")
    t_ix, out_ix = median_cli(args.runs, "similar", query, "--index", real, "--top", "5", "--json")
    same = [(h["clip"], h["distance_mm"]) for h in json.loads(out_ex)["hits"]] == \
           [(h["clip"], h["distance_mm"]) for h in json.loads(out_ix)["hits"]]
    row("similar QUERY CLIPS... (exhaustive)", t_ex * 1e3, "ms")
    row("similar QUERY --index LIB", t_ix * 1e3, "ms", f"x{t_ex / t_ix:.1f} faster; same hits: {same}")

    lib = index.read_library(real)
    print(f"\nquery time against library size (jittered copies of the {len(lib.ok())} walks; whole process, "
          f"medians of {args.runs} rounds; top 5)")
    print(f"  {'entries':>8} {'query s':>8} {'extra s':>8} {'pruned':>7} {'DTWs':>6} {'query+LB1 ms':>16} "
          f"{'read+LB2 ms':>10} {'DTW ms':>8} {'exhaustive s':>13} {'same':>5}")
    sizes = [int(x) for x in args.sizes.split(",")]
    base_path = os.path.join(tmp, f"lib{sizes[0]}.mvindex")
    synthetic(lib, sizes[0], base_path)
    for n in sizes:
        path = os.path.join(tmp, f"lib{n}.mvindex")
        if n != sizes[0]:
            synthetic(lib, n, path)
        # in turns with the smallest library, so that the machine's drift (2 shared cores whose
        # load moves by 2-4x within minutes) cancels out of the difference
        pairs = []
        for r in range(args.runs):
            first, second = (path, base_path) if r % 2 else (base_path, path)
            t1, o1 = cli("similar", query, "--index", first, "--top", "5", "--json")
            t2, o2 = cli("similar", query, "--index", second, "--top", "5", "--json")
            t_n, t_b, out = (t2, t1, o2) if first == base_path else (t1, t2, o1)
            pairs.append((t_n, t_b))
        t_q = float(np.median([a for a, _ in pairs]))
        extra = float(np.median([a - b for a, b in pairs]))
        st = json.loads(out)["search"]
        ex_s, same_txt = float("nan"), "-"
        if n <= args.exhaustive_max:
            big = index.read_library(path)
            t = time.perf_counter()
            ex, _, _ = index.search(big, query, top=5, prune=False)
            ex_s = time.perf_counter() - t
            same_txt = str([(h["clip"], h["distance_mm"]) for h in ex] ==
                           [(h["clip"], h["distance_mm"]) for h in json.loads(out)["hits"]])
            del big
        print(f"  {n:>8} {t_q:>8.3f} {extra:>8.3f} {st['pruned']:>7.1%} {st['dtw']:>6} "
              f"{st['ms']['query_and_bounds']:>16.1f} {st['ms']['read_and_exact_bounds']:>10.1f} {st['ms']['dtw']:>8.1f} {ex_s:>13.3f} {same_txt:>5}")
        if n != sizes[0]:
            shutil.rmtree(path)
    shutil.rmtree(tmp)
    print(f"\n(extra: the median over the rounds of this size's query time less the {sizes[0]}-entry library's, "
          "run in turns; the in-process figures are the last round's)")


if __name__ == "__main__":
    main()
