"""The whole ``motionviewer synth`` command on two real 30 fps clips, start-up included (issue 2).

Runs the command as a fresh process several times and reports the median wall time, against the
bare start-up of a Python process that imports numpy and scipy (the floor any such command pays),
measured in the same run. Run: python benchmarks/synth_cli.py   Target: under 2 s.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time

from _common import row, shared


def wall(cmd, repeat=5):
    times = []
    out = None
    for _ in range(repeat):
        t = time.perf_counter()
        out = subprocess.run(cmd, capture_output=True, text=True, check=True)
        times.append((time.perf_counter() - t) * 1e3)
    times.sort()
    return times[len(times) // 2], out.stdout


def main():
    a = shared("bandai-walks/dataset-1_walk_normal_001.bvh")
    b = shared("bandai-walks/dataset-1_walk_old_001.bvh")
    base_ms, _ = wall([sys.executable, "-c", "import numpy, scipy.linalg"])
    synth_ms, out = wall([sys.executable, "-m", "motionviewer", "synth", str(a), str(b), "--json"])
    rec = json.loads(out)
    print("motionviewer synth on Bandai normal + old (30 fps, 195 and 285 frames), fresh process each run")
    row("motionviewer synth --json (median of 5)", synth_ms, "ms", "target < 2000 ms")
    row("python -c 'import numpy, scipy.linalg' (floor)", base_ms, "ms", f"ratio {synth_ms / base_ms:.2f}")
    print("  stages inside the command (ms): " + ", ".join(f"{k} {v:.1f}" for k, v in rec["timings_ms"].items()))
    c = shared("cmu-142/142_08.bvh")
    d = shared("cmu-142/142_02.bvh")
    cmu_ms, out = wall([sys.executable, "-m", "motionviewer", "synth", str(c), str(d), "--json"], repeat=3)
    row("same on CMU 142_08 + 142_02 (120 fps, 3033/1882 fr.)", cmu_ms, "ms")


if __name__ == "__main__":
    main()
