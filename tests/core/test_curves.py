"""Curve chains: the zigzag of crowded spheres straightened onto the medial axis, bends kept."""

import numpy as np
import pytest
from shapes import capsule_mesh

from point2skeleton_addon.core import SkeletonizeOptions, curves, skeletonize
from point2skeleton_addon.core.curves import chain_neighbours, kinks, straighten

TUBE = 0.25  # the tubes' radius


def _segment_distance(x: np.ndarray) -> np.ndarray:
    """Distance ``(N,)`` from points to the axis segment x in [-0.8, 0.8] of ``capsule_mesh``."""
    return np.hypot(np.hypot(x[:, 1], x[:, 2]), np.maximum(np.abs(x[:, 0]) - 0.8, 0))


def _circle_distance(x: np.ndarray) -> np.ndarray:
    """Distance ``(N,)`` from points to the unit circle in the xy-plane (a torus's axis)."""
    return np.hypot(np.hypot(x[:, 0], x[:, 1]) - 1.0, x[:, 2])


def _chain(count: int, closed: bool = False) -> np.ndarray:
    e = np.column_stack([np.arange(count - 1), np.arange(1, count)])
    return np.vstack([e, [[count - 1, 0]]]) if closed else e


def test_a_zigzag_in_a_tube_goes_straight_onto_its_axis():
    """Spheres crowded along a capsule, each a third of the radius off the axis, the other way
    from its neighbours: the chain kinks by about 90 degrees at each. Straightened, it runs along
    the axis, the ends stay, and no sphere leaves the tube or gets smaller."""
    x = np.linspace(-0.7, 0.7, 21)
    c = np.column_stack([x, np.where(np.arange(21) % 2, 1.0, -1.0) * TUBE / 3, np.zeros(21)])
    c[[0, -1], 1] = 0.0
    edges = _chain(21)
    radius = lambda p: TUBE - _segment_distance(p)  # noqa: E731 (the inscribed radius in the tube)
    before = kinks(c, edges, np.empty((0, 3)))
    assert np.median(before) > 60
    out = straighten(c, edges, np.empty((0, 3)), lambda p: radius(p) > 0, radius)
    assert np.median(kinks(out, edges, np.empty((0, 3)))) < 10
    assert _segment_distance(out).max() < 0.3 * _segment_distance(c).max()
    assert (radius(out) >= radius(c) - 1e-12).all()
    np.testing.assert_array_equal(out[[0, -1]], c[[0, -1]])


def test_a_closed_curve_around_a_torus_keeps_to_its_axis():
    """A loop of spheres on a torus's axis circle, a little off it: plain smoothing shrinks such a
    loop towards the torus's hole (here about 0.3 in 5 steps for 12 spheres); straightened, every
    sphere stays on the axis, as no step towards the hole keeps its radius."""
    t = np.linspace(0, 2 * np.pi, 12, endpoint=False)
    wobble = 1 + 0.02 * np.where(np.arange(12) % 2, 1.0, -1.0)
    c = np.column_stack([wobble * np.cos(t), wobble * np.sin(t), np.zeros(12)])
    edges = _chain(12, closed=True)
    radius = lambda p: 0.12 - _circle_distance(p)  # noqa: E731
    out = straighten(c, edges, np.empty((0, 3)), lambda p: radius(p) > 0, radius)
    assert _circle_distance(out).max() <= _circle_distance(c).max() + 1e-12
    plain = c.copy()
    for _ in range(curves.STEPS):
        plain = plain + curves.STEP * ((np.roll(plain, 1, 0) + np.roll(plain, -1, 0)) / 2 - plain)
    assert _circle_distance(plain).max() > 5 * _circle_distance(out).max()


def test_spheres_of_sheets_branches_and_ends_stay_where_they_are():
    """Only spheres with two curve links and no face are in a chain: a branch point, an end and
    the corners of a triangle keep their place, whatever the zigzag around them."""
    rng = np.random.default_rng(0)
    c = rng.normal(scale=0.05, size=(7, 3))
    edges = np.array([[0, 1], [1, 2], [2, 3], [2, 4], [4, 5]])  # 2 branches at sphere 2
    faces = np.array([[4, 5, 6]])
    at, nb = chain_neighbours(7, edges, faces)
    np.testing.assert_array_equal(at, [1])
    np.testing.assert_array_equal(np.sort(nb[0]), [0, 2])
    out = straighten(c, edges, faces, lambda p: np.ones(len(p), bool), lambda p: np.ones(len(p)))
    np.testing.assert_array_equal(np.delete(out, 1, 0), np.delete(c, 1, 0))
    np.testing.assert_allclose(out[1], c[1] + (1 - 0.5**curves.STEPS) * ((c[0] + c[2]) / 2 - c[1]))


@pytest.mark.parametrize("bare", [False, True])
def test_the_skeleton_of_a_thick_capsule_is_a_straight_curve(bare):
    """A capsule of radius 0.25 holds its spheres close together along the axis (about 0.015
    apart), where the links zigzagged between them by 30-45 degrees a sphere: the engine's curve
    now goes straight on, mesh and bare cloud alike."""
    mesh = capsule_mesh(radius=TUBE)
    data = _samples(mesh) if bare else mesh
    skel = skeletonize(data, options=SkeletonizeOptions(seed=0))
    turn = kinks(skel.centers, skel.edges, skel.faces)
    assert len(turn) > 20
    assert np.median(turn) < 8


def _samples(mesh) -> np.ndarray:
    import trimesh

    return np.asarray(trimesh.sample.sample_surface(mesh, 2000, seed=0)[0])
