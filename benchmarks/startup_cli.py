"""CLI start-up (issue 14): ``motionviewer synth`` on two 30 fps clips against the floor
``python -c "import numpy, scipy.linalg"``, fresh processes, interleaved, in the same run.

Prints both medians, the ratio (target <= 1.3), the stages inside the command, and the imports
that the command adds to the floor's (from ``python -X importtime``), the heaviest first, so a
regression names its module. Run: python benchmarks/startup_cli.py [--repeat 9]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _common import row, shared  # noqa: E402


def wall(cmd):
    t = time.perf_counter()
    out = subprocess.run(cmd, capture_output=True, text=True, check=True)
    return (time.perf_counter() - t) * 1e3, out


def imports(cmd):
    """{module: self microseconds} of every import of ``cmd`` (python -X importtime)."""
    out = subprocess.run([sys.executable, "-X", "importtime"] + cmd, capture_output=True, text=True, check=True)
    mods = {}
    for line in out.stderr.splitlines():
        parts = line.split("|")
        if len(parts) == 3 and parts[1].strip().isdigit():
            mods[parts[2].strip()] = int(parts[0].split(":")[1])
    return mods


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--repeat", type=int, default=9)
    args = p.parse_args()
    a = shared("bandai-walks/dataset-1_walk_normal_001.bvh")
    b = shared("bandai-walks/dataset-1_walk_old_001.bvh")
    floor_cmd = ["-c", "import numpy, scipy.linalg"]
    synth_cmd = ["-m", "motionviewer", "synth", str(a), str(b), "--json"]
    floor, synth = [], []
    for _ in range(args.repeat):  # interleaved, so the machine's load moves both alike
        floor.append(wall([sys.executable] + floor_cmd)[0])
        t, out = wall([sys.executable] + synth_cmd)
        synth.append(t)
    rec = json.loads(out.stdout)
    f, s = sorted(floor)[len(floor) // 2], sorted(synth)[len(synth) // 2]
    print(f"motionviewer synth on Bandai normal + old (30 fps), fresh process each run, median of {args.repeat}")
    row("python -c 'import numpy, scipy.linalg' (floor)", f, "ms")
    row("motionviewer synth --json", s, "ms", f"ratio {s / f:.2f} (target <= 1.3)")
    print("  stages inside the command (ms): " + ", ".join(f"{k} {v:.1f}" for k, v in rec["timings_ms"].items()))
    base = imports(floor_cmd)
    extra = {m: t for m, t in imports(synth_cmd).items() if m not in base}
    by_package = {}
    for m, t in extra.items():
        key = ".".join(m.split(".")[:2]) if m.startswith(("scipy.", "motionviewer.")) else m.split(".")[0]
        by_package[key] = by_package.get(key, 0) + t
    top = sorted(((t, m) for m, t in by_package.items()), reverse=True)[:10]
    print(f"  imports beyond the floor's: {len(extra)} modules, {sum(extra.values()) / 1e3:.0f} ms of their own time; "
          "heaviest: " + ", ".join(f"{m} {t / 1e3:.0f}" for t, m in top))


if __name__ == "__main__":
    main()
