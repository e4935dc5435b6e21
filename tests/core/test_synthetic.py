import numpy as np

from tools.synthetic import random_shape, signed_distance, surface_normals, surface_samples


def test_primitive_samples_lie_on_their_surface():
    rng = np.random.default_rng(0)
    for kind, p in [("capsule", (0.2, 1.0)), ("box", (0.3, 0.2, 0.05)), ("torus", (0.5, 0.1, 4.0))]:
        assert np.abs(signed_distance(kind, p, surface_samples(kind, p, 500, rng))).max() < 1e-9


def test_random_shapes_are_deterministic_and_finite():
    a, na = random_shape(np.random.default_rng(3))
    b, nb = random_shape(np.random.default_rng(3))
    assert a.shape == na.shape == (2000, 3) and np.array_equal(a, b) and np.array_equal(na, nb)
    assert np.isfinite(a).all() and np.ptp(a, axis=0).max() > 0.1
    np.testing.assert_allclose(np.linalg.norm(na, axis=1), 1.0, atol=1e-5)


def test_normals_point_outward():
    """Stepping along a normal leaves a capsule; stepping against it enters."""
    rng = np.random.default_rng(1)
    p = (0.2, 1.0)
    x = surface_samples("capsule", p, 300, rng)
    n = surface_normals("capsule", p, x)
    assert (signed_distance("capsule", p, x + 0.01 * n) > 0.009).all()
    assert (signed_distance("capsule", p, x - 0.01 * n) < -0.009).all()
