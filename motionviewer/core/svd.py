"""A singular value decomposition that does not give up: numpy's, and LAPACK's other driver where it fails.

numpy calls LAPACK's divide-and-conquer ``gesdd``, which on rare finite matrices stops with "SVD
did not converge" (found: the second residual of Bandai normal vs proud's warped B at k = 6,
f = 1, seven levels, whose ``gesdd`` failed with this machine's OpenBLAS). The QR-iteration driver
``gesvd`` (scipy, imported only then) solves the same problem more slowly and converges there.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from motionviewer.core.errors import MotionViewerError

__all__ = ["svd"]


def svd(X: npt.ArrayLike, full_matrices: bool = False, compute_uv: bool = True) -> Any:
    """``np.linalg.svd(X, full_matrices, compute_uv)``, retried with ``gesvd`` where ``gesdd`` fails.

    Parameters
    ----------
    X : ndarray, shape (m, n)
    full_matrices, compute_uv : bool
        As numpy's.

    Returns
    -------
    (U, s, Vt) or s
        As :func:`numpy.linalg.svd`.

    Raises
    ------
    MotionViewerError
        Where the matrix is not finite, or neither driver converges.
    """
    A = np.asarray(X, dtype=float)
    try:
        if compute_uv:
            return np.linalg.svd(A, full_matrices=full_matrices)
        return np.linalg.svd(A, compute_uv=False)
    except np.linalg.LinAlgError:
        if not np.isfinite(A).all():
            raise MotionViewerError("the motion holds non-finite numbers (NaN or infinity) where it is decomposed") from None
        from scipy.linalg import LinAlgError, svd as scipy_svd

        try:
            return scipy_svd(A, full_matrices=full_matrices, compute_uv=compute_uv, lapack_driver="gesvd",
                             check_finite=False)
        except LinAlgError:
            raise MotionViewerError(f"the singular value decomposition of a {A.shape[0]} x {A.shape[1]} matrix did "
                                    "not converge with either LAPACK driver") from None
