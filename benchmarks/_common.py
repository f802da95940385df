"""Helpers shared by the benchmark scripts: where the real clips are, and a median timer."""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = Path(os.environ.get("MOTIONVIEWER_SHARED_DATA", ROOT.parent / "shared" / "data"))


def shared(rel: str) -> Path:
    """Path of a real clip in ../shared/data; exits with a message when the folder is absent."""
    p = SHARED_DATA / rel
    if not p.is_file():
        sys.exit(f"benchmark needs the real clips: {p} not found (set MOTIONVIEWER_SHARED_DATA)")
    return p


def median_ms(fn, repeat=20, warmup=2):
    """Median wall time of ``fn()`` in ms over ``repeat`` runs after ``warmup`` runs; also returns the last value."""
    out = None
    for _ in range(warmup):
        out = fn()
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        times.append((time.perf_counter() - t) * 1e3)
    times.sort()
    return times[len(times) // 2], out


def paired_ms(fns, rounds=15, warmup=1):
    """Wall times (ms) of several functions taken in turns: per round each runs once, in an order
    that alternates between rounds. Returns one list of ``rounds`` times per function, round by
    round, and each function's last value.

    Against running each function's repeats back to back (:func:`median_ms`), this pairs the
    times: a round's ratio compares runs a few milliseconds apart, so the machine's own drift
    (this 2-core machine's speed has moved by up to 2x within minutes) cancels out of the ratio.
    """
    outs = [None] * len(fns)
    for _ in range(warmup):
        outs = [fn() for fn in fns]
    times = [[] for _ in fns]
    for r in range(rounds):
        order = range(len(fns)) if r % 2 == 0 else reversed(range(len(fns)))
        for i in order:
            t = time.perf_counter()
            outs[i] = fns[i]()
            times[i].append((time.perf_counter() - t) * 1e3)
    return times, outs


def row(label, value, unit="ms", note=""):
    print(f"  {label:<46} {value:>10.3f} {unit:<3} {note}")
