"""Links from the restricted power diagram, end to end through the engine, on shapes whose
skeleton is known: a tube is a curve, a plate a sheet, a part one piece, no triangle crosses."""

import numpy as np
import pytest
import trimesh

from point2skeleton_addon.core import SkeletalMesh, skeletonize
from point2skeleton_addon.core.geometry.measure import nearest_distances
from point2skeleton_addon.core.skeleton.cleanup import (
    _segment_hits_triangle,
    crossing_pairs,
    folded_pairs,
    triangle_altitude,
)
from point2skeleton_addon.core.skeleton.power_links import least_power, power_links
from point2skeleton_addon.core.surface.samples import part_labels, sample_graph
from tests.support.shapes import capsule_mesh, curve_share, mesh_samples, pieces, plate_mesh, u_shape


def test_crossing_triangles_are_found_and_neighbours_are_not():
    v = np.array(
        [
            [0, 0, 0],
            [2, 0, 0],
            [0, 2, 0],
            [0.5, 0.5, -1],
            [0.5, 0.5, 1],
            [1.5, 1.5, 1.0],
            [3, 3, 3],
            [4, 3, 3],
            [3, 4, 3],
        ],
        float,
    )
    faces = np.array([[0, 1, 2], [3, 4, 5], [6, 7, 8], [1, 2, 6]])
    assert crossing_pairs(v, faces).tolist() == [[0, 1]]  # [1, 2, 6] shares vertices: not a crossing
    fan = np.array([[0, 0, 0], [2, 0, 0], [0, 2, 0], [0.6, 0.6, -1], [0.6, 0.6, 1]], float)
    assert crossing_pairs(fan, np.array([[0, 1, 2], [0, 3, 4]])).tolist() == [[0, 1]]  # one shared corner


def test_crossing_pairs_are_those_of_every_edge_tested_against_every_triangle():
    """The pairs of a soup of small triangles over shared corners (many share one) are those
    found by testing every edge of each against the other (away from a shared corner), without
    the bounding boxes or the planes that skip most pairs."""
    rng = np.random.default_rng(5)
    v = rng.uniform(-1, 1, (60, 3))
    f = np.unique(np.sort(rng.integers(0, 60, (400, 3)), axis=1), axis=0)
    f = f[(f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2])]
    f = f[np.linalg.norm(v[f].max(1) - v[f].min(1), axis=1) < 1.2]  # small ones: boxes that overlap some
    expected = []
    for a in range(len(f)):
        for b in range(a + 1, len(f)):
            shared = set(f[a].tolist()) & set(f[b].tolist())
            if len(shared) > 1:
                continue
            edges = [(x, y, f[b]) for x, y in zip(f[a], np.roll(f[a], -1)) if not {x, y} & shared]
            edges += [(x, y, f[a]) for x, y in zip(f[b], np.roll(f[b], -1)) if not {x, y} & shared]
            p = np.array([v[x] for x, _, _ in edges])
            q = np.array([v[y] for _, y, _ in edges])
            tri = np.array([v[t] for _, _, t in edges])
            if len(edges) and _segment_hits_triangle(p, q, tri).any():
                expected.append([a, b])
    found = crossing_pairs(v, f)
    assert len(expected) > 10
    assert sorted(found.tolist()) == expected


def test_the_least_power_spheres_are_found_through_the_lifted_tree():
    """Spheres of very different radii: the least-power order, not the nearest centers."""
    rng = np.random.default_rng(3)
    c, r = rng.uniform(-1, 1, (40, 3)), rng.uniform(0.01, 0.6, 40)
    s = rng.uniform(-1.2, 1.2, (500, 3))
    power = ((s[:, None] - c[None]) ** 2).sum(-1) - r * r
    np.testing.assert_array_equal(least_power(s, c, r, 3), np.argsort(power, axis=1)[:, :3])
    nearest = np.argsort(((s[:, None] - c[None]) ** 2).sum(-1), axis=1)[:, 0]
    assert (least_power(s, c, r, 1)[:, 0] != nearest).mean() > 0.1  # the radii matter


