"""BVH reading and forward kinematics (issues 2, 14 and 15): a 3,000-frame, 96-channel CMU take
(120 fps) and a 195-frame, 132-channel Bandai-Namco walk (30 fps).

Baseline, measured in the same run: numpy's own text parser (np.loadtxt) on the motion section
alone, with no hierarchy and no kinematics - the floor for getting the numbers off the disk.
Issue 14's target: load_motion (read + FK + units) within 3x of it, in the process's CPU time
(wall time is printed too: on the shared machine a 5 ms read is often pre-empted where a 1.5 ms
baseline is not). The timings are interleaved (one run of each step per round), so a burst of
load falls on all of them alike; the ratio is the median of the rounds' ratios, with its range.
Issue 15's: peak memory of
``info`` on a 100,000-frame file within about 3x the float64 size of its frame data (measured in
a fresh process, as its peak RSS minus the RSS of the same process before reading).
Run: python benchmarks/load_bvh.py   (the machine is shared: figures are noisy, ratios less so)
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time

import numpy as np

from _common import row, shared
from motionviewer.core.io import load_motion
from motionviewer.core.io.bvh import forward_kinematics, read_bvh

_PEAK = """
import resource, sys
from motionviewer.core.io import load_motion
import numpy, scipy.linalg  # everything the reader imports, before the baseline
before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
m = load_motion(sys.argv[1])
after = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(before * 1024, after * 1024, m.n_frames)
"""


def big_file(src, n_frames, folder):
    """``src`` with its frame block repeated to ``n_frames`` frames."""
    text = src.read_text()
    head, _, body = text.partition("MOTION")
    lines = body.splitlines()
    start = next(i for i, ln in enumerate(lines) if ln.strip().lower().startswith("frame time"))
    rows = [ln for ln in lines[start + 1:] if ln.strip()]
    out = os.path.join(folder, "big.bvh")
    with open(out, "w") as fh:
        fh.write(head + "MOTION\n" + f"Frames: {n_frames}\n" + lines[start] + "\n")
        for k in range(n_frames):
            fh.write(rows[k % len(rows)] + "\n")
    return out, len(rows[0].split())


def peak_memory(path):
    out = subprocess.run([sys.executable, "-c", _PEAK, path], capture_output=True, text=True, check=True)
    before, after, n = (int(x) for x in out.stdout.split())
    return after - before, n


def _time(fn):
    """(wall ms, CPU ms) of ``fn()``: the process's CPU time leaves out the time the other
    processes on the shared machine hold the cores, which swamps a 5 ms read in wall time."""
    t, c = time.perf_counter(), time.process_time()
    fn()
    return (time.perf_counter() - t) * 1e3, (time.process_time() - c) * 1e3


def clip_figures(path, rounds=15):
    """Median ms of each step and the median (min, max) ratio of load_motion to the baseline,
    in CPU time and in wall time."""
    bvh = read_bvh(path)
    print(f"{path.name}: {bvh.n_frames} frames, {bvh.motion.shape[1]} channels, {len(bvh.names)} joints")
    lines = path.read_text().splitlines()
    start = next(i for i, l in enumerate(lines) if l.strip().lower().startswith("frame time")) + 1
    steps = {"read": lambda: read_bvh(path), "fk": lambda: forward_kinematics(bvh),
             "load": lambda: load_motion(path), "base": lambda: np.loadtxt(lines[start:])}
    wall = {k: [] for k in steps}
    cpu = {k: [] for k in steps}
    for r in range(rounds + 1):
        for k, fn in steps.items():
            w, c = _time(fn)
            if r:  # the first round warms the caches
                wall[k].append(w)
                cpu[k].append(c)
    med = {k: float(np.median(v)) for k, v in cpu.items()}
    ratio = np.array(cpu["load"]) / np.array(cpu["base"])
    wall_ratio = np.array(wall["load"]) / np.array(wall["base"])
    read_ratio = np.array(cpu["read"]) / np.array(cpu["base"])
    print("  CPU time of this process (wall time after the target)")
    row("read_bvh (parse hierarchy + motion)", med["read"], "ms", f"ratio {np.median(read_ratio):.2f}")
    row("forward_kinematics (positions + rotations)", med["fk"], "ms")
    row("load_motion (read + FK + units)", med["load"], "ms",
        f"ratio {np.median(ratio):.2f} (rounds {ratio.min():.2f}-{ratio.max():.2f}; target <= 3); "
        f"wall: {np.median(wall_ratio):.2f}, of the fastest runs {min(wall['load']) / min(wall['base']):.2f}")
    row("baseline: np.loadtxt of the motion section only", med["base"], "ms")


def main():
    clip_figures(shared("cmu-142/142_08.bvh"))
    clip_figures(shared("bandai-walks/dataset-1_walk_normal_001.bvh"), rounds=41)
    path = shared("cmu-142/142_08.bvh")
    with tempfile.TemporaryDirectory() as tmp:
        big, n_channels = big_file(path, 100_000, tmp)
        size = os.path.getsize(big)
        grown, n = peak_memory(big)
        data = n * n_channels * 8
        print(f"100,000-frame copy: {size / 2**20:.0f} MiB of text, frame data {data / 2**20:.0f} MiB as float64")
        row("load_motion peak memory growth", grown / 2**20, "MiB", f"{grown / data:.2f}x the frame data (target about 3)")


if __name__ == "__main__":
    main()
