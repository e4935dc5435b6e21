import sys

import numpy as np
from conftest import ROOT

sys.path.insert(0, str(ROOT / "tools"))

from synthetic import _normals, _sample, _sdf, random_shape  # noqa: E402


def test_primitive_samples_lie_on_their_surface():
    rng = np.random.default_rng(0)
    for kind, p in [("capsule", (0.2, 1.0)), ("box", (0.3, 0.2, 0.05)), ("torus", (0.5, 0.1, 4.0))]:
        assert np.abs(_sdf(kind, p, _sample(kind, p, 500, rng))).max() < 1e-9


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
    x = _sample("capsule", p, 300, rng)
    n = _normals("capsule", p, x)
    assert (_sdf("capsule", p, x + 0.01 * n) > 0.009).all() and (_sdf("capsule", p, x - 0.01 * n) < -0.009).all()