def test_a_triangle_along_a_line_has_no_height():
    a, b, c = np.array([[0.0, 0, 0]]), np.array([[1.0, 0, 0]]), np.array([[2.0, 0.01, 0]])
    assert triangle_altitude(a, b, c)[0] == pytest.approx(0.005, rel=1e-3)  # b to the line a-c


def test_spheres_on_a_tube_axis_make_a_path():
    pts, normals = mesh_samples(capsule_mesh(0.1, 1.6), 2000)
    x = np.linspace(-0.85, 0.85, 30)
    c = np.column_stack([x, np.zeros(30), np.zeros(30)])
    mesh = power_links(c, nearest_distances(c, pts), pts, normals)
    assert len(mesh.faces) == 0 and mesh.keep.all()
    assert sorted(map(tuple, mesh.edges.tolist())) == [(i, i + 1) for i in range(29)]


def test_a_tube_whose_normals_flip_between_two_cells_stays_one_piece():
    """A bare cloud's estimated normals can flip along a thin leg. Where they flip between two
    spheres' cells, every sample pair across is cut (the two face each other, as across a thin
    gap), so no link joins those spheres; by distance the tube is still one part, so its two
    pieces are joined: one path."""
    pts, normals = mesh_samples(capsule_mesh(0.1, 1.6), 2000)
    normals = np.where(pts[:, :1] > 0, -normals, normals)  # flipped on one half: the cells meet at x = 0
    x = np.linspace(-0.8, 0.8, 16)
    c = np.column_stack([x, np.zeros(16), np.zeros(16)])
    mesh = power_links(c, nearest_distances(c, pts), pts, normals)
    kept = SkeletalMesh(c[mesh.keep], np.ones(mesh.keep.sum()), mesh.edges, mesh.faces)
    assert pieces(kept) == 1 and len(mesh.faces) == 0
    assert sorted(map(tuple, mesh.edges.tolist())) == [(i, i + 1) for i in range(15)]


def test_spheres_closer_than_the_samples_slightly_off_a_tube_axis_make_a_tree():
    """95 spheres 0.004 apart along the axis of a tube of radius 0.12 (its samples are 0.026
    apart), 0.0025 off the axis (as the medial refinement leaves a network's crowded centers):
    their power cells are tilted slices thinner than the samples and meet in rings, 21 small
    loops along the tube unless the loops inside one sphere are dropped. The links are a tree:
    connected, no loop."""
    pts, normals = mesh_samples(capsule_mesh(0.12, 1.6), 2000)
    rng = np.random.default_rng(0)
    c = np.column_stack([-0.8 + 0.004 * np.arange(95), rng.normal(0, 0.0025, (95, 2))])
    mesh = power_links(c, nearest_distances(c, pts), pts, normals)
    assert len(mesh.faces) == 0 and mesh.keep.sum() >= 85
    kept = SkeletalMesh(c[mesh.keep], np.ones(mesh.keep.sum()), mesh.edges, mesh.faces)
    assert pieces(kept) == 1 and len(mesh.edges) == mesh.keep.sum() - 1


def test_a_ring_of_spheres_in_a_torus_keeps_its_loop():
    """300 spheres around a torus's core circle (radius 0.6, tube 0.2), 0.013 apart and 0.004
    off it, each link far shorter than the radii: the small loops among close spheres go, the
    loop around the hole stays (it leaves every sphere), and nothing else is left."""
    pts, normals = mesh_samples(trimesh.creation.torus(major_radius=0.6, minor_radius=0.2), 3000)
    u = np.linspace(0, 2 * np.pi, 300, endpoint=False)
    c = np.column_stack([0.6 * np.cos(u), 0.6 * np.sin(u), np.zeros(300)])
    c += np.random.default_rng(0).normal(0, 0.004, c.shape)
    mesh = power_links(c, nearest_distances(c, pts), pts, normals)
    kept = SkeletalMesh(c[mesh.keep], np.ones(mesh.keep.sum()), mesh.edges, mesh.faces)
    assert len(mesh.faces) == 0 and pieces(kept) == 1
    assert len(mesh.edges) == mesh.keep.sum()  # one loop


