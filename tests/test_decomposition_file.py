"""``decompose --out X.npz`` writes the decomposition itself (issue 24): W and C of every level round-trip
through the documented loader and through plain numpy, and the file still opens as the reconstruction."""

from __future__ import annotations

import json

import numpy as np
import pytest

from motionviewer.cli import main
from motionviewer.core.errors import MotionFormatError
from motionviewer.core.io import load_decomposition, load_motion
from motionviewer.core.pipeline import decompose_clip
from motionviewer.core.synthesis import core_components
from motionviewer.params import Params


@pytest.fixture(scope="module")
def written(bandai_normal, tmp_path_factory):
    out = tmp_path_factory.mktemp("decomposition") / "normal.npz"
    assert main(["decompose", str(bandai_normal), "--levels", "2", "-k", "6", "--out", str(out)]) == 0
    return out


def test_w_and_c_round_trip_on_a_real_clip(bandai_normal, written, capsys):
    ref = decompose_clip(load_motion(bandai_normal), Params(k=6, levels=2))
    d = load_decomposition(written)
    assert d.W.shape == (2, ref.motion.n_frames, 6) and d.C.shape == (2, 6, 3 * ref.motion.n_joints)
    for i, lv in enumerate(ref.basic_motions.levels):
        # the decomposition is deterministic: the file holds exactly the arrays the method computed
        np.testing.assert_array_equal(d.W[i], lv.W)
        np.testing.assert_array_equal(d.C[i], lv.C)
        Kc, Vt = core_components(lv.C)
        np.testing.assert_allclose(d.core[i] @ d.basis[i], lv.C, atol=1e-12)
        np.testing.assert_array_equal(d.core[i], Kc)
        np.testing.assert_array_equal(d.energy[i, :len(lv.energy)], lv.energy)
        assert np.isnan(d.energy[i, len(lv.energy):]).all() and d.n_iter[i] == lv.n_iter
    np.testing.assert_array_equal(d.energy_share, ref.basic_motions.energy_share)
    np.testing.assert_array_equal(d.mean_pose, ref.normaliser.mean)
    assert d.std == ref.normaliser.std and d.joint_names == tuple(ref.motion.joint_names)
    assert d.params["k"] == 6 and d.params["levels"] == 2 and d.fps == 30.0
    # mean_pose + std * sum W C is the reconstruction of the working clip before bone lengths are restored
    np.testing.assert_allclose(d.local_positions().reshape(ref.motion.n_frames, -1),
                               ref.normaliser.denormalise(ref.basic_motions.reconstruct()), atol=1e-12)


def test_plain_numpy_reads_it_and_it_is_still_a_motion(written):
    with np.load(written, allow_pickle=False) as f:  # no pickle: every array is plain
        assert str(f["format"]) == "motionviewer-decomposition"
        W, C, mean, std = f["W"], f["C"], f["mean_pose"], float(f["std"])
        params = json.loads(str(f["params_json"]))
        joints = list(f["decomposition_joints"])
    assert W.shape[0] == C.shape[0] == params["levels"] == 2 and mean.shape == (3 * len(joints),) and std > 0
    m = load_motion(written)  # the reconstruction, as before: view/info/convert open the file
    assert m.n_frames == W.shape[1] and list(m.joint_names) == joints


def test_text_output_names_what_is_in_it(bandai_normal, tmp_path, capsys):
    out = tmp_path / "x.npz"
    assert main(["decompose", str(bandai_normal), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    for word in ("W (", "C (", "core components", "energies", "mean_pose, std", "decomposition_joints",
                 "params_json", "positions", "load_decomposition"):
        assert word in text, word
    assert (tmp_path / "x.npz.json").is_file()
    assert main(["decompose", str(bandai_normal), "--json"]) == 0
    assert "dtw_cost" not in json.loads(capsys.readouterr().out)  # one clip: no alignment runs


def test_a_plain_motion_npz_is_not_a_decomposition(bandai_normal, tmp_path, capsys):
    plain = tmp_path / "plain.npz"
    assert main(["convert", str(bandai_normal), str(plain)]) == 0
    capsys.readouterr()
    with pytest.raises(MotionFormatError, match="not a decomposition file"):
        load_decomposition(plain)
