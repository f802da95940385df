"""The light stand-ins of core/lite.py give scipy's results (they keep scipy.ndimage,
scipy.optimize and scipy.spatial out of the command line's start-up)."""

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


def test_rotvec_matrices_are_scipys():
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(4)
    v = rng.standard_normal((3000, 3)) * rng.choice([0.0, 1e-6, 1e-3, 0.5, 3.0, 10.0], (3000, 1))
    v[:20] *= 1e-3 / np.maximum(np.linalg.norm(v[:20], axis=1, keepdims=True), 1e-300)  # at the Taylor switch
    assert np.allclose(lite.rotvec_matrices(v), Rotation.from_rotvec(v).as_matrix(), rtol=0, atol=1e-15)
    assert lite.rotvec_matrices([0.1, 0.2, 0.3]).shape == (3, 3)


def _euler_inputs(seq, rng):
    """Random rotations, rotations at and near gimbal lock, half turns, and matrices a little off
    orthogonal (scipy takes the nearest rotation of those)."""
    from scipy.spatial.transform import Rotation

    r = Rotation.random(500, random_state=rng).as_matrix()
    mid = 90.0 if seq[0].lower() != seq[2].lower() else 0.0
    e = rng.uniform(-180, 180, (300, 3))
    e[:100, 1] = mid
    e[100:200, 1] = mid - 1e-6 * rng.random(100)
    e[200:, 1] = -mid if mid else 180.0
    locked = Rotation.from_euler(seq, e, degrees=True).as_matrix()
    half_turns = np.array([np.eye(3), np.diag([1.0, -1, -1]), np.diag([-1.0, 1, -1]), np.diag([-1.0, -1, 1])])
    return [r, locked, half_turns, r[:100] * (1 + 1e-9 * rng.standard_normal((100, 3, 3))), r[:50] * 1.01,
            r[:50] + 1e-3 * rng.standard_normal((50, 3, 3))]


@pytest.mark.parametrize("seq", ["ZXY", "ZYX", "XYZ", "YXZ", "ZXZ", "XYX", "zxy", "xyz", "zyz"])
def test_matrices_euler_is_scipys_gimbal_lock_and_its_warning_included(seq):
    import warnings

    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(5)
    for m in _euler_inputs(seq, rng):
        for degrees in (True, False):
            with warnings.catch_warnings(record=True) as theirs:
                warnings.simplefilter("always")
                expected = Rotation.from_matrix(m).as_euler(seq, degrees=degrees)
            with warnings.catch_warnings(record=True) as ours:
                warnings.simplefilter("always")
                got = lite.matrices_euler(seq, m, degrees=degrees)
            assert np.allclose(got, expected, rtol=0, atol=1e-12), (seq, np.abs(got - expected).max())
            assert [str(w.message) for w in ours] == [str(w.message) for w in theirs]
    assert lite.matrices_euler(seq, lite.euler_matrices(seq, [0.1, 0.2, 0.3])).shape == (3,)


def test_matrices_euler_refuses_what_scipy_refuses():
    from scipy.spatial.transform import Rotation

    for seq, m in (("ZX", np.eye(3)), ("ZXx", np.eye(3)), ("ZZX", np.eye(3)), ("ZXY", -np.eye(3)),
                   ("ZXY", np.zeros((3, 3)))):
        with pytest.raises(ValueError) as theirs:
            Rotation.from_matrix(m).as_euler(seq)
        with pytest.raises(ValueError) as ours:
            lite.matrices_euler(seq, m)
        assert str(ours.value) == str(theirs.value)


def test_euler_quats_are_scipys():
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(6)
    for seq in ("ZXY", "ZYX", "XYZ", "zxy", "xz", "Y", "z", "ZXZ"):
        ang = rng.uniform(-720, 720, (500, len(seq)))
        ang[:20] = 0.0
        ang[20:40] = 180.0
        expected = Rotation.from_euler(seq, ang, degrees=True).as_quat()  # the sign included
        assert np.allclose(lite.euler_quats(seq, ang, degrees=True), expected, rtol=0, atol=1e-15)
    assert np.allclose(lite.euler_quats("XY", [0.3, 0.2]), Rotation.from_euler("XY", [0.3, 0.2]).as_quat(), atol=1e-15)
    with pytest.raises(ValueError):
        lite.euler_quats("Xy", [1.0, 2.0])
