"""Medial refinement on analytic shapes: inscribed balls, chords, moved centers."""

import numpy as np
import trimesh

from point2skeleton_addon.core.geometry.measure import winding_number
from point2skeleton_addon.core.skeleton import medial
from point2skeleton_addon.core.skeleton.medial import cover_gaps, inside_links, medial_refine
from point2skeleton_addon.core.surface.cloud import OrientedCloud, inside_chord, shrinking_ball_radius
from tests.support.shapes import capsule_mesh, mesh_samples, u_shape


def _axis_distance(x):
    """Distance ``(N,)`` from points to the capsule's axis segment x in [-0.8, 0.8]."""
    return np.hypot(np.hypot(x[:, 1], x[:, 2]), np.maximum(np.abs(x[:, 0]) - 0.8, 0))


def test_the_ball_at_any_point_of_a_sphere_is_the_sphere():
    u = np.random.default_rng(0).normal(size=(1500, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    np.testing.assert_allclose(shrinking_ball_radius(u[:50], u[:50], u), 1.0, rtol=1e-6)


def test_the_margin_keeps_mesh_facets_from_stopping_the_ball():
    """On a 24-sided prism the exact ball stops at the nearest facet edge; with a margin it
    reaches the inscribed circle (radius 0.5 cos 7.5 deg), and no further."""
    prism = trimesh.creation.cylinder(radius=0.5, height=3.0, sections=24)
    pts, normals = mesh_samples(prism, 3000)
    side = (np.abs(normals[:, 2]) < 1e-6) & (np.abs(pts[:, 2]) < 0.8)  # away from the caps
    o, n = pts[side][:200], normals[side][:200]
    inscribed = 0.5 * np.cos(np.pi / 24)
    exact = shrinking_ball_radius(o, n, pts)
    robust = shrinking_ball_radius(o, n, pts, margin=0.01 * np.linalg.norm(prism.extents))
    assert np.median(exact) < 0.6 * inscribed
    assert np.median(np.abs(robust - inscribed)) < 0.05 * inscribed


def test_the_tree_search_finds_the_same_balls_as_the_full_search():
    """The KD-tree shrinking-ball search (Ma et al.) is exact: on a U-shape's samples, big balls
    (the base) and small ones (the arms' sides) alike, with and without a margin."""
    from scipy.spatial import cKDTree

    pts, normals = mesh_samples(u_shape(), 3000)
    tree = cKDTree(pts)
    for margin in (0.0, 0.02):
        full = shrinking_ball_radius(pts, normals, pts, margin)
        fast = shrinking_ball_radius(pts, normals, pts, margin, tree)
        assert np.isfinite(full).all() and np.ptp(full) > 0.1  # balls of many sizes
        np.testing.assert_allclose(fast, full, rtol=1e-9)


def test_the_inward_chord_of_a_plate_is_its_thickness():
    plate = trimesh.creation.box(extents=[2.0, 2.0, 0.1])
    pts, normals = mesh_samples(plate, 4000)
    top = np.flatnonzero((normals[:, 2] > 0.5) & (np.abs(pts[:, :2]) < 0.7).all(1))[:40]
    diag = float(np.linalg.norm(plate.extents))
    chord = inside_chord(pts[top], -normals[top], lambda x: winding_number(x, pts, normals) > 0.5, diag)
    np.testing.assert_allclose(chord, 0.1, atol=0.02)
    away = inside_chord(pts[top], normals[top], lambda x: winding_number(x, pts, normals) > 0.5, diag)
    assert np.isnan(away).all()  # a ray that points out of the shape never enters it


def test_centers_anywhere_near_a_capsule_move_onto_its_axis():
    pts, normals = mesh_samples(capsule_mesh())
    rng = np.random.default_rng(1)
    centers = np.column_stack([rng.uniform(-0.9, 0.9, 60), rng.uniform(-0.3, 0.3, (60, 2))])
    r = medial_refine(centers, OrientedCloud.from_arrays(pts, normals))
    assert r.moved.all()
    assert np.quantile(_axis_distance(r.centers), 0.9) < 0.03  # radius 0.25
    np.testing.assert_allclose(np.median(r.radius), 0.25, atol=0.01)
    assert np.ptp(r.centers[:, 0]) > 1.2  # the centers keep their places along the axis


def test_centers_in_a_concavity_move_inside_the_shape():
    """A U of three boxes; centers in the gap between its arms are outside until refined."""
    pts, normals = mesh_samples(u_shape(), 3000)
    gap = np.column_stack([np.linspace(-0.3, 0.3, 7), np.zeros(7), np.linspace(0.5, 1.3, 7)])
    assert (winding_number(gap, pts, normals) < 0.5).all()
    r = medial_refine(gap, OrientedCloud.from_arrays(pts, normals))
    assert r.moved.all()
    assert (winding_number(r.centers, pts, normals) > 0.5).all()
    assert (np.abs(np.abs(r.centers[:, 0]) - 0.6) < 0.05).all()  # onto an arm's axis
    np.testing.assert_allclose(r.radius, 0.15, atol=0.03)


def test_inward_normals_are_flipped_and_unknown_normals_change_nothing():
    pts, normals = mesh_samples(capsule_mesh())
    centers = np.array([[0.0, 0.1, 0.0], [0.5, -0.1, 0.1], [-0.6, 0.0, -0.15]])
    outward = medial_refine(centers, OrientedCloud.from_arrays(pts, normals)).centers
    np.testing.assert_allclose(medial_refine(centers, OrientedCloud.from_arrays(pts, -normals)).centers, outward)
    r = medial_refine(centers, OrientedCloud.from_arrays(pts, np.zeros_like(normals)))
    assert not r.moved.any() and np.array_equal(r.centers, centers) and np.isnan(r.radius).all()


def test_links_across_empty_space_are_dropped():
    pts, normals = mesh_samples(u_shape(), 3000)
    cloud = OrientedCloud.from_arrays(pts, normals)
    c = np.array([[-0.6, 0, 0.1], [-0.6, 0, 1.2], [0.6, 0, 1.2], [0.6, 0, 0.1], [0, 0, 0]])
    # two faces spanning the gap between the arms, a curve edge across it, two along the arms
    edges, faces = inside_links(c, [[1, 2], [0, 1], [2, 3], [0, 4]], [[0, 1, 2], [0, 2, 3]], cloud)
    assert len(faces) == 0
    assert sorted(map(tuple, edges.tolist())) == [(0, 1), (0, 3), (0, 4), (2, 3)]  # face edges inside are kept
    inside_face = np.array([[-0.6, 0, 0.4], [-0.6, 0, 1.2], [-0.65, 0.05, 0.8]])
    edges, faces = inside_links(inside_face, np.empty((0, 2)), [[0, 1, 2]], cloud)
    assert len(faces) == 1 and len(edges) == 0


def test_uncovered_parts_get_spheres_on_their_axis():
    """Spheres only in the base: the arms get new spheres inside them, on their axes first, until
    every surface point is within the gap (or its nearest sphere's radius) of a sphere."""
    pts, normals = mesh_samples(u_shape(), 3000)
    cloud = OrientedCloud.from_arrays(pts, normals)
    base = np.column_stack([np.linspace(-0.45, 0.45, 4), np.zeros(4), np.zeros(4)])
    c, r = cover_gaps(base, np.full(4, 0.15), cloud, gap=0.05, max_new=200)
    assert 4 <= len(c) < 200
    assert cloud.inside(c).all()
    on_axis = (np.abs(np.abs(c[:, 0]) - 0.6) < 0.05) & (np.abs(c[:, 1]) < 0.05) & (np.abs(r - 0.15) < 0.02)
    assert on_axis[:2].all() and (c[:2, 0] < 0).sum() == 1  # the first two: one on each arm's axis
    all_c, all_r = np.vstack([base, c]), np.r_[np.full(4, 0.15), r]
    outside = np.linalg.norm(pts[:, None] - all_c[None], axis=-1) - all_r[None]
    assert (outside <= np.maximum(0.05, medial.CORNER * all_r)[None] + 1e-9).any(1).all()  # every point covered


def test_behind_the_nearest_tangent_planes_is_inside_near_the_surface():
    """On a unit sphere's samples: a point a tenth of the radius below the surface is behind each
    of its nearest samples' tangent planes, one a tenth above is not, nor one a hundredth above."""
    u = np.random.default_rng(2).normal(size=(2000, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    cloud = OrientedCloud.from_arrays(u, u)
    probe = u[:100]
    assert cloud.behind(0.9 * probe).all()
    assert not cloud.behind(1.1 * probe).any()
    assert not cloud.behind(1.01 * probe).any()
