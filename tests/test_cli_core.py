"""The core commands: info, synth, decompose — JSON interface, outputs and one-line errors."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from motionviewer.cli import main

SYNTH_KEYS = {"rmse_mm", "svd_bound_mm", "ratio_to_svd_bound", "nnz_fraction", "bone_error_before_mm",
              "bone_error_after_mm", "foot_skate_mm", "dtw_cost", "n_iter", "timings_ms", "params"}


def run_json(capsys, *argv):
    assert main(list(argv) + ["--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_info_json(capsys, bandai_normal, cmu_happy):
    d = run_json(capsys, "info", str(bandai_normal))
    assert d["n_frames"] == 195 and d["fps"] == 30 and d["n_joints"] == 22
    assert "Hips" in d["joints"] and d["mapping"]["ok"] and d["mapping"]["absent"] == ["l_hand", "r_hand"]
    d = run_json(capsys, "info", str(cmu_happy))
    assert d["n_frames"] == 3033 and d["fps"] == 120 and d["n_joints"] == 31
    assert d["duration_s"] == pytest.approx(3032 / 120, abs=1e-3)


def test_synth_json_and_outputs(capsys, tmp_path, bandai_normal, bandai_old):
    out = tmp_path / "walk.npz"
    d = run_json(capsys, "synth", str(bandai_normal), str(bandai_old), "-k", "8", "-f", "0.2", "--levels", "1", "--alpha", "0.3",
                 "--out", str(out))
    assert SYNTH_KEYS <= set(d)
    assert d["params"]["k"] == 8 and d["params"]["f"] == 0.2 and d["params"]["levels"] == 1 and d["params"]["alpha"] == 0.3
    assert d["ratio_to_svd_bound"] >= 1 and d["bone_error_after_mm"] < 1e-6
    assert set(d["timings_ms"]) >= {"load", "prepare", "decompose", "blend", "restore", "total"}
    with np.load(out) as z:
        assert z["positions"].shape == (195, 18, 3) and float(z["fps"]) == 30
        assert list(z["joint_names"])[:2] == ["hips", "spine"] and z["parents"][0] == -1
    side = json.loads((tmp_path / "walk.npz.json").read_text())
    assert side["params"] == d["params"] and side["inputs"]["a"] == str(bandai_normal)
    # --params reproduces the result exactly
    out2 = tmp_path / "again.csv"
    d2 = run_json(capsys, "synth", "--params", str(tmp_path / "walk.npz.json"), "--out", str(out2))
    assert d2["rmse_mm"] == d["rmse_mm"] and d2["params"] == d["params"]
    rows = np.loadtxt(out2, delimiter=",", skiprows=2)
    with np.load(out) as z:
        assert np.allclose(rows[:, 2:].reshape(195, 18, 3), z["positions"], atol=1e-6)


def test_synth_exchange_defaults_to_full_swap(capsys, bandai_normal, bandai_old):
    d = run_json(capsys, "synth", str(bandai_normal), str(bandai_old), "--mode", "exchange", "--levels", "2", "--level", "1")
    assert d["params"]["alpha"] == 1.0 and d["params"]["level"] == 1 and len(d["energy_share"]) == 2


def test_decompose_json(capsys, cmu_happy):
    d = run_json(capsys, "decompose", str(cmu_happy), "-k", "10", "-f", "1")
    assert d["ratio_to_svd_bound"] == pytest.approx(1.0, abs=0.01)
    assert {"rmse_mm", "svd_bound_mm", "nnz_fraction", "n_iter", "timings_ms", "params"} <= set(d)
    d = run_json(capsys, "decompose", str(cmu_happy), "-f", "0.1", "--levels", "2")
    assert d["nnz_fraction"] == pytest.approx(0.1) and len(d["levels_detail"]) == 2
    assert d["params"]["solver"] == "auto"
    iht = run_json(capsys, "decompose", str(cmu_happy), "-f", "0.1", "--levels", "2", "--solver", "iht")
    assert iht["params"]["solver"] == "iht" and iht["nnz_fraction"] == pytest.approx(0.1)
    assert d["rmse_mm"] <= iht["rmse_mm"] + 1e-9  # the exact step is the more accurate


@pytest.mark.parametrize("argv, message", [
    (["synth", "{a}", "{b}", "--alpha", "1.5"], "alpha must be in [0.0, 1.0]"),
    (["synth", "{a}", "{b}", "-k", "0"], "k must be in [1, 100]"),
    (["synth", "{a}", "{b}", "-f", "nan"], "f must be a finite number"),
    (["synth", "{a}", "{b}", "--levels", "2", "--level", "5", "--mode", "exchange"], "raise --levels (m) to at least 5"),
    (["synth", "{a}", "missing.bvh"], "no such file"),
    (["synth", "{a}"], "give two clips"),
    (["decompose", "{a}", "--out", "/nonexistent-dir/x.npz"], "x.npz"),
    (["info", "{a}", "--mapping", "/nonexistent.toml"], "cannot read mapping file"),
    (["synth", "{a}", "{b}", "--params", "/nonexistent.json"], "cannot read parameters file"),
    (["synth", "{a}", "{b}", "-k", "13", "--solver", "exact"], "solver 'exact' needs k <= 12"),
])
def test_errors_are_one_line_exit_2(capsys, argv, message, bandai_normal, bandai_old):
    argv = [a.format(a=bandai_normal, b=bandai_old) for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and message in err and "Traceback" not in err


def test_bad_option_value_is_exit_2():
    proc = subprocess.run([sys.executable, "-m", "motionviewer", "synth", "a", "b", "-k", "ten"],
                          capture_output=True, text=True)
    assert proc.returncode == 2 and "invalid int value" in proc.stderr and proc.stderr.count("\n") <= 3


def test_help_for_every_command():
    from motionviewer.cli import build_parser

    parser = build_parser()
    names = list(parser._subparsers._group_actions[0].choices)
    assert {"info", "synth", "decompose"} <= set(names)
    for name in names:
        proc = subprocess.run([sys.executable, "-m", "motionviewer", name, "--help"], capture_output=True, text=True)
        assert proc.returncode == 0 and "usage: motionviewer" in proc.stdout, name


def test_demo_resolves_presets_then_guided_demos(capsys):
    from motionviewer.demos.presets import load_presets
    from motionviewer.demos import demo_names

    assert not set(load_presets()) & set(demo_names())
    assert main(["demo", "--list"]) == 0
    out = capsys.readouterr().out
    assert "presets" in out and "guided demos" in out and "sparsity" in out
    assert main(["demo", "sparsity", "--check"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("sparsity: What sparsity does") and "mm" in out
    assert main(["demo", "paper", "--check"]) == 0
    assert main(["demo", "nonesuch"]) == 2
    assert "guided demos are" in capsys.readouterr().err


def test_small_fixes_from_the_reliability_run(capsys, tmp_path, bandai_normal, bandai_old):
    import math

    from motionviewer.core.io import load_motion
    from motionviewer.core.pipeline import Params, Session

    bad = tmp_path / "m.toml"
    bad.write_bytes(b"\xff\xfe")
    assert main(["info", str(bandai_normal), "--mapping", str(bad)]) == 2
    assert "not UTF-8" in capsys.readouterr().err
    assert main(["synth", str(bandai_normal), str(bandai_old), "--out", str(tmp_path / "no" / "x.npz")]) == 2
    err = capsys.readouterr().err
    assert str(tmp_path / "no" / "x.npz") in err and ".part" not in err
    a = load_motion(bandai_normal)
    short = a.with_positions(a.positions[:10])
    m = Session(short, load_motion(bandai_old)).synthesize(Params(k=40, f=1.0)).metrics
    assert m["ratio_to_svd_bound"] == 1.0 and math.isfinite(m["rmse_mm"])


def test_synth_bvh_says_the_joint_count_info_reads(tmp_path):
    # issue 24: a result BVH's count (with the helpers that aim the collar and hip bones) as info has it
    import re
    import subprocess
    import sys

    out = tmp_path / "r.bvh"
    run = subprocess.run([sys.executable, "-m", "motionviewer", "synth", "demo:neutral", "demo:limp-left", "--out",
                          str(out)], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    said = re.search(r"in the file (\d+) \(\+(\d+) end sites\)", run.stdout)
    info = subprocess.run([sys.executable, "-m", "motionviewer", "info", str(out), "--json"], capture_output=True,
                          text=True, timeout=300)
    d = json.loads(info.stdout)
    assert said and int(said.group(1)) == d["n_joints"]
