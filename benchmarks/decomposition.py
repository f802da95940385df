"""Decomposition speed and accuracy (issue 2): 600 frames, K = 10, f = 0.1, against scikit-learn's
SparsePCA at the same non-zero fraction, and METHOD.md's accuracy targets on the Bandai walks.

Run: python benchmarks/decomposition.py [--quick]
Targets: under 50 ms; more accurate than SparsePCA; SVD bound at f = 1; <= 1.9x the bound at f = 0.3;
at f = 0.3 no slower than SPLOCS (issue 14) at the same or better accuracy.
Baselines measured in the same run: the paper's IHT component step (``solver="iht"``), SparsePCA,
a SPLOCS reference (``_splocs.py``, its penalty bisected to the same joint fraction) and the
exact step's numpy path (what runs where the compiled ``_sparse`` step is not built).
``--quick`` compares with SparsePCA on three clips instead of eleven (about 40 s instead of 2-3 min).
"""

from __future__ import annotations

import sys
import warnings

import numpy as np

from _common import median_ms, paired_ms, row, shared
from _splocs import fit_at_sparsity, splocs
from motionviewer.core import decomposition as dm
from motionviewer.core.decomposition import decompose, svd_bound
from motionviewer.core.io import load_motion
from motionviewer.core.pipeline import limit_blas_threads
from motionviewer.core.preprocess import fit_normaliser, flatten, reference_lengths, resample, retarget, split_root
from motionviewer.core.skeleton import map_to_canonical

BANDAI = ("normal", "happy", "sad", "angry", "old", "proud", "tired", "not-confident")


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


def ratio(X, d, bound):
    return np.linalg.norm(X - d.reconstruct()) / bound


def main(quick=False):
    limit_blas_threads()
    X, std = normalised(shared("cmu-142/142_08.bvh"), 600)
    F, D = X.shape
    to_mm = std * 1000 / np.sqrt(F * D)
    bound = svd_bound(X, 10)
    print(f"decomposition of CMU 142_08, {F} frames x {D} columns, K = 10, f = 0.1 (one BLAS thread); "
          f"SVD bound {bound * to_mm:.2f} mm")
    base = {}
    for th in ("joint", "entry"):
        base[th], d = median_ms(lambda th=th: decompose(X, 10, 0.1, thresholding=th, solver="iht"), repeat=15)
        row(f"baseline: paper's IHT step, {th} thresholding", base[th], "ms",
            f"{ratio(X, d, bound):.3f}x the bound; {d.n_iter} iterations")
    for th, label in (("joint", "motionviewer default (exact step, joint groups)"), ("entry", "exact step, entry thresholding")):
        ms, d = median_ms(lambda th=th: decompose(X, 10, 0.1, thresholding=th), repeat=15)
        row(label, ms, "ms", f"target < 50 ms; {ms / base[th]:.2f}x the IHT time; {d.n_iter} iterations")
        row("  RMSE", ratio(X, d, bound) * bound * to_mm, "mm",
            f"{ratio(X, d, bound):.3f}x the SVD bound; nnz {d.nnz_fraction:.3f}")

    print("\nagainst scikit-learn SparsePCA at the same non-zero fraction of the components (entry-wise;")
    print("SparsePCA's penalty bisected to hit it; its codes refit by least squares, its fairest error)")
    print(f"  {'clip':<22} {'frames':>6} {'SparsePCA':>17} {'ours: exact entry':>18} {'IHT entry':>9} "
          f"{'joint':>7}   time ratio (ours/SparsePCA)")
    from sklearn.decomposition import SparsePCA

    clips = [("CMU 142_08 (600)", X)]
    if not quick:
        clips += [(f"CMU 142_{c} (600)", normalised(shared(f"cmu-142/142_{c}.bvh"), 600)[0]) for c in ("02", "09")]
    clips += [(f"Bandai {s}", normalised(shared(f"bandai-walks/dataset-1_walk_{s}_001.bvh"))[0])
              for s in (("normal", "happy") if quick else BANDAI)]
    wins, margins = 0, []
    for label, Xc in clips:
        b = svd_bound(Xc, 10)
        a, nnz, perr = sparse_pca(Xc, 0.1)

        def fit(a=a, Xc=Xc):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                return SparsePCA(n_components=10, alpha=a, random_state=0, max_iter=200, tol=1e-6).fit(Xc)

        spca_ms, _ = median_ms(fit, repeat=3, warmup=0)
        e_ms, de = median_ms(lambda Xc=Xc: decompose(Xc, 10, nnz, thresholding="entry"), repeat=5)
        re = ratio(Xc, de, b)
        ri = ratio(Xc, decompose(Xc, 10, nnz, thresholding="entry", solver="iht"), b)
        rj = ratio(Xc, decompose(Xc, 10, nnz), b)
        wins += re < perr / b
        margins.append(1 - re / (perr / b))
        print(f"  {label:<22} {Xc.shape[0]:>6} {perr / b:>7.3f}x {spca_ms:>6.0f} ms {re:>7.3f}x {e_ms:>6.1f} ms "
              f"{ri:>8.3f}x {rj:>6.3f}x   {e_ms / spca_ms:.3f}  (nnz {nnz:.3f})")
    print(f"  exact entry step more accurate than SparsePCA on {wins} of {len(clips)} clips; error lower by "
          f"{100 * min(margins):.1f}-{100 * max(margins):.1f}% (median {100 * float(np.median(margins)):.1f}%)")
    print("  (x = error as a multiple of the rank-10 SVD bound; joint groups are a stricter constraint than entries)")

    print("\naccuracy on the Bandai-Namco walks (K = 10, joint groups, signed weights; METHOD.md targets)")
    print(f"  {'clip':<16} {'bound mm':>8} {'f=1':>6} {'f=0.3':>6} {'f=0.1':>6}   IHT step: {'f=0.3':>6} {'f=0.1':>6}"
          f"   time ms, exact / IHT: {'f=0.3':>9} {'f=0.1':>9}")
    for style in BANDAI:
        Xb, s = normalised(shared(f"bandai-walks/dataset-1_walk_{style}_001.bvh"))
        b = svd_bound(Xb, 10)
        r = [ratio(Xb, decompose(Xb, 10, f), b) for f in (1.0, 0.3, 0.1)]
        ri = [ratio(Xb, decompose(Xb, 10, f, solver="iht"), b) for f in (0.3, 0.1)]
        ms = {(f, solver): median_ms(lambda f=f, solver=solver: decompose(Xb, 10, f, solver=solver), repeat=3,
                                     warmup=0)[0]
              for f in (0.3, 0.1) for solver in ("auto", "iht")}
        mm = b * s * 1000 / np.sqrt(Xb.size)
        times = "  ".join(f"{ms[(f, 'auto')]:>4.0f}/{ms[(f, 'iht')]:<4.0f}" for f in (0.3, 0.1))
        print(f"  {style:<16} {mm:>8.2f} {r[0]:>6.3f} {r[1]:>6.2f} {r[2]:>6.2f}   {'':>9} {ri[0]:>6.2f} {ri[1]:>6.2f}"
              f"   {'':>23} {times}")