@pytest.fixture(scope="module")
def capsule_skeleton():
    return skeletonize(capsule_mesh(0.12, 1.6))


def test_a_capsule_is_one_curve(capsule_skeleton):
    s = capsule_skeleton
    assert pieces(s) == 1
    assert curve_share(s) >= 0.9
    assert len(s.edges) <= 1.1 * (len(s.centers) - 1)  # a path, give or take a few small loops


def test_radii_are_the_maximal_inscribed_balls(capsule_skeleton):
    s = capsule_skeleton
    pts, _ = mesh_samples(capsule_mesh(0.12, 1.6), 20000, seed=3)
    ratio = s.radii / nearest_distances(s.centers, pts)
    assert 0.9 <= np.median(ratio) <= 1.1
    assert (ratio > 1 + 0.02 * 1.84 / 0.12).mean() <= 0.02  # none pokes out by 2 % of the diagonal


def test_a_plate_is_a_sheet_without_crossings():
    s = skeletonize(plate_mesh())
    assert pieces(s) == 1 and len(s.faces) > 20
    assert np.abs(s.centers[:, 2]).max() < 0.02 + 1e-6
    assert len(crossing_pairs(s.centers, s.faces)) == 0


def _covered(points_xy: np.ndarray, corners_xy: np.ndarray) -> np.ndarray:
    """``(P,)`` bool: points ``(P, 2)`` inside at least one of the triangles ``(F, 3, 2)``."""
    a, b, c = (corners_xy[None, :, k] for k in range(3))
    p = points_xy[:, None]

    def side(u, v):
        return (v[..., 0] - u[..., 0]) * (p[..., 1] - u[..., 1]) - (v[..., 1] - u[..., 1]) * (p[..., 0] - u[..., 0])

    s1, s2, s3 = side(a, b), side(b, c), side(c, a)
    return (((s1 >= 0) & (s2 >= 0) & (s3 >= 0)) | ((s1 <= 0) & (s2 <= 0) & (s3 <= 0))).any(1)


@pytest.mark.parametrize("bare", [False, True])
def test_a_plate_s_sheet_covers_its_inner_part_without_holes(bare):
    """The medial sheet of a plate thinner than the sample spacing is the plate's mid-plane: the
    triangles, seen from above, cover all of it away from the rim (a triple junction that falls
    between the samples is found on their tangent discs, a sliver between two close spheres is
    filled, and the winding number's dips between the sparse samples of a thin part do not
    drop triangles); the sheet is one piece and no triangle lies folded onto another. A bare
    cloud's estimated normals leave a few holes (90 % covered)."""
    plate = plate_mesh()
    if bare:
        s = skeletonize(np.asarray(trimesh.sample.sample_surface(plate, 2000, seed=0)[0]))
    else:
        s = skeletonize(plate)
    grid = np.stack(np.meshgrid(np.linspace(-0.8, 0.8, 33), np.linspace(-0.4, 0.4, 17)), -1).reshape(-1, 2)
    covered = _covered(grid, s.centers[s.faces][:, :, :2])
    # without the disc junctions, fills and the inside test's slack: 40 % (mesh), 5 % (bare)
    assert covered.mean() >= (0.85 if bare else 0.97), f"{covered.mean():.1%} of the plate's inner part covered"
    assert pieces(s) == 1
    assert len(folded_pairs(s.centers, s.faces)) == 0
    assert np.abs(s.centers[:, 2]).max() < 0.02 + 1e-6


