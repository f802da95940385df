"""The light stand-ins of core/lite.py give scipy's results (they keep scipy.ndimage and
scipy.optimize out of the command line's start-up)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage, optimize

from motionviewer.core import lite


def test_linear_sum_assignment_is_scipys_ties_included():
    rng = np.random.default_rng(10)
    for t in range(600):
        n, m = (int(x) for x in rng.integers(1, 13, 2))
        if t % 3 == 0:
            m = n
        c = rng.integers(0, 3, (n, m)).astype(float) if t % 2 else rng.standard_normal((n, m))
        r0, c0 = optimize.linear_sum_assignment(c)
        r1, c1 = lite.linear_sum_assignment(c)
        assert np.array_equal(r0, r1) and np.array_equal(c0, c1), (c, c0, c1)
    r, c = lite.linear_sum_assignment(np.ones((4, 4)))
    assert c.tolist() == [0, 1, 2, 3]


@pytest.mark.parametrize("mode", ["nearest", "wrap"])
def test_gaussian_filter1d_is_scipys(mode):
    rng = np.random.default_rng(1)
    for sigma in (0.3, 1.0, 1.4, 2.5, 15.0):
        x = rng.standard_normal((120, 4, 3))
        for axis in (0, 1, -1):
            got = lite.gaussian_filter1d(x, sigma, axis=axis, mode=mode)
            assert np.allclose(got, ndimage.gaussian_filter1d(x, sigma, axis=axis, mode=mode), rtol=0, atol=1e-13)
    y = rng.standard_normal(7)
    assert np.allclose(lite.gaussian_filter1d(y, 40.0), ndimage.gaussian_filter1d(y, 40.0, mode="nearest"), atol=1e-13)


def test_binary_morphology_is_scipys():
    rng = np.random.default_rng(2)
    for _ in range(300):
        x = rng.random(int(rng.integers(1, 60))) < rng.random()
        st = np.ones(int(rng.integers(1, 9)), dtype=bool)
        for name in ("binary_opening", "binary_closing"):
            expected = getattr(ndimage, name)(x, st, border_value=0)
            assert np.array_equal(getattr(lite, name)(x, st, border_value=0), expected), (name, x, len(st))


def test_euler_matrices_are_scipys():
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(3)
    for seq in ("ZXY", "ZYX", "XYZ", "zxy", "xz", "Y", "z", "YXZ"):
        ang = rng.uniform(-180, 180, (50, len(seq)))
        expected = Rotation.from_euler(seq, ang, degrees=True).as_matrix()
        assert np.allclose(lite.euler_matrices(seq, ang, degrees=True), expected, rtol=0, atol=1e-14)
    assert np.allclose(lite.euler_matrices("XY", [0.3, 0.2]), Rotation.from_euler("XY", [0.3, 0.2]).as_matrix(), atol=1e-15)
    with pytest.raises(ValueError):
        lite.euler_matrices("Xy", [1.0, 2.0])
