"""DTW speed (issue 2): 600 x 600 frames with path, exact.

Compares the kernel motionviewer uses (dtaidistance's C code, use_c=True) with the numpy
oracle and with dtaidistance's pure-Python default, on real left-ankle height signals, and checks
that they agree path for path. Run: python benchmarks/dtw.py   Target: under 5 ms.
"""

from __future__ import annotations

import time

import numpy as np

from _common import median_ms, row, shared
from motionviewer.core.dtw import align, dtw_numpy
from motionviewer.core.io import load_motion
from motionviewer.core.preprocess import resample, split_root
from motionviewer.core.skeleton import map_to_canonical


def ankle(path, n):
    m = resample(map_to_canonical(load_motion(path)), 30)
    local, _ = split_root(m)
    return local[:n, m.joint_names.index("l_ankle"), 1].copy()


def main():
    t = time.perf_counter()
    import dtaidistance.dtw  # noqa: F401

    import_ms = (time.perf_counter() - t) * 1e3
    a = ankle(shared("cmu-142/142_08.bvh"), 600)
    b = ankle(shared("cmu-142/142_09.bvh"), 600)
    print(f"DTW with path, {len(a)} x {len(b)} frames (CMU 142_08 vs 142_09 left-ankle height)")
    c_ms, al = median_ms(lambda: align(a, b), repeat=30)
    np_ms, (cost, path) = median_ms(lambda: dtw_numpy(a, b), repeat=5)
    from dtaidistance import dtw as dd

    t = time.perf_counter()
    py_path = dd.warping_path(a, b, use_c=False)
    py_ms = (time.perf_counter() - t) * 1e3
    same = np.array_equal(al.path, path) and np.array_equal(al.path, np.asarray(py_path))
    row("motionviewer align (dtaidistance C)", c_ms, "ms", "target < 5 ms")
    row("numpy min-plus scan (test oracle)", np_ms, "ms", f"ratio C/numpy {c_ms / np_ms:.3f}")
    row("dtaidistance default use_c=False (pure Python)", py_ms, "ms", f"ratio C/python {c_ms / py_ms:.4f}")
    row("import dtaidistance", import_ms, "ms", "(start-up cost, paid once per process)")
    print(f"  paths identical: {same}; cost {al.cost:.6g} vs oracle {cost:.6g}")
    w_ms, _ = median_ms(lambda: align(a, b, window=60), repeat=30)
    row("with a Sakoe-Chiba window of 60 frames", w_ms, "ms")


if __name__ == "__main__":
    main()
