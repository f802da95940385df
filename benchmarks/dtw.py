"""DTW speed, memory and start-up (issue 14): the exact anti-diagonal kernel against dtaidistance.

For 600 x 600 up to 10,000 x 10,000 frames (real left-ankle heights of CMU 142 at 120 fps, tiled
for the longest), each kernel runs in a fresh process, which reports the time per cell (best of
3, and the first call: the kernel keeps its direction buffer for the next call, because touching
fresh pages costs more than the DTW here), the memory the calls added to the process's peak RSS,
and the start-up penalty (import plus first call, minus a warm call). Also: paths against the numpy oracle on the real signals and on
1,000 random integer-valued pairs (ties), for both kernels. The machine is shared (2 cores):
read the ratios, measured in the same run, more than the absolute numbers.

Run: python benchmarks/dtw.py [--sizes 600,2000,5000,10000]  (dtaidistance: pip install -e ".[bench]")
Targets: <= 1.5 ns/cell, <= 1 byte/cell extra, start-up <= 0.2 s.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)


def ankle_signal(n):
    from _common import shared
    from motionviewer.core.io import load_motion
    from motionviewer.core.preprocess import split_root
    from motionviewer.core.skeleton import map_to_canonical

    parts = []
    for clip in ("142_08", "142_09", "142_02"):
        m = map_to_canonical(load_motion(shared(f"cmu-142/{clip}.bvh")))  # 120 fps, not resampled
        local, _ = split_root(m)
        parts.append(local[:, m.joint_names.index("l_ankle"), 1])
    s = np.concatenate(parts)
    return np.resize(s, 2 * n)  # tiled where the clips are shorter


def one(kernel, n):
    """Run in a fresh process: prints JSON with ns/cell, added peak memory and start-up."""
    t0 = time.perf_counter()
    if kernel == "kernel":
        from motionviewer.core import dtw_kernel

        def fn(a, b):
            return dtw_kernel.dtw_path(a, b)
    elif kernel == "cost-only":
        from motionviewer.core import dtw_kernel

        def fn(a, b):
            return dtw_kernel.dtw_cost(a, b)
    else:
        from dtaidistance import dtw as dd
        from dtaidistance import dtw_cc  # noqa: F401 - the C module, without dtaidistance's matplotlib probe

        def fn(a, b):
            return dd.warping_path(a, b, use_c=True, include_distance=True)
    t_import = time.perf_counter() - t0
    s = np.load(os.environ["DTW_SIGNAL"])
    a, b = s[:n].copy(), s[n:2 * n].copy()
    small_a, small_b = a[:600].copy(), b[:600].copy()
    t0 = time.perf_counter()
    fn(small_a, small_b)
    t_first = time.perf_counter() - t0
    t0 = time.perf_counter()
    fn(small_a, small_b)
    t_warm = time.perf_counter() - t0
    rss0 = reset_peak_rss()
    times = []
    for _ in range(3 if n <= 5000 else 2):
        t0 = time.perf_counter()
        fn(a, b)
        times.append(time.perf_counter() - t0)
    print(json.dumps({"ns_per_cell": min(times) / n / n * 1e9, "first_ns_per_cell": times[0] / n / n * 1e9,
                      "bytes_per_cell": (peak_rss() - rss0) / n / n,
                      "startup_s": t_import + t_first - t_warm, "import_s": t_import}))


def _status(key):
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith(key + ":"):
                return int(line.split()[1]) * 1024
    raise RuntimeError(f"no {key} in /proc/self/status")


def reset_peak_rss():
    """Reset the peak RSS (Linux's clear_refs 5) and return the current RSS in bytes."""
    with open("/proc/self/clear_refs", "w") as fh:
        fh.write("5")
    return _status("VmRSS")


def peak_rss():
    return _status("VmHWM")


def fresh(kernel, n, signal_file):
    env = dict(os.environ, DTW_SIGNAL=signal_file)
    out = subprocess.run([sys.executable, __file__, "--one", kernel, str(n)], capture_output=True, text=True,
                         env=env, check=True)
    return json.loads(out.stdout)


def tie_check(count=1000):
    from dtaidistance import dtw as dd

    from motionviewer.core import dtw_kernel
    from motionviewer.core.dtw import dtw_numpy

    rng = np.random.default_rng(14)
    diff = {"kernel": 0, "dtaidistance": 0}
    for _ in range(count):
        n, m = rng.integers(2, 40, 2)
        a, b = rng.integers(0, 4, n).astype(float), rng.integers(0, 4, m).astype(float)
        path = dtw_numpy(a, b)[1]
        diff["kernel"] += not np.array_equal(dtw_kernel.dtw_path(a, b)[1], path)
        diff["dtaidistance"] += not np.array_equal(np.asarray(dd.warping_path(a, b, use_c=True)), path)
    return diff


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--one", nargs=2, metavar=("KERNEL", "N"))
    p.add_argument("--sizes", default="600,2000,5000,10000")
    args = p.parse_args()
    if args.one:
        return one(args.one[0], int(args.one[1]))
    from motionviewer.core import dtw_kernel

    if not dtw_kernel.available():
        sys.exit("the compiled DTW kernel is not built: pip install -e .")
    sizes = [int(x) for x in args.sizes.split(",")]
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        signal_file = os.path.join(tmp, "signal.npy")
        np.save(signal_file, ankle_signal(max(sizes)))
        print("DTW with path, exact; fresh process per row (ns/cell best of 3, extra peak RSS, start-up)")
        print(f"  {'frames':>14} {'kernel (first call)':>34} {'cost-only':>11} {'dtaidistance C':>22} {'speed-up':>9}")
        for n in sizes:
            k, c, d = (fresh(x, n, signal_file) for x in ("kernel", "cost-only", "dtaidistance"))
            print(f"  {n:>6} x {n:<6} {k['ns_per_cell']:7.2f} ns ({k['first_ns_per_cell']:5.2f}) {k['bytes_per_cell']:5.2f} B/cell "
                  f"{c['ns_per_cell']:7.2f} ns {d['ns_per_cell']:7.2f} ns {d['bytes_per_cell']:5.2f} B/cell "
                  f"{d['ns_per_cell'] / k['ns_per_cell']:8.1f}x")
        print(f"  start-up in a fresh process (import + first call - warm call): kernel {k['startup_s'] * 1e3:.1f} ms "
              f"(import {k['import_s'] * 1e3:.1f} ms), dtaidistance {d['startup_s'] * 1e3:.1f} ms "
              f"(import {d['import_s'] * 1e3:.1f} ms)")
    from motionviewer.core.dtw import dtw_numpy

    s = ankle_signal(600)
    same = np.array_equal(dtw_kernel.dtw_path(s[:600], s[600:])[1], dtw_numpy(s[:600], s[600:])[1])
    print(f"  real 600 x 600 signals: kernel path identical to the numpy oracle: {same}")
    diff = tie_check()
    print(f"  1,000 random integer-valued pairs (ties): paths differing from the oracle: kernel {diff['kernel']}, "
          f"dtaidistance {diff['dtaidistance']}")


if __name__ == "__main__":
    main()
