"""Curves: spurs inside the rest pruned, limbs kept; the zigzag of crowded spheres straightened
onto the medial axis, bends kept."""

import numpy as np
import pytest

from point2skeleton_addon.core import SkeletonizeOptions, skeletonize
from point2skeleton_addon.core.skeleton import curves
from point2skeleton_addon.core.skeleton.curves import chain_neighbours, kinks, prune_spurs, spurs, straighten
from tests.support.shapes import capsule_mesh
from tools import metrics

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
    apart): links zigzagging between such close spheres would kink it by 30-45 degrees a sphere;
    the engine's curve goes straight on, mesh and bare cloud alike."""
    mesh = capsule_mesh(radius=TUBE)
    data = _samples(mesh) if bare else mesh
    skel = skeletonize(data, options=SkeletonizeOptions(seed=0))
    turn = kinks(skel.centers, skel.edges, skel.faces)
    assert len(turn) > 20
    assert np.median(turn) < 8


def _samples(mesh) -> np.ndarray:
    import trimesh

    return np.asarray(trimesh.sample.sample_surface(mesh, 2000, seed=0)[0])


def _spine_with_hairs() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A chain of 41 spheres of radius 0.25 along x in [-1, 1] (sphere 20 in the middle), a
    hair of one sphere 0.03 off sphere 20, a strand of three spheres beside the chain from
    sphere 10, and an ear: two spheres of radius 0.05 rising 0.3 and 0.4 above sphere 30."""
    x = np.linspace(-1, 1, 41)
    c = [np.column_stack([x, np.zeros(41), np.zeros(41)])]
    r = [np.full(41, 0.25)]
    e = [np.column_stack([np.arange(40), np.arange(1, 41)])]
    c.append([[0.0, 0.03, 0.0]]), r.append([0.24]), e.append([[20, 41]])  # the hair: 41
    strand = np.column_stack([x[10] + [0.05, 0.1, 0.15], np.full(3, 0.02), np.zeros(3)])
    c.append(strand), r.append(np.full(3, 0.24)), e.append([[10, 42], [42, 43], [43, 44]])  # 42-44
    c.append([[x[30], 0.0, 0.3], [x[30], 0.0, 0.4]]), r.append([0.05, 0.05]), e.append([[30, 45], [45, 46]])
    return np.vstack(c), np.concatenate(r), np.vstack(e)


def test_hairs_and_strands_inside_the_spine_are_pruned_and_the_ear_and_the_ends_stay():
    c, r, e = _spine_with_hairs()
    gone = spurs(c, r, e, np.empty((0, 3), np.int64))
    np.testing.assert_array_equal(np.flatnonzero(gone), [41, 42, 43, 44])
    keep, edges, faces = prune_spurs(c, r, e, np.empty((0, 3), np.int64))
    assert keep.sum() == 43 and not len(faces)
    kept = c[keep]
    assert len(edges) == 42 and edges.max() == 42  # the chain's 40 links and the ear's 2, renumbered
    np.testing.assert_allclose(kept[edges[-1]], [[x, 0, z] for x, z in ((0.5, 0.3), (0.5, 0.4))])
    np.testing.assert_array_equal(kept[[0, 40]], c[[0, 40]])  # the ends of the spine


def test_a_curve_with_two_free_ends_and_the_corners_of_sheets_are_never_spurs():
    """A short curve alone (no root) stays, however crowded; a sheet's spheres are never spurs
    (a hair off a triangle's corner is)."""
    c = np.column_stack([np.linspace(0, 0.02, 3), np.zeros(3), np.zeros(3)])
    r = np.full(3, 0.25)
    line = np.array([[0, 1], [1, 2]])
    assert not spurs(c, r, line, np.empty((0, 3), np.int64)).any()
    c4 = np.vstack([c, [[0.01, 0.01, 0]]])
    r4 = np.full(4, 0.25)
    gone = spurs(c4, r4, np.array([[0, 3]]), np.array([[1, 2, 3]]))
    np.testing.assert_array_equal(gone, [True, False, False, False])


@pytest.mark.parametrize("bare", [False, True])
def test_a_thick_capsule_has_two_ends(bare):
    """The network crowds a capsule of radius 0.25 with spheres whose links braided into 22-33
    ends (strands beside the axis that stop): pruned, the curve has its two ends, or three."""
    mesh = capsule_mesh(radius=TUBE)
    skel = skeletonize(_samples(mesh) if bare else mesh, options=SkeletonizeOptions(seed=0))
    assert 2 <= metrics.free_ends(skel) <= 3
    assert np.ptp(skel.centers[:, 0]) > 1.4  # the axis still runs from one end to the other (1.6 long)
