import numpy as np

from point2skeleton_addon.core.geometry.measure import (
    cross3,
    dot3,
    gram,
    group_max,
    group_mean,
    group_sum,
    norm3,
    point_areas,
    winding_field,
    winding_number,
)
from point2skeleton_addon.core.geometry.neighbours import Neighbours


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


def test_neighbours_are_the_nearest_points_and_give_a_sphere_its_area():
    p = _sphere(2000, seed=4)
    near = Neighbours.of(p, 9)
    d = np.linalg.norm(p[:, None] - p[None], axis=-1)
    np.testing.assert_allclose(near.distance, np.sort(d, axis=1)[:, :9], atol=1e-12)
    np.testing.assert_array_equal(near.index[:, 0], np.arange(len(p)))  # each point first
    idx, dist = near.first(17)  # more than were searched: searched again
    np.testing.assert_allclose(dist, np.sort(d, axis=1)[:, :17], atol=1e-12)
    np.testing.assert_allclose(d[np.arange(len(p))[:, None], idx], dist, atol=1e-12)
    areas = point_areas(p, neighbours=near)
    np.testing.assert_array_equal(areas, point_areas(p))  # the same as its own search
    np.testing.assert_allclose(areas.sum(), 4 * np.pi, rtol=0.1)  # the unit sphere's area


def test_winding_number_of_one_query_is_that_of_a_batch():
    p = _sphere(2000, seed=5)
    q = np.random.default_rng(6).uniform(-1.2, 1.2, size=(300, 3))
    field = winding_field(p, p)
    batch = field(q)
    assert np.array_equal(np.concatenate([field(x[None]) for x in q]), batch)
    assert np.array_equal(field(q[:129]), batch[:129])  # a last block of one query


def test_gram_is_the_neighbourhoods_covariance_as_einsum_sums_it():
    rng = np.random.default_rng(4)
    spread = rng.normal(size=(300, 16, 3))
    spread[:100, :, 2] = 0.0  # flat neighbourhoods: their covariance has no z row or column
    spread[100:150, :, 1] = -0.0
    cov = gram(spread)
    assert cov.shape == (300, 3, 3)
    expected = np.einsum("pki,pkj->pij", spread, spread)
    assert np.array_equal(cov, expected)
    assert np.array_equal(np.signbit(cov), np.signbit(expected))
    assert not cov[:100, 2].any() and not cov[:100, :, 2].any()
    np.testing.assert_allclose(cov, spread.transpose(0, 2, 1) @ spread, rtol=1e-12, atol=1e-12)
    basis, z = rng.normal(size=(50, 16, 6)), rng.normal(size=(50, 16))
    assert np.array_equal(gram(basis, basis), np.einsum("pki,pkj->pij", basis, basis))
    assert np.array_equal(gram(basis, z[..., None])[..., 0], np.einsum("pki,pk->pi", basis, z))


def test_dot3_cross3_norm3_are_numpys_sums_and_products_bit_for_bit():
    rng = np.random.default_rng(5)
    a, b = rng.normal(size=(400, 16, 3)), rng.normal(size=(400, 1, 3))
    a[a > 1.5] = -0.0  # signed zeros: a sum from zero is never -0.0
    a[:10] = -0.0
    for x, y in ((a, b), (a.astype(np.float32), b.astype(np.float32)), (a[:, 0], a[:, 1])):
        dot = dot3(x, y)
        assert dot.dtype == (x * y).dtype and np.array_equal(dot, (x * y).sum(-1))
        assert np.array_equal(np.signbit(dot), np.signbit((x * y).sum(-1)))
        assert np.array_equal(cross3(x, y), np.cross(x, y))
        assert np.array_equal(norm3(x), np.linalg.norm(x, axis=-1))
    assert not np.signbit(dot3(a[:10], b[:10])).any()  # all -0.0 products: +0.0, as numpy's sum gives
    e = np.eye(3)
    np.testing.assert_array_equal(cross3(e[0], e[1]), e[2])  # x cross y is z
    np.testing.assert_array_equal(norm3(np.array([[3.0, 4.0, 12.0]])), [13.0])
    four = rng.normal(size=(5, 4))
    assert np.array_equal(dot3(four, four), (four * four).sum(-1))  # not 3-vectors: numpy's own sum


def test_group_reductions_are_numpys_along_the_groups_bit_for_bit():
    rng = np.random.default_rng(6)
    for a in (rng.normal(size=(300, 16, 32)).astype(np.float32), rng.normal(size=(200, 16, 3))):
        a[a < -1] = -0.0
        for mine, theirs in ((group_max, a.max(1)), (group_sum, a.sum(1)), (group_mean, a.mean(1))):
            out = mine(a)
            assert out.dtype == theirs.dtype and np.array_equal(out, theirs)
            assert np.array_equal(np.signbit(out), np.signbit(theirs))
    groups = np.array([[[1.0, 5.0], [3.0, -2.0], [2.0, 4.0]]])  # one group of three 2-vectors
    np.testing.assert_array_equal(group_max(groups), [[3.0, 5.0]])
    np.testing.assert_array_equal(group_sum(groups), [[6.0, 7.0]])
    np.testing.assert_array_equal(group_mean(groups), [[2.0, 7.0 / 3.0]])
