"""What ``synth`` loads at start-up (issue 14, item 5; the figures are benchmarks/startup_cli.py's):
none of the scipy sub-packages it once imported for one small function, and BLAS libraries that
start with one thread (motionviewer/core/blas.py), the thread variables kept for the whole command
(a scipy loaded later reads them)."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

#: scipy sub-packages ``synth`` does without (core/lite.py), each 75-460 ms of a fresh process
HEAVY_SCIPY = ("scipy.optimize", "scipy.ndimage", "scipy.interpolate", "scipy.spatial", "scipy.signal")

# runs the CLI in a fresh process, then reports what it loaded and how BLAS was set
_PROBE = """
import json, os, sys
from motionviewer import cli
status = cli.main(sys.argv[1:])
from threadpoolctl import threadpool_info
print(json.dumps({"status": status, "modules": sorted(sys.modules),
                  "blas_threads": [i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"],
                  "os_threads": len(os.listdir("/proc/self/task")) if os.path.isdir("/proc/self/task") else None,
                  "env": {k: os.environ.get(k) for k in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")}}))
"""


def _probe(args, env=None):
    e = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")}
    e.update(env or {})
    out = subprocess.run([sys.executable, "-c", _PROBE, *args], capture_output=True, text=True, env=e, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.fixture(scope="module")
def pair(shared_data):
    return [str(shared_data / "bandai-walks/dataset-1_walk_normal_001.bvh"),
            str(shared_data / "bandai-walks/dataset-1_walk_old_001.bvh")]


@pytest.mark.parametrize("out", [None, "x.bvh", "x.glb"])
def test_synth_imports_no_heavy_scipy_package(pair, tmp_path, out):
    args = ["synth", *pair, "--json"] + (["--out", str(tmp_path / out)] if out else [])
    rec = _probe(args)
    assert rec["status"] == 0
    assert [m for m in rec["modules"] if m.startswith(HEAVY_SCIPY)] == []
    # nor scipy itself: the default decomposition's least squares are numpy's (about 150 ms saved)
    assert [m for m in rec["modules"] if m == "scipy" or m.startswith("scipy.")] == []


def test_scipy_loaded_later_gets_the_one_thread_limit_too():
    """The IHT step imports scipy.linalg when it first runs, after the process limited BLAS:
    scipy's own OpenBLAS must be limited as well."""
    code = """
import json, numpy as np
from motionviewer.core.blas import limit_blas_threads
from motionviewer.core.decomposition import decompose
limit_blas_threads()
X = np.random.default_rng(0).standard_normal((80, 30)); X -= X.mean(0)
decompose(X, 4, 0.3, solver="iht")
from threadpoolctl import threadpool_info
import sys
print(json.dumps({"scipy": "scipy.linalg" in sys.modules,
                  "threads": [i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"]}))
"""
    e = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=e, check=True)
    rec = json.loads(out.stdout.strip().splitlines()[-1])
    assert rec["scipy"]
    assert rec["threads"] and set(rec["threads"]) == {1}


def test_synth_starts_blas_with_one_thread(pair):
    rec = _probe(["synth", *pair, "--json"])
    assert rec["blas_threads"] and set(rec["blas_threads"]) == {1}
    if rec["os_threads"] is not None:
        assert rec["os_threads"] == 1  # no BLAS worker thread was ever started
    # kept for the rest of the process: a scipy imported later reads them when it loads
    assert rec["env"] == {"OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def test_synth_on_120_fps_clips_loads_scipy_with_one_blas_thread(shared_data):
    """Resampling 120 fps takes imports scipy (after the process limited BLAS): its OpenBLAS starts
    with one thread too (two made synth on two CMU takes 0.3 s slower)."""
    clips = [str(shared_data / "cmu-142/142_08.bvh"), str(shared_data / "cmu-142/142_02.bvh")]
    rec = _probe(["synth", *clips, "--json"])
    assert rec["status"] == 0
    assert "scipy.interpolate" in rec["modules"]
    assert rec["blas_threads"] and set(rec["blas_threads"]) == {1}
    if rec["os_threads"] is not None:
        assert rec["os_threads"] == 1


def test_a_users_blas_setting_is_kept_and_the_method_still_runs_on_one_thread(pair):
    rec = _probe(["synth", *pair, "--json"], {"OPENBLAS_NUM_THREADS": "2"})
    assert set(rec["blas_threads"]) == {1}  # threadpoolctl's limit, as before
    assert rec["env"] == {"OPENBLAS_NUM_THREADS": "2", "MKL_NUM_THREADS": "1"}  # only the unset ones are set
