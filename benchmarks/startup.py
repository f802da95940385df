"""Viewer start-up (issue 12, item 7): time to first paint and to live viewports, fresh processes.

Each run starts ``python -m motionviewer view`` (the demo pair) with ``MOTIONVIEWER_STARTUP_LOG``
set: the splash logs its first paint event, the main window its first paint with the viewports
built (``live``), and the first synthesised result on screen (``clips``); with
``MOTIONVIEWER_STARTUP_QUIT`` the viewer exits after that. Times are from just before the process
is spawned (wall clock). The floor, measured interleaved in the same run so the machine's load
moves both alike, is a fresh ``python -c "import qtpy.QtWidgets, pyvista, pyvistaqt"``.
Targets: first paint <= 1 s; live <= floor + 1 s (issue 23; issue 12 aimed at + 0.5 s), each run
checked against the floor measured beside it.

Needs a display with OpenGL: run  xvfb-run -a -s "-screen 0 1920x1080x24" python benchmarks/startup.py
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def floor_s():
    t = time.time()
    subprocess.run([sys.executable, "-c", "import qtpy.QtWidgets, pyvista, pyvistaqt"], check=True)
    return time.time() - t


def viewer_s(timeout_s=120.0):
    """{event: seconds after spawn} of one viewer start."""
    with tempfile.TemporaryDirectory() as tmp:
        log = os.path.join(tmp, "startup.log")
        env = dict(os.environ, MOTIONVIEWER_STARTUP_LOG=log, MOTIONVIEWER_STARTUP_QUIT="1",
                   # fresh settings, so a saved pair or geometry on this machine does not change the run
                   XDG_CONFIG_HOME=tmp, PYTHONPATH=os.pathsep.join(filter(None, [ROOT, os.environ.get("PYTHONPATH")])))
        t = time.time()
        subprocess.run([sys.executable, "-m", "motionviewer", "view"], env=env, check=True, timeout=timeout_s,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        with open(log, encoding="utf-8") as fh:
            return {name: float(at) - t for name, at in (line.split() for line in fh)}


def median(xs):
    xs = sorted(xs)
    n = len(xs)
    return xs[n // 2] if n % 2 else 0.5 * (xs[n // 2 - 1] + xs[n // 2])


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=5)
    args = p.parse_args()
    if not os.environ.get("DISPLAY"):
        sys.exit('needs a display: xvfb-run -a -s "-screen 0 1920x1080x24" python benchmarks/startup.py')
    floor, runs = [], []
    floor_s()  # warm the file cache once, for both
    for _ in range(args.repeat):  # interleaved
        floor.append(floor_s())
        runs.append(viewer_s())
    f = median(floor)
    try:
        load = os.getloadavg()[0]
    except OSError:
        load = float("nan")
    print(f"motionviewer view (demo pair), fresh process each run, median of {args.repeat}; load {load:.1f}")
    print(f"  {'import qtpy.QtWidgets, pyvista, pyvistaqt (floor)':<52} {f:7.2f} s")
    for name, label, target in [("first_paint", "first paint (splash)", "target <= 1 s"),
                                ("live", "live viewports (main window painted)", f"target <= floor + 1 = {f + 1.0:.2f} s"),
                                ("clips", "demo pair synthesised and shown", "")]:
        xs = [r[name] for r in runs if name in r]
        if not xs:
            print(f"  {label:<52}  (not logged)")
            continue
        m = median(xs)
        print(f"  {label:<52} {m:7.2f} s  ratio to floor {m / f:.2f}  (min {min(xs):.2f}, max {max(xs):.2f})  {target}")
    live = [r["live"] - fl for r, fl in zip(runs, floor) if "live" in r]
    if live:
        print(f"  live minus the floor of the same round: median {median(live):+.2f} s, worst {max(live):+.2f} s"
              f"  target <= +1 s: {'met' if median(live) <= 1.0 else 'NOT met'}")
    stages = ["first_paint", "imported", "built", "live", "clips"]
    steps = [f"{b} +{median([r[b] - r[a] for r in runs if a in r and b in r]):.2f}" for a, b in zip(stages, stages[1:])]
    print("  stages (median s after the previous): " + ", ".join(steps))


if __name__ == "__main__":
    main()