def against_splocs(quick=False, rounds=15):
    """f = 0.3, joint groups: SPLOCS's time and error against ours, with and without the compiled step.

    SPLOCS and ours are timed in turns, ``rounds`` rounds per clip (:func:`_common.paired_ms`),
    and the verdict is the median of the rounds' ratios: back-to-back medians of 5 moved by up to
    2x between runs of this benchmark on this machine, the paired ratios by about 10%.
    """
    print("\nf = 0.3 against SPLOCS (K = 10, joint fraction 0.3; SPLOCS: 10 iterations x 10 ADMM steps, its "
          "penalty bisected to the fraction;\n ours: the default exact solver, compiled step "
          f"{'built' if dm._sparse is not None else 'NOT built'}; SPLOCS and ours timed in turns, {rounds} rounds: "
          "median ms, and the median of the rounds' ratios with their 10-90% range)")
    print(f"  {'clip':<20} {'SPLOCS ms':>9} {'err':>6} {'ours ms':>8} {'err':>6} {'ours/SPLOCS':>11} {'10-90%':>11}   "
          f"{'numpy step ms':>13} {'speed-up':>8}")
    names = [f"Bandai {s}" for s in BANDAI] + [f"CMU 142_{c}" for c in ("08", "02", "09")]
    paths = [f"bandai-walks/dataset-1_walk_{s}_001.bvh" for s in BANDAI] + [f"cmu-142/142_{c}.bvh"
                                                                           for c in ("08", "02", "09")]
    if quick:
        names, paths = names[:2] + names[-1:], paths[:2] + paths[-1:]
    ratios, wins = [], 0
    kernel = dm._sparse
    for label, rel in zip(names, paths):
        X = normalised(shared(rel))[0]
        b = svd_bound(X, 10)
        lam, frac, W, C = fit_at_sparsity(X, 0.3)
        (sp_t, ours_t), ((W, C), d) = paired_ms([lambda X=X, lam=lam: splocs(X, 10, lam),
                                                 lambda X=X: decompose(X, 10, 0.3)], rounds=rounds)
        sp_err = np.linalg.norm(X - W @ C) / b
        dm._sparse = None
        try:
            np_ms, _ = median_ms(lambda X=X: decompose(X, 10, 0.3), repeat=3, warmup=0)
        finally:
            dm._sparse = kernel
        ms, sp_ms = float(np.median(ours_t)), float(np.median(sp_t))
        per_round = np.array(ours_t) / np.array(sp_t)
        r, lo, hi = (float(v) for v in np.percentile(per_round, [50, 10, 90]))
        err = ratio(X, d, b)
        ratios.append(r)
        wins += r <= 1.0
        print(f"  {label:<20} {sp_ms:>9.1f} {sp_err:>5.2f}x {ms:>8.1f} {err:>5.2f}x {r:>11.2f} {lo:>5.2f}-{hi:<5.2f}   "
              f"{np_ms:>13.1f} {np_ms / ms:>7.1f}x")
    print(f"  no slower than SPLOCS on {wins} of {len(ratios)} clips; time ratio {min(ratios):.2f}-{max(ratios):.2f} "
          f"(median {float(np.median(ratios)):.2f}); errors as multiples of the rank-10 SVD bound")


if __name__ == "__main__":
    main(quick="--quick" in sys.argv[1:])
    against_splocs(quick="--quick" in sys.argv[1:])
