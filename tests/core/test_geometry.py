import numpy as np

from point2skeleton_addon.core.geometry import winding_number


def _sphere(n=3000, seed=0):
    u = np.random.default_rng(seed).normal(size=(n, 3))
    return u / np.linalg.norm(u, axis=1, keepdims=True)


def test_winding_number_is_one_inside_and_zero_outside_a_sampled_sphere():
    p = _sphere()
    w = winding_number(np.array([[0, 0, 0], [0.5, 0.2, 0], [0, 0, -0.9], [1.1, 0, 0], [3, 3, 3]]), p, p)
    np.testing.assert_allclose(w[:3], 1.0, atol=0.1)
    np.testing.assert_allclose(w[3:], 0.0, atol=0.1)


def test_winding_number_flips_with_the_normals_and_needs_no_order():
    p = _sphere(2000, seed=1)
    q = np.random.default_rng(2).uniform(-0.7, 0.7, size=(50, 3)) / np.sqrt(3)
    perm = np.random.default_rng(3).permutation(len(p))
    np.testing.assert_allclose(winding_number(q, p, -p), -winding_number(q, p, p), atol=1e-5)
    np.testing.assert_allclose(winding_number(q, p[perm], p[perm]), winding_number(q, p, p), atol=1e-5)
