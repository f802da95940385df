"""The compiled exact component step (motionviewer/core/_sparse.c) against its numpy oracle.

The kernel computes the same whitened gains by a prefix recurrence instead of explicit inverse
rows, so it must choose the same supports and the same values on every well-conditioned input,
and the whole decomposition of a real clip must take the same path (same iterations, same W, C).
"""

from __future__ import annotations

import os

import numpy as np
import pytest

from motionviewer.core import decomposition as dm
from motionviewer.core.io import load_motion
from motionviewer.core.preprocess import fit_normaliser, flatten, reference_lengths, resample, retarget, split_root
from motionviewer.core.skeleton import map_to_canonical

if os.environ.get("CI", "").lower() == "true":
    assert dm._sparse is not None, "CI builds the compiled component step (pip install -e .)"
pytestmark = pytest.mark.skipif(dm._sparse is None, reason="compiled component step not built (pip install -e .)")


def _problems(rng, count):
    for t in range(count):
        K = int(rng.integers(1, dm.EXACT_MAX_K + 1))
        group = 3 if t % 2 else 1
        D = group * int(rng.integers(1, 25 if group == 3 else 60))
        F = K + int(rng.integers(5, 60))  # more frames than components: G well conditioned
        W = rng.standard_normal((F, K))
        if t % 7 == 0 and K > 1:
            W[:, int(rng.integers(K))] = 0.0  # a dead component, as an emptied row of C leaves
        X = rng.standard_normal((F, D)) + W @ rng.standard_normal((K, D))
        ng = D // group
        yield W.T @ W, W.T @ X, int(rng.integers(1, K * ng + 3)), group, int(rng.integers(1, K + 1))


def test_kernel_matches_the_numpy_step_on_random_problems():
    rng = np.random.default_rng(11)
    for G, B, n_keep, group, r_max in _problems(rng, 400):
        a = dm._kernel_components(G, B, n_keep, group, r_max)
        b = dm._numpy_components(G, B, n_keep, group, r_max)
        np.testing.assert_array_equal(a != 0, b != 0)
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-9 * np.abs(b).max(initial=1.0))


def test_exact_components_dispatches_to_the_kernel(monkeypatch):
    rng = np.random.default_rng(2)
    G, B, n_keep, group, r_max = next(_problems(rng, 1))
    calls = []
    real = dm._kernel_components
    monkeypatch.setattr(dm, "_kernel_components", lambda *a: calls.append(1) or real(*a))
    dm.exact_components(G, B, n_keep, group, r_max)
    assert calls
    # a non-finite input takes the numpy path, whose errors and warnings are the documented ones
    calls.clear()
    with np.errstate(invalid="ignore"):
        dm.exact_components(G, np.full_like(B, np.nan), n_keep, group, r_max)
    assert not calls


