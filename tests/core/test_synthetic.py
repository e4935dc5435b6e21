import sys

import numpy as np
from conftest import ROOT

sys.path.insert(0, str(ROOT / "tools"))

from synthetic import _sample, _sdf, random_shape  # noqa: E402


def test_primitive_samples_lie_on_their_surface():
    rng = np.random.default_rng(0)
    for kind, p in [("capsule", (0.2, 1.0)), ("box", (0.3, 0.2, 0.05)), ("torus", (0.5, 0.1, 4.0))]:
        assert np.abs(_sdf(kind, p, _sample(kind, p, 500, rng))).max() < 1e-9


def test_random_shapes_are_deterministic_and_finite():
    a = random_shape(np.random.default_rng(3))
    b = random_shape(np.random.default_rng(3))
    assert a.shape == (2000, 3) and np.array_equal(a, b)
    assert np.isfinite(a).all() and np.ptp(a, axis=0).max() > 0.1
