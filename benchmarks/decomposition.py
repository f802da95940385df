"""Decomposition speed and accuracy (issue 2): 600 frames, K = 10, f = 0.1, against scikit-learn's
SparsePCA at the same non-zero fraction, and METHOD.md's accuracy targets on the Bandai walks.

Run: python benchmarks/decomposition.py
Targets: under 50 ms; more accurate than SparsePCA; SVD bound at f = 1; <= 1.9x the bound at f = 0.3.
"""

from __future__ import annotations

import warnings

import numpy as np

from _common import median_ms, row, shared
from motionviewer.core.decomposition import decompose, svd_bound
from motionviewer.core.io import load_motion
from motionviewer.core.pipeline import limit_blas_threads
from motionviewer.core.preprocess import fit_normaliser, flatten, reference_lengths, resample, retarget, split_root
from motionviewer.core.skeleton import map_to_canonical


def normalised(path, n_frames=None):
    m = map_to_canonical(load_motion(path))
    m = resample(retarget(m, reference_lengths(m)), 30)
    X = flatten(split_root(m)[0])
    if n_frames:
        X = X[:n_frames]
    n = fit_normaliser(X)
    return n.normalise(X), n.std


def sparse_pca(X, target_nnz, K=10):
    """SparsePCA with its penalty bisected until components_ has ``target_nnz`` of entries non-zero."""
    from sklearn.decomposition import SparsePCA

    lo, hi = 1e-3, 50.0
    best = None
    for _ in range(10):
        a = np.sqrt(lo * hi)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            est = SparsePCA(n_components=K, alpha=a, random_state=0, max_iter=200, tol=1e-6).fit(X)
        nnz = np.count_nonzero(est.components_) / est.components_.size
        if best is None or abs(nnz - target_nnz) < abs(best[1] - target_nnz):
            best = (a, nnz, est)
        if nnz > target_nnz:
            lo = a
        else:
            hi = a
    a, nnz, est = best
    V = est.components_
    # fairest reconstruction for SparsePCA: least-squares codes for its sparse components
    U = np.linalg.lstsq(V.T, X.T, rcond=None)[0].T
    return a, nnz, np.linalg.norm(X - U @ V)


def main():
    limit_blas_threads()
    X, std = normalised(shared("cmu-142/142_08.bvh"), 600)
    F, D = X.shape
    to_mm = std * 1000 / np.sqrt(F * D)
    print(f"decomposition of CMU 142_08, {F} frames x {D} columns, K = 10, f = 0.1 (one BLAS thread)")
    ours_ms, d = median_ms(lambda: decompose(X, 10, 0.1), repeat=15)
    err = np.linalg.norm(X - d.reconstruct())
    bound = svd_bound(X, 10)
    row("motionviewer decompose (joint groups, default)", ours_ms, "ms", f"target < 50 ms; {d.n_iter} iterations")
    row("  RMSE", err * to_mm, "mm", f"{err / bound:.2f}x the SVD bound ({bound * to_mm:.2f} mm); nnz {d.nnz_fraction:.3f}")
    entry_ms, de = median_ms(lambda: decompose(X, 10, 0.1, thresholding="entry"), repeat=15)
    err_e = np.linalg.norm(X - de.reconstruct())
    row("motionviewer decompose (entry thresholding)", entry_ms, "ms", f"{de.n_iter} iterations")
    row("  RMSE", err_e * to_mm, "mm", f"{err_e / bound:.2f}x the SVD bound; nnz {de.nnz_fraction:.3f}")

    print("\nagainst scikit-learn SparsePCA at the same non-zero fraction of the components (entry-wise;")
    print("SparsePCA's penalty bisected to hit it; its codes refit by least squares, its fairest error)")
    print(f"  {'clip':<22} {'frames':>6} {'SparsePCA':>16} {'ours: entry':>16} {'ours: joint':>16}   time ratio (entry/SparsePCA)")
    from sklearn.decomposition import SparsePCA

    clips = [("CMU 142_08 (600)", X), ("Bandai normal", normalised(shared("bandai-walks/dataset-1_walk_normal_001.bvh"))[0]),
             ("Bandai happy", normalised(shared("bandai-walks/dataset-1_walk_happy_001.bvh"))[0])]
    for label, Xc in clips:
        b = svd_bound(Xc, 10)
        a, nnz, perr = sparse_pca(Xc, 0.1)

        def fit(a=a, Xc=Xc):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                return SparsePCA(n_components=10, alpha=a, random_state=0, max_iter=200, tol=1e-6).fit(Xc)

        spca_ms, _ = median_ms(fit, repeat=3, warmup=0)
        e_ms, de = median_ms(lambda Xc=Xc: decompose(Xc, 10, nnz, thresholding="entry"), repeat=5)
        dj = decompose(Xc, 10, nnz)
        re = np.linalg.norm(Xc - de.reconstruct()) / b
        rj = np.linalg.norm(Xc - dj.reconstruct()) / b
        print(f"  {label:<22} {Xc.shape[0]:>6} {perr / b:>7.3f}x {spca_ms:>6.0f}ms {re:>7.3f}x {e_ms:>6.1f}ms {rj:>7.3f}x {'':>7}   {e_ms / spca_ms:.3f}"
              f"  (nnz {nnz:.3f})")
    print("  (x = error as a multiple of the rank-10 SVD bound; joint groups are a stricter constraint than entries)")

    print("\naccuracy on the Bandai-Namco walks (K = 10, joint groups, signed weights; METHOD.md targets)")
    print(f"  {'clip':<16} {'bound mm':>8} {'f=1':>6} {'f=0.3':>6} {'f=0.1':>6}   f=0.3 with: {'fixed step':>10} {'paper init':>10}")
    for style in ("normal", "happy", "sad", "angry", "old", "proud", "tired", "not-confident"):
        Xb, s = normalised(shared(f"bandai-walks/dataset-1_walk_{style}_001.bvh"))
        b = svd_bound(Xb, 10)
        r = [np.linalg.norm(Xb - decompose(Xb, 10, f).reconstruct()) / b for f in (1.0, 0.3, 0.1)]
        rf = np.linalg.norm(Xb - decompose(Xb, 10, 0.3, step="fixed").reconstruct()) / b
        rg = np.linalg.norm(Xb - decompose(Xb, 10, 0.3, init="greedy").reconstruct()) / b
        mm = b * s * 1000 / np.sqrt(Xb.size)
        print(f"  {style:<16} {mm:>8.2f} {r[0]:>6.3f} {r[1]:>6.2f} {r[2]:>6.2f}   {'':>11} {rf:>10.2f} {rg:>10.2f}")


if __name__ == "__main__":
    main()