def test_without_the_kernel_the_numpy_step_runs(monkeypatch):
    rng = np.random.default_rng(5)
    G, B, n_keep, group, r_max = next(_problems(rng, 1))
    expected = dm.exact_components(G, B, n_keep, group, r_max)
    monkeypatch.setattr(dm, "_sparse", None)
    np.testing.assert_allclose(dm.exact_components(G, B, n_keep, group, r_max), expected, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("clip", ["bandai-walks/dataset-1_walk_normal_001.bvh", "cmu-142/142_08.bvh"])
def test_real_decomposition_takes_the_same_path(shared_data, clip, monkeypatch):
    m = map_to_canonical(load_motion(shared_data / clip))
    m = resample(retarget(m, reference_lengths(m)), 30)
    X = flatten(split_root(m)[0])[:400]
    X = fit_normaliser(X).normalise(X)
    for f, th in ((0.3, "joint"), (0.1, "entry")):
        fast = dm.decompose(X, 10, f, thresholding=th)
        with monkeypatch.context() as mp:
            mp.setattr(dm, "_sparse", None)
            slow = dm.decompose(X, 10, f, thresholding=th)
        assert fast.n_iter == slow.n_iter
        np.testing.assert_allclose(fast.energy, slow.energy, rtol=1e-9)
        np.testing.assert_allclose(fast.reconstruct(), slow.reconstruct(), rtol=1e-7, atol=1e-9)


@pytest.mark.parametrize("clip", ["bandai-walks/dataset-1_walk_normal_001.bvh", "cmu-142/142_08.bvh"])
def test_compiled_loop_hands_revivals_to_numpy_and_takes_the_same_path(shared_data, clip, monkeypatch):
    """At joint f = 0.1 a component falls unused on these clips: the compiled loop hands the
    iteration that revives it (from the residual's eigenvectors) to the numpy iteration, takes the
    run back, and the whole run is the numpy run's. (On rank-deficient data the paths are too
    ill-conditioned to compare: both are valid, and rounding sends them apart.)"""
    m = map_to_canonical(load_motion(shared_data / clip))
    m = resample(retarget(m, reference_lengths(m)), 30)
    X = flatten(split_root(m)[0])[:400]
    X = fit_normaliser(X).normalise(X)
    handed = []
    real = dm._ExactRun._python_iteration
    monkeypatch.setattr(dm._ExactRun, "_python_iteration", lambda self: handed.append(1) or real(self))
    fast = dm.decompose(X, 10, 0.1)
    assert handed, "expected at least one iteration handed back (a revival)"
    with monkeypatch.context() as mp:
        mp.setattr(dm, "_sparse", None)
        slow = dm.decompose(X, 10, 0.1)
    assert fast.n_iter == slow.n_iter
    np.testing.assert_allclose(fast.energy, slow.energy, rtol=1e-9)
    np.testing.assert_allclose(fast.reconstruct(), slow.reconstruct(), rtol=1e-7, atol=1e-9)


def _both_inits(X, K, f, thresholding, weights, restrict, monkeypatch):
    fast = dm._greedy_init(X, K, f, thresholding, weights, restrict)
    with monkeypatch.context() as mp:
        mp.setattr(dm, "_sparse", None)
        slow = dm._greedy_init(X, K, f, thresholding, weights, restrict)
    return fast, slow


def _assert_same_init(fast, slow):
    (Wf, Cf), (Ws, Cs) = fast, slow
    np.testing.assert_array_equal(Cf != 0, Cs != 0)
    np.testing.assert_allclose(Wf, Ws, rtol=0, atol=1e-10)
    np.testing.assert_allclose(Cf, Cs, rtol=0, atol=1e-10 * max(np.abs(Cs).max(), 1.0))


def test_compiled_greedy_init_matches_numpy_on_random_clips(monkeypatch):
    """``_sparse.greedy`` takes the leading singular pair from the 3 x 3 Gram matrix instead of an
    SVD: the same components (and the same sign rule), every option of the initialisation."""
    rng = np.random.default_rng(7)
    for t in range(60):
        N = int(rng.integers(2, 25))
        F = int(rng.integers(2, 80))
        K = int(rng.integers(1, 13))
        X = rng.standard_normal((F, 3 * N)) @ np.diag(rng.uniform(0.1, 3.0, 3 * N))
        if t % 5 == 0:
            X = rng.standard_normal((F, 2)) @ rng.standard_normal((2, 3 * N))  # rank 2: the residual runs out
        f = float(rng.choice([0.05, 0.1, 0.3, 0.6, 1.0]))
        th = "joint" if t % 2 else "entry"
        w = "nonneg" if t % 3 == 0 else "signed"
        fast, slow = _both_inits(X, K, f, th, w, bool(t % 4), monkeypatch)
        _assert_same_init(fast, slow)


@pytest.mark.parametrize("clip", ["bandai-walks/dataset-1_walk_proud_001.bvh", "cmu-142/142_09.bvh"])
def test_compiled_greedy_init_matches_numpy_on_real_clips(shared_data, clip, monkeypatch):
    m = map_to_canonical(load_motion(shared_data / clip))
    m = resample(retarget(m, reference_lengths(m)), 30)
    X = flatten(split_root(m)[0])
    X = fit_normaliser(X).normalise(X)
    for f in (0.1, 0.3):
        for th in ("joint", "entry"):
            for w in ("signed", "nonneg"):
                for restrict in (True, False):
                    fast, slow = _both_inits(X, 10, f, th, w, restrict, monkeypatch)
                    _assert_same_init(fast, slow)
                    W = fast[0]
                    used = np.abs(W).max(axis=0) > 0
                    # the sign rule: every weight curve's largest-magnitude entry is +1 (its projection's scale)
                    np.testing.assert_array_equal(W[np.argmax(np.abs(W), axis=0), np.arange(10)][used], 1.0)


def test_compiled_greedy_init_rejects_bad_shapes():
    X = np.zeros((5, 9))
    with pytest.raises(ValueError):
        dm._sparse.greedy(X, 5, 9, 3, 0, 2, 0, np.zeros((5, 3)), np.zeros((3, 9)))  # group must be 1 or 3
    with pytest.raises(ValueError):
        dm._sparse.greedy(X, 5, 9, 3, 0, 3, 0, np.zeros((5, 2)), np.zeros((3, 9)))  # W too small


def test_compiled_least_squares_weights_match_numpy(monkeypatch):
    """``_sparse.lsq`` (the compiled loop's arithmetic, for the iterations it hands back) against
    the numpy rows: unused rows stay zero, and a block that is not positive definite falls back
    to the pseudo-inverse (``lsq`` says False)."""
    rng = np.random.default_rng(12)
    for t in range(200):
        K = int(rng.integers(1, 17))
        D = int(rng.integers(2 * K, 2 * K + 50))  # as in a decomposition: more coordinates than components
        C = rng.standard_normal((K, D)) * (rng.random((K, D)) < 0.4)
        if t % 4 == 0:
            C[int(rng.integers(K))] = 0.0  # an unused component
        fast = dm._ls_weights(C)
        with monkeypatch.context() as mp:
            mp.setattr(dm, "_sparse", None)
            slow = dm._ls_weights(C)
        np.testing.assert_allclose(fast, slow, rtol=1e-9, atol=1e-12 * max(np.abs(slow).max(), 1.0))
    C = np.ones((3, 6))  # rank 1, every row live: not positive definite
    assert not dm._sparse.lsq(C, 3, 6, np.empty((3, 6)))
    with monkeypatch.context() as mp:
        mp.setattr(dm, "_sparse", None)
        np.testing.assert_allclose(dm._ls_weights(C), np.linalg.pinv(C), atol=1e-12)
    with pytest.raises(ValueError):
        dm._sparse.lsq(np.zeros((17, 3)), 17, 3, np.empty((17, 3)))


def _decompose_counted(X, monkeypatch, certify, **kw):
    """``decompose`` with ``_CERTIFY`` set, and the compiled loop's (steps, refined) summed."""
    stats = [0, 0]
    real = dm._ExactRun._compiled_run

    def counted(self, n_max):
        before = (self.kernel_steps, self.kernel_refined)
        out = real(self, n_max)
        stats[0] += self.kernel_steps - before[0]
        stats[1] += self.kernel_refined - before[1]
        return out

    with monkeypatch.context() as mp:
        mp.setattr(dm, "_CERTIFY", certify)
        mp.setattr(dm._ExactRun, "_compiled_run", counted)
        d = dm.decompose(X, **kw)
    return d, stats


def _assert_bitwise(a, b):
    assert a.n_iter == b.n_iter and a.converged == b.converged
    np.testing.assert_array_equal(a.energy, b.energy)
    np.testing.assert_array_equal(a.W, b.W)
    np.testing.assert_array_equal(a.C, b.C)


@pytest.mark.parametrize("clip", ["bandai-walks/dataset-1_walk_proud_001.bvh", "cmu-142/142_08.bvh"])
def test_certified_search_takes_the_plain_search_path_to_the_bit(shared_data, clip, monkeypatch):
    """Searching each group's larger subsets only where the allocation may take them (``_CERTIFY``)
    gives the same decomposition as searching every group to the global cap, to the bit; and on
    CMU 142_08 at f = 0.3 the programme does take a bound on some steps, so the refinement (a
    chunk computed to the cap, the programme run again) is part of what is compared."""
    m = map_to_canonical(load_motion(shared_data / clip))
    m = resample(retarget(m, reference_lengths(m)), 30)
    X = flatten(split_root(m)[0])
    X = fit_normaliser(X).normalise(X)
    refined = 0
    for f, th in ((0.3, "joint"), (0.1, "joint"), (0.1, "entry")):
        fast, (steps, ref) = _decompose_counted(X, monkeypatch, True, n_components=10, sparsity=f, thresholding=th)
        plain, (steps0, ref0) = _decompose_counted(X, monkeypatch, False, n_components=10, sparsity=f,
                                                   thresholding=th)
        _assert_bitwise(fast, plain)
        assert steps == steps0 > 0 and ref0 == 0
        refined += ref
    if clip.startswith("cmu"):
        assert refined > 0, "expected the programme to take a bound on some step"


def test_certified_search_takes_the_plain_search_path_on_random_clips(monkeypatch):
    """Random clips of every shape the kernel takes: K from 1 to EXACT_MAX_K, rank-deficient clips
    (fewer frames than components: an ill-conditioned G, where no bound is used), unused
    components, a joint that never moves, two identical joints (exact ties between groups) and a
    fixed ``r_max``."""
    rng = np.random.default_rng(21)
    refined = steps_all = 0
    for t in range(60):
        K = int(rng.integers(1, dm.EXACT_MAX_K + 1))
        N = int(rng.integers(3, 22))
        F = int(rng.integers(K // 2 + 2, 70)) if t % 5 == 0 else int(rng.integers(K + 5, 120))
        rank = int(rng.integers(1, K + 3))
        X = rng.standard_normal((F, rank)) @ rng.standard_normal((rank, 3 * N)) + 0.1 * rng.standard_normal((F, 3 * N))
        if t % 6 == 0:
            X[:, :3] = 0.0
        if t % 7 == 0:
            X[:, 3:6] = X[:, 6:9]
        f = float(rng.choice([0.05, 0.1, 0.2, 0.3, 0.5]))
        kw = dict(n_components=K, sparsity=f, thresholding="joint" if t % 3 else "entry", solver="exact",
                  r_max=int(rng.integers(1, K + 1)) if t % 4 == 0 else None)
        fast, (steps, ref) = _decompose_counted(X, monkeypatch, True, **kw)
        plain, _ = _decompose_counted(X, monkeypatch, False, **kw)
        _assert_bitwise(fast, plain)
        refined += ref
        steps_all += steps
    assert steps_all > 0 and refined > 0
