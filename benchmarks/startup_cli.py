"""CLI start-up (issue 14): ``motionviewer synth`` on two 30 fps clips against the floor
``python -c "import numpy, scipy.linalg"``, fresh processes, interleaved, in the same run.

Prints both medians, the ratio (target <= 1.3), the stages inside the command, and the imports
that the command adds to the floor's (from ``python -X importtime``), the heaviest first, so a
regression names its module. Run: python benchmarks/startup_cli.py [--repeat 9]

Wall time and the children's CPU time (user + system) are both printed: on the shared machine
the other processes' load stretches wall time, more for the longer command. Two settings, each
measured against its own floor: with bytecode cached (the default for an installed package or a
checkout: Python writes ``__pycache__`` on the first run; here into a temporary
PYTHONPYCACHEPREFIX after one warm-up run of each command) and without it
(PYTHONDONTWRITEBYTECODE=1, as some sandboxes and CI images set: then every motionviewer module
is compiled from source on every start, about 100 ms here, while numpy and scipy keep the
bytecode their wheels installed).

``synth`` starts its BLAS libraries with one thread (motionviewer/core/blas.py: OpenBLAS's second
thread spins for ~170 ms of CPU at start-up), which the floor's plain command does not: the target
is against the floor as the issue defines it, and the ratio to the floor run with
``OPENBLAS_NUM_THREADS=1`` (the same start for both) is printed beside it, so the gain that is
only the thread's is not mistaken for less work.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _common import row, shared  # noqa: E402


def wall(cmd, env):
    """(wall ms, CPU ms of the child: user + system), and the completed process."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    out = subprocess.run(cmd, capture_output=True, text=True, check=True, env=env)
    ms = (time.perf_counter() - t) * 1e3
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime) * 1e3
    return (ms, cpu), out


def environment(cache_dir):
    """The subprocess environment: bytecode cached in ``cache_dir``, or none if it is None."""
    env = dict(os.environ)
    if cache_dir is None:
        env["PYTHONDONTWRITEBYTECODE"] = "1"
        env.pop("PYTHONPYCACHEPREFIX", None)
    else:
        env.pop("PYTHONDONTWRITEBYTECODE", None)
        env["PYTHONPYCACHEPREFIX"] = cache_dir
    return env


def compare(floors, synth_cmd, repeat, env):
    """{(floor label, "wall" | "cpu"): (floor median ms, synth median ms, sorted per-round ratios,
    ratio of the fastest runs)} for each floor of ``floors`` ({label: (command, extra environment)}),
    all interleaved so the machine's load moves them alike; and synth's last output. CPU time
    leaves out the time other processes hold the cores."""
    runs = {label: (cmd, {**env, **extra}) for label, (cmd, extra) in floors.items()}
    runs["synth"] = (synth_cmd, env)
    for cmd, e in runs.values():  # warm-up: fills the bytecode cache and the OS file cache
        wall([sys.executable] + cmd, e)
    times = {label: [] for label in runs}
    for _ in range(repeat):
        for label, (cmd, e) in runs.items():
            t, out = wall([sys.executable] + cmd, e)
            times[label].append(t)
    figures = {}
    for label in floors:
        for i, kind in enumerate(("wall", "cpu")):
            f, s = [x[i] for x in times[label]], [x[i] for x in times["synth"]]
            ratios = sorted(a / b for a, b in zip(s, f))
            figures[label, kind] = (float(np.median(f)), float(np.median(s)), ratios, min(s) / min(f))
    return figures, out


def imports(cmd, env):
    """{module: self microseconds} of every import of ``cmd`` (python -X importtime)."""
    out = subprocess.run([sys.executable, "-X", "importtime"] + cmd, capture_output=True, text=True, check=True, env=env)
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
    floors = {"floor": (floor_cmd, {}), "floor, one BLAS thread": (floor_cmd, {"OPENBLAS_NUM_THREADS": "1"})}
    synth_cmd = ["-m", "motionviewer", "synth", str(a), str(b), "--json"]
    print(f"motionviewer synth on Bandai normal + old (30 fps), fresh process each run, median of {args.repeat}")
    with tempfile.TemporaryDirectory() as cache:
        for label, cache_dir in (("bytecode cached", cache), ("no bytecode cache", None)):
            figures, out = compare(floors, synth_cmd, args.repeat, environment(cache_dir))
            print(f" {label}:")
            for kind in ("wall", "cpu"):
                notes = []
                for floor in floors:
                    f, s, ratios, best = figures[floor, kind]
                    row(f"{floor}, {kind} time", f, "ms")
                    notes.append(f"{np.median(ratios):.2f} to the {floor} (rounds {ratios[0]:.2f}-{ratios[-1]:.2f}, "
                                 f"fastest runs {best:.2f})")
                row(f"motionviewer synth --json, {kind} time", s, "ms", "ratio " + notes[0] + ", target <= 1.3")
                row("", s, "ms", "ratio " + notes[1])
            rec = json.loads(out.stdout)
            print("  stages inside the command (ms): " + ", ".join(f"{k} {v:.1f}" for k, v in rec["timings_ms"].items()))
        base = imports(floor_cmd, environment(cache))
        extra = {m: t for m, t in imports(synth_cmd, environment(cache)).items() if m not in base}
    by_package = {}
    for m, t in extra.items():
        key = ".".join(m.split(".")[:2]) if m.startswith(("scipy.", "motionviewer.")) else m.split(".")[0]
        by_package[key] = by_package.get(key, 0) + t
    top = sorted(((t, m) for m, t in by_package.items()), reverse=True)[:10]
    print(f"  imports beyond the floor's (bytecode cached): {len(extra)} modules, {sum(extra.values()) / 1e3:.0f} ms of their own time; "
          "heaviest: " + ", ".join(f"{m} {t / 1e3:.0f}" for t, m in top))


if __name__ == "__main__":
    main()
