"""BVH reading and forward kinematics (issue 2): a 3,000-frame, 96-channel file.

Baseline, measured in the same run: numpy's own text parser (np.loadtxt) on the motion section
alone, with no hierarchy and no kinematics - the floor for getting the numbers off the disk.
Run: python benchmarks/load_bvh.py   Target: well under a second.
"""

from __future__ import annotations

import numpy as np

from _common import median_ms, row, shared
from motionviewer.core.io import load_motion
from motionviewer.core.io.bvh import forward_kinematics, read_bvh


def main():
    path = shared("cmu-142/142_08.bvh")
    bvh = read_bvh(path)
    print(f"{path.name}: {bvh.n_frames} frames, {bvh.motion.shape[1]} channels, {len(bvh.names)} joints")
    read_ms, _ = median_ms(lambda: read_bvh(path), repeat=5, warmup=1)
    fk_ms, _ = median_ms(lambda: forward_kinematics(bvh), repeat=5, warmup=1)
    total_ms, m = median_ms(lambda: load_motion(path), repeat=5, warmup=1)
    lines = path.read_text().splitlines()
    start = next(i for i, l in enumerate(lines) if l.strip().lower().startswith("frame time")) + 1
    base_ms, _ = median_ms(lambda: np.loadtxt(lines[start:]), repeat=5, warmup=1)
    row("read_bvh (parse hierarchy + motion)", read_ms, "ms")
    row("forward_kinematics", fk_ms, "ms")
    row("load_motion (read + FK + units)", total_ms, "ms", "target well under 1000 ms")
    row("baseline: np.loadtxt of the motion section only", base_ms, "ms", f"ratio {total_ms / base_ms:.2f}")


if __name__ == "__main__":
    main()
