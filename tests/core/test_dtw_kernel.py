"""The exact anti-diagonal DTW kernel: the numpy oracle's paths on every input tested (ties
included), windows, several dimensions, open begin/end, the cost-only variant, size checks."""

from __future__ import annotations

import os

import numpy as np
import pytest

from motionviewer.core import dtw_kernel
from motionviewer.core.dtw import align, dtw_numpy
from motionviewer.core.errors import MotionViewerError

if os.environ.get("CI", "").lower() == "true":
    assert dtw_kernel.available(), "CI builds the compiled DTW kernel (pip install -e .)"
pytestmark = pytest.mark.skipif(not dtw_kernel.available(), reason="compiled DTW kernel not built (pip install -e .)")


def _pairs(rng, count, integer):
    for t in range(count):
        n, m = (int(x) for x in rng.integers(2, 40, 2))
        d = (1, 1, 2, 5)[t % 4]
        if integer:  # few distinct values: many ties in the accumulated costs
            a, b = rng.integers(0, 4, (n, d)).astype(float), rng.integers(0, 4, (m, d)).astype(float)
        else:
            a, b = rng.standard_normal((n, d)), rng.standard_normal((m, d))
        if d == 1:
            a, b = a[:, 0], b[:, 0]
        yield a, b, (None if t % 3 else int(rng.integers(1, 12)))


@pytest.mark.parametrize("open_end", [False, True])
@pytest.mark.parametrize("integer", [True, False])
def test_same_paths_as_the_oracle(integer, open_end):
    rng = np.random.default_rng(14)
    compared = 0
    for a, b, window in _pairs(rng, 1000 if integer else 300, integer):
        try:
            cost, path = dtw_numpy(a, b, window, open_end=open_end)
        except MotionViewerError:  # the window cannot join the ends: the kernel says so too
            with pytest.raises(MotionViewerError, match="too narrow"):
                dtw_kernel.dtw_path(a, b, window, open_end=open_end)
            continue
        c1, p1 = dtw_kernel.dtw_path(a, b, window, open_end=open_end)
        assert np.array_equal(p1, path), (a, b, window)
        assert c1 == (cost if integer else pytest.approx(cost, rel=1e-12))
        assert dtw_kernel.dtw_cost(a, b, window, open_end=open_end) == c1
        compared += 1
    assert compared > (900 if integer else 250)


def _ankle(path):
    from motionviewer.core.io import load_motion
    from motionviewer.core.preprocess import resample, split_root
    from motionviewer.core.skeleton import map_to_canonical

    m = resample(map_to_canonical(load_motion(path)), 30)
    local, _ = split_root(m)
    return local[:, m.joint_names.index("l_ankle")]


def test_real_signals(bandai_normal, cmu_happy):
    a, b = _ankle(bandai_normal), _ankle(cmu_happy)[:400]
    for window in (None, 30, 250):
        cost, path = dtw_numpy(a, b, window)
        c1, p1 = dtw_kernel.dtw_path(a, b, window)
        assert np.array_equal(p1, path) and c1 == pytest.approx(cost, rel=1e-12)
    assert align(a, b).path.tolist() == dtw_numpy(a, b)[1].tolist()


def _local(a, b):
    a2, b2 = (x[:, None] if x.ndim == 1 else x for x in (a, b))
    return ((a2[:, None] - b2[None]) ** 2).sum(-1)


def test_open_end_is_the_best_subsequence_of_b():
    rng = np.random.default_rng(3)
    for _ in range(150):
        n, m = (int(x) for x in rng.integers(2, 10, 2))
        a, b = rng.integers(0, 5, n).astype(float), rng.integers(0, 5, m).astype(float)
        cost, path = dtw_kernel.dtw_path(a, b, open_end=True)
        best = min(dtw_numpy(a, b[s:e + 1])[0] if e > s else float(((a - b[s]) ** 2).sum())
                   for s in range(m) for e in range(s, m))
        assert cost == best and dtw_kernel.dtw_cost(a, b, open_end=True) == cost
        # a path over all of A, monotone unit steps, whose local costs add up to the cost
        assert path[0, 0] == 0 and path[-1, 0] == n - 1
        steps = np.diff(path, axis=0)
        assert ((steps >= 0) & (steps <= 1)).all() and (steps.sum(1) >= 1).all()
        assert _local(a, b)[path[:, 0], path[:, 1]].sum() == cost


def test_size_checks_and_errors(monkeypatch):
    monkeypatch.setattr(dtw_kernel, "_available_bytes", lambda: 50 * 2**20)
    with pytest.raises(MotionViewerError, match=r"DTW of 10000 x 9000 frames needs 87 MiB .* more than the 40 MiB"):
        dtw_kernel.dtw_path(np.zeros(10000), np.zeros(9000))
    assert dtw_kernel.dtw_cost(np.zeros(10000), np.zeros(9000)) == 0  # the cost needs no direction matrix
    assert dtw_kernel.memory_needed(1000, 1000, window=10) < 25_000 + 200_000  # banded directions
    with pytest.raises(MotionViewerError, match="same d"):
        dtw_kernel.dtw_path(np.zeros((5, 2)), np.zeros((5, 3)))
    with pytest.raises(MotionViewerError, match="window"):
        dtw_kernel.dtw_path(np.zeros(5), np.zeros(5), window=0)


def test_align_falls_back_to_the_oracle_when_not_built(monkeypatch):
    rng = np.random.default_rng(0)
    a, b = rng.standard_normal(50), rng.standard_normal(60)
    expected = align(a, b).path
    monkeypatch.setattr(dtw_kernel, "_dtw", None)
    assert not dtw_kernel.available()
    assert np.array_equal(align(a, b).path, expected)
    with pytest.raises(MotionViewerError, match="not built"):
        dtw_kernel.dtw_path(a, b)
