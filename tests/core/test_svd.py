"""core.svd: numpy's SVD, and LAPACK's gesvd driver where numpy's gesdd does not converge."""

from __future__ import annotations

import numpy as np
import pytest

from motionviewer.core import svd as svd_mod
from motionviewer.core.errors import MotionViewerError
from motionviewer.core.params import Params
from motionviewer.core.pipeline import Session
from motionviewer.sources import open_motion


def _failing(*args, **kwargs):
    raise np.linalg.LinAlgError("SVD did not converge")


def test_falls_back_to_gesvd(monkeypatch):
    X = np.random.default_rng(0).normal(size=(40, 9))
    U0, s0, Vt0 = np.linalg.svd(X, full_matrices=False)
    monkeypatch.setattr(svd_mod.np.linalg, "svd", _failing)
    U, s, Vt = svd_mod.svd(X)
    assert np.allclose(s, s0) and np.allclose((U * s) @ Vt, X)
    assert np.allclose(svd_mod.svd(X, compute_uv=False), s0)


def test_non_finite_is_a_clear_error(monkeypatch):
    monkeypatch.setattr(svd_mod.np.linalg, "svd", _failing)
    with pytest.raises(MotionViewerError, match="non-finite"):
        svd_mod.svd(np.array([[1.0, np.nan], [0.0, 1.0]]))


def test_many_levels_past_the_rank_do_not_crash(bandai_normal, shared_data):
    # k = 6, f = 1, seven levels on Bandai normal vs proud: the second residual's gesdd failed
    s = Session(open_motion(str(bandai_normal)),
                open_motion(str(shared_data / "bandai-walks" / "dataset-1_walk_proud_001.bvh")))
    r = s.synthesize(Params(k=6, f=1.0, levels=7, mode="exchange", level=7))
    assert np.isfinite(r.motion.positions).all()