def test_a_u_shape_is_one_piece_and_never_links_across_its_gap():
    s = skeletonize(u_shape())
    assert pieces(s) == 1
    links = np.vstack([s.edges, s.faces[:, [0, 1]], s.faces[:, [1, 2]], s.faces[:, [0, 2]]])
    mid = s.centers[links].mean(1)
    assert not ((np.abs(mid[:, 0]) < 0.4) & (mid[:, 2] > 0.4)).any()  # nothing in the gap between the arms


def test_two_parts_give_two_connected_skeletons_with_their_share_of_spheres():
    a, b = capsule_mesh(0.12, 1.6), capsule_mesh(0.12, 1.6)
    b.apply_translation([0, 1.0, 0])
    s = skeletonize(trimesh.util.concatenate([a, b]))
    assert pieces(s) == 2
    side = s.centers[:, 1] > 0.5
    assert 0.35 <= side.mean() <= 0.65


@pytest.mark.parametrize(
    "vertices,faces",
    [
        ([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], [[0, 1, 2], [0, 2, 3]]),  # a plane
        ([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]]),  # one triangle
    ],
)
def test_a_flat_mesh_is_a_sheet_not_loose_vertices(vertices, faces):
    s = skeletonize(trimesh.Trimesh(vertices, faces))
    assert pieces(s) == 1 and len(s.faces) > 20
    assert np.abs(s.centers[:, 2]).max() < 1e-6


def test_component_labels_follow_long_chains():
    from point2skeleton_addon.core.surface.samples import component_labels

    chain = np.column_stack([np.arange(99, 0, -1), np.arange(98, -1, -1)])  # 0-1-...-99, listed backwards
    labels = component_labels(103, np.vstack([chain, [[101, 102]]]))
    assert (labels[:100] == 0).all() and labels[100] != labels[101] == labels[102] and labels.max() == 2


def test_a_speck_joins_its_nearest_part():
    """Two clusters of 500 samples and a speck of 5 beside the second: two parts, the speck in
    the second's (a tail's tip cut off at a sparse spot is not a skeleton of its own)."""
    rng = np.random.default_rng(0)
    a = rng.normal(size=(500, 3)) * 0.05
    b = rng.normal(size=(500, 3)) * 0.05 + [1, 0, 0]
    speck = rng.normal(size=(5, 3)) * 0.005 + [1.4, 0, 0]
    s = np.vstack([a, b, speck])
    pairs, _ = sample_graph(s)
    label = part_labels(s, pairs)
    assert len(np.unique(label)) == 2
    assert len(np.unique(label[:500])) == 1 and len(np.unique(label[500:])) == 1
    assert label[0] != label[500]


def test_chordless_loops_are_the_triangles_and_quads_and_a_hexagon_without_its_chord():
    from point2skeleton_addon.core.skeleton.cleanup import chordless_loops
    from point2skeleton_addon.core.skeleton.meshing import chordless_quads, triangles

    rng = np.random.default_rng(0)
    for _ in range(10):
        a = np.triu(rng.random((12, 12)) < 0.25, 1)
        a |= a.T
        assert sorted(map(tuple, np.sort(chordless_loops(a, 3), axis=1).tolist())) == sorted(
            map(tuple, triangles(a).tolist())
        )
        assert sorted(map(tuple, np.sort(chordless_loops(a, 4), axis=1).tolist())) == sorted(
            map(tuple, np.sort(chordless_quads(a), axis=1).tolist())
        )
    ring = np.zeros((6, 6), dtype=bool)
    ring[np.arange(6), (np.arange(6) + 1) % 6] = True
    ring |= ring.T
    assert chordless_loops(ring, 6).tolist() == [[0, 1, 2, 3, 4, 5]] and len(chordless_loops(ring, 5)) == 0
    ring[0, 3] = ring[3, 0] = True  # a chord: two quads, no hexagon
    assert len(chordless_loops(ring, 6)) == 0
    assert sorted(chordless_loops(ring, 4).tolist()) == [[0, 1, 2, 3], [0, 3, 4, 5]]
