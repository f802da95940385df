"""Huge skeletons end to end (issue 15): ``info`` on 100,000 joints side by side and on a
100,000-deep chain answers in seconds.

Before the fix, ``info`` built its parents table with a list membership test per joint, which is
quadratic: 1.5 s at 10,000 joints, past 150 s at 100,000. These tests run the 100,000-joint cases
themselves, so a quadratic step anywhere on the path (reading, forward kinematics, mapping, the
table) would make them take minutes rather than seconds (figures in docs/reliability.md). Deep
trees' forward kinematics by pointer jumping is checked against the level-by-level composition.
"""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

from motionviewer.cli import main

DATA = Path(__file__).resolve().parent / "data"


def _generators():
    spec = importlib.util.spec_from_file_location("make_bad_inputs", DATA / "make_bad_inputs.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _info(capsys, path):
    rc = main(["info", "--json", str(path)])
    out, err = capsys.readouterr()
    assert rc == 0, err
    return json.loads(out)


def test_info_on_100000_joints_side_by_side(tmp_path, capsys):
    path = tmp_path / "wide.bvh"
    path.write_text(_generators().wide_bvh(100_000))
    info = _info(capsys, path)
    assert info["n_joints"] == 100_001 and len(info["end_sites"]) == 100_000
    assert info["parents"]["root"] is None and info["parents"]["j99999"] == "root"
    # no canonical joint can be placed on j0..j99999: said in the result, not an exception
    assert info["mapping"]["ok"] is False and "spine" in info["mapping"]["missing"]


def test_info_on_a_100000_deep_chain(tmp_path, capsys):
    path = tmp_path / "deep.bvh"
    path.write_text(_generators().deep_bvh(100_000))
    info = _info(capsys, path)
    assert info["n_joints"] == 100_001
    assert info["parents"]["j0"] == "root" and info["parents"]["j99999"] == "j99998"
    assert info["mapping"]["ok"] is False


def test_deep_trees_by_pointer_jumping_match_the_level_by_level_kinematics(monkeypatch):
    """Trees deeper than _JUMP_DEPTH are composed by pointer jumping; on random deep trees (any
    rotation orders, position channels, End Sites) it gives the level-by-level positions and
    rotations to rounding."""
    import numpy as np

    from motionviewer.core.io import bvh as bvh_mod

    rng = np.random.default_rng(7)
    for n_joints in (150, 400):
        parents = [-1] + [i - 1 if rng.random() < 0.95 else int(rng.integers(0, i)) for i in range(1, n_joints)]
        channels = [tuple(rng.permutation(["Xrotation", "Yrotation", "Zrotation"])[: rng.integers(0, 4)])
                    + (("Yposition",) if rng.random() < 0.2 else ()) for _ in range(n_joints)]
        n_channels = sum(len(c) for c in channels)
        for n_frames in (3, 40):  # few frames go through matmul, more through einsum
            data = bvh_mod.BvhData([f"j{i}" for i in range(n_joints)], parents, rng.normal(size=(n_joints, 3)),
                                   channels, [(n_joints - 1, np.array([0.0, 1.0, 0.0]))], 1 / 30,
                                   rng.uniform(-180, 180, size=(n_frames, n_channels)))
            assert bvh_mod._FkPlan(data).n_levels > bvh_mod._JUMP_DEPTH
            jumped = bvh_mod.forward_kinematics(data)
            with monkeypatch.context() as m:
                m.setattr(bvh_mod, "_JUMP_DEPTH", 10**9)
                levels = bvh_mod.forward_kinematics(data)
            np.testing.assert_allclose(jumped[0], levels[0], rtol=0, atol=1e-9 * np.abs(levels[0]).max())
            np.testing.assert_allclose(jumped[1], levels[1], rtol=0, atol=1e-12)
