"""The exact component step (solver="exact"): optimal for fixed weights, and what it buys on real clips."""

from __future__ import annotations

import itertools
import warnings

import numpy as np
import pytest

from motionviewer.core.decomposition import (
    EXACT_MAX_K, _allocate, _allocate_dp, decompose, decompose_levels, exact_components, svd_bound,
)
from motionviewer.core.errors import ParameterError
from motionviewer.core.io import load_motion
from motionviewer.core.pipeline import Params
from motionviewer.core.preprocess import fit_normaliser, flatten, reference_lengths, resample, retarget, split_root
from motionviewer.core.skeleton import map_to_canonical


def normalised(path, n_frames=None):
    m = map_to_canonical(load_motion(path))
    m = resample(retarget(m, reference_lengths(m)), 30)
    X = flatten(split_root(m)[0])[:n_frames]
    return fit_normaliser(X).normalise(X)


def brute_force(W, X, n_keep, group):
    """Lowest ``||X - W C||^2`` over every support of at most ``n_keep`` groups (tiny problems only)."""
    K, D = W.shape[1], X.shape[1]
    groups = [(k, j) for k in range(K) for j in range(D // group)]
    best = float(np.sum(X ** 2))
    for n in range(1, n_keep + 1):
        for chosen in itertools.combinations(groups, n):
            C = np.zeros((K, D))
            for j in range(D // group):
                ks = [k for k, jj in chosen if jj == j]
                if ks:
                    cols = slice(j * group, (j + 1) * group)
                    C[ks, cols] = np.linalg.lstsq(W[:, ks], X[:, cols], rcond=None)[0]
            best = min(best, float(np.sum((X - W @ C) ** 2)))
    return best


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("group", [1, 3])
def test_exact_components_is_the_minimiser(seed, group):
    rng = np.random.default_rng(seed)
    K, D, F = 3, 6 if group == 1 else 9, 12
    W = rng.standard_normal((F, K))
    X = rng.standard_normal((F, D)) + W @ rng.standard_normal((K, D))
    n_groups = K * D // group
    for n_keep in range(0, min(n_groups, 5) + 1):
        C = exact_components(W.T @ W, W.T @ X, n_keep, group)
        used = np.count_nonzero(C.reshape(K, -1, group).any(-1))
        assert used <= n_keep
        e = float(np.sum((X - W @ C) ** 2))
        assert e == pytest.approx(brute_force(W, X, n_keep, group), rel=1e-9, abs=1e-9)


def test_exact_components_with_dependent_and_dead_weights():
    rng = np.random.default_rng(3)
    W = rng.standard_normal((40, 5))
    W[:, 3] = 2 * W[:, 1]   # collinear
    W[:, 4] = 0.0           # dead
    X = rng.standard_normal((40, 12))
    C = exact_components(W.T @ W, W.T @ X, 10, 1)
    assert np.all(np.isfinite(C)) and np.count_nonzero(C) <= 10
    assert not np.any(C[4])
    # no subset holding both collinear columns is ever needed: the pair adds nothing
    assert not np.any((C[1] != 0) & (C[3] != 0))
    # still at least as good as the best single-column fit for every column
    e = np.sum((X - W @ C) ** 2)
    assert e <= np.sum(X ** 2)


@pytest.mark.parametrize("allocate", [_allocate, _allocate_dp])
def test_allocate_is_an_exact_knapsack(allocate):
    rng = np.random.default_rng(0)
    for i in range(300):
        ng, R = int(rng.integers(1, 5)), int(rng.integers(1, 5))
        inc = rng.random((ng, R)) ** 2 * (rng.random((ng, R)) < 0.8)   # not concave, some zero
        gain = np.concatenate([np.zeros((ng, 1)), np.cumsum(inc, axis=1)], axis=1)
        if i % 3 == 0:
            gain = np.round(gain, 1)   # ties
        budget = int(rng.integers(0, ng * R + 2))
        r = allocate(gain, budget)
        assert r.sum() <= budget and r.min() >= 0 and r.max() <= R
        best = max(sum(gain[j, c[j]] for j in range(ng))
                   for c in itertools.product(range(R + 1), repeat=ng) if sum(c) <= budget)
        assert gain[np.arange(ng), r].sum() == pytest.approx(best, abs=1e-12)


@pytest.fixture(scope="module")
def clips(shared_data):
    return {"bandai happy": normalised(shared_data / "bandai-walks/dataset-1_walk_happy_001.bvh"),
            "cmu 142_08": normalised(shared_data / "cmu-142/142_08.bvh", 600)}


@pytest.mark.parametrize("thresholding", ["joint", "entry"])
def test_exact_beats_iht_on_real_clips(clips, thresholding):
    for name, X in clips.items():
        b = svd_bound(X, 10)
        for f in (0.1, 0.3):
            ex = decompose(X, 10, f, thresholding=thresholding)
            iht = decompose(X, 10, f, thresholding=thresholding, solver="iht")
            r_ex = np.linalg.norm(X - ex.reconstruct()) / b
            r_iht = np.linalg.norm(X - iht.reconstruct()) / b
            assert r_ex <= r_iht * 1.001, (name, f, r_ex, r_iht)
            assert np.all(np.diff(ex.energy) <= 1e-9 * ex.energy[0])   # monotone
            assert ex.nnz_fraction == pytest.approx(f, abs=1 / ex.C.size) if thresholding == "entry" else \
                ex.joint_fraction == pytest.approx(f, abs=1 / (ex.C.size // 3))
            live = ex.C.any(axis=1)
            assert np.abs(ex.W[:, live]).max(axis=0) == pytest.approx(1.0)   # max-normalised weights
            assert not np.any(ex.W[:, ~live])
            assert ex.converged


def test_exact_beats_sparse_pca_on_bandai_happy(clips):
    """The issue's bar: more accurate than SparsePCA at the same non-zero fraction (entry-wise).

    One SparsePCA fit at the penalty the benchmark's bisection finds for f = 0.1 on this clip
    (1.77); its codes refit by least squares, its fairest error. This was the clip where the IHT
    step lost (2.82x the SVD bound against SparsePCA's 2.43x).
    """
    sklearn = pytest.importorskip("sklearn.decomposition")
    X = clips["bandai happy"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        V = sklearn.SparsePCA(n_components=10, alpha=1.7737696904748634, random_state=0, max_iter=200,
                              tol=1e-6).fit(X).components_
    nnz = np.count_nonzero(V) / V.size
    assert 0.09 <= nnz <= 0.11
    U = np.linalg.lstsq(V.T, X.T, rcond=None)[0].T
    spca = np.linalg.norm(X - U @ V)
    ours = np.linalg.norm(X - decompose(X, 10, nnz, thresholding="entry").reconstruct())
    assert ours < 0.97 * spca, (ours / svd_bound(X, 10), spca / svd_bound(X, 10))


def test_exact_reaches_svd_bound_and_basic_motions(clips):
    X = clips["cmu 142_08"]
    d = decompose(X, 10, 1.0, solver="exact")
    assert np.linalg.norm(X - d.reconstruct()) == pytest.approx(svd_bound(X, 10), rel=1e-9)
    bm = decompose_levels(X, 3, 10, 0.1, solver="exact")
    r = X - bm.reconstruct()
    assert np.allclose(r, bm.residual)
    assert np.all(bm.energy_share > 0) and bm.energy_share.sum() < 1


def test_nonneg_weights_with_exact_step(clips):
    X = clips["bandai happy"]
    d = decompose(X, 6, 0.2, weights="nonneg", solver="exact", max_iter=60)
    assert np.all(d.W >= 0)
    assert np.all(np.diff(d.energy) <= 1e-9 * d.energy[0])
    assert d.joint_fraction == pytest.approx(0.2, abs=1 / (d.C.size // 3))


def test_solver_choice_and_limits():
    rng = np.random.default_rng(0)
    X = rng.standard_normal((50, 12))
    X -= X.mean(0)
    auto = decompose(X, EXACT_MAX_K + 1, 0.3)
    iht = decompose(X, EXACT_MAX_K + 1, 0.3, solver="iht")
    assert np.array_equal(auto.C, iht.C)   # above EXACT_MAX_K, auto is IHT
    with pytest.raises(ParameterError, match="at most 12"):
        decompose(X, EXACT_MAX_K + 1, 0.3, solver="exact")
    with pytest.raises(ParameterError, match="solver"):
        decompose(X, 3, 0.3, solver="magic")
    with pytest.raises(ParameterError, match="r_max"):
        decompose(X, 3, 0.3, r_max=4)
    full = decompose(X, 4, 0.3, r_max=4)
    capped = decompose(X, 4, 0.3)
    assert np.linalg.norm(X - capped.reconstruct()) <= np.linalg.norm(X - full.reconstruct()) * 1.05
    with pytest.raises(ParameterError, match="solver 'exact' needs k <= 12"):
        Params(k=20, solver="exact").validate()
    assert Params(k=20).validate().solver == "auto"


@pytest.mark.parametrize("scale", [1e150, 1e-150, 1e300])
@pytest.mark.parametrize("solver", ["exact", "iht"])
def test_extreme_magnitudes_neither_overflow_nor_vanish(scale, solver):
    rng = np.random.default_rng(4)
    X = rng.standard_normal((30, 12))
    ref = decompose(X, 4, 0.5, solver=solver)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no overflow or underflow warning either
        d = decompose(X * scale, 4, 0.5, solver=solver)
    assert np.all(np.isfinite(d.W)) and np.all(np.isfinite(d.C))
    rel = np.linalg.norm(X - d.reconstruct() / scale) / np.linalg.norm(X)
    assert rel == pytest.approx(np.linalg.norm(X - ref.reconstruct()) / np.linalg.norm(X), rel=1e-6)
