"""The evaluation yardsticks of tools/metrics.py on shapes whose answer is known."""

import numpy as np
import trimesh

from point2skeleton_addon.core.skeleton.skeletal_mesh import SkeletalMesh
from tools import metrics


def _sphere_points(n=3000, radius=1.0, seed=0):
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return radius * d, d


def test_authors_recon_is_zero_for_spheres_that_reproduce_the_surface():
    points, _ = _sphere_points(radius=0.7)
    exact = SkeletalMesh(centers=[[0, 0, 0]], radii=[0.7])  # one isolated sphere: it must be sampled
    cd, hd = metrics.authors_recon(points, exact)
    assert cd < 1e-6 and hd < 1e-6
    cd2, hd2 = metrics.authors_recon(points, SkeletalMesh(centers=[[0, 0, 0]], radii=[0.6]))
    assert abs(cd2 - 0.2) < 1e-5 and abs(hd2 - 0.1) < 1e-5  # 0.1 each way, summed


def test_authors_recon_counts_an_isolated_sphere_and_samples_the_curve():
    # points on a capsule of radius 0.2 around the segment (0,0,0)-(1,0,0)
    mesh = trimesh.creation.capsule(height=1.0, radius=0.2, count=[32, 32])
    mesh.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
    mesh.apply_translation([0.5, 0, 0])
    points = trimesh.sample.sample_surface(mesh, 4000, seed=0)[0]
    axis = SkeletalMesh(centers=[[0, 0, 0], [1, 0, 0]], radii=[0.2, 0.2], edges=[[0, 1]])
    cd, hd = metrics.authors_recon(points, axis)
    assert cd < 0.03 and hd < 0.06
    # the vertices alone miss the middle: the dense curve samples are what makes it small
    ends = metrics.sphere_recon(points, np.hstack([axis.centers, axis.radii[:, None]]))
    assert ends[1] > 0.2
    stray = SkeletalMesh(centers=[[0, 0, 0], [1, 0, 0], [0.5, 2.0, 0]], radii=[0.2, 0.2, 0.1], edges=[[0, 1]])
    _, hd_stray = metrics.authors_recon(points, stray)
    assert hd_stray > 1.5  # the loose sphere 1.8 away from the surface is seen


def test_sample_skeletal_mesh_lies_on_the_skeleton_with_interpolated_radii():
    skel = SkeletalMesh(
        centers=[[0, 0, 0], [1, 0, 0], [0, 1, 0], [3, 3, 3]], radii=[0.1, 0.3, 0.5, 1.0], faces=[[0, 1, 2]]
    )
    s = metrics.sample_skeletal_mesh(skel, 2000, seed=1)
    assert len(s) == 2004
    body = s[:-4] if np.allclose(s[-4:, :3], 0) else s[4:]
    assert np.allclose(body[:, 2], 0) and (body[:, 0] >= -1e-9).all() and (body[:, :2].sum(1) <= 1 + 1e-9).all()
    assert np.allclose(body[:, 3], 0.1 + 0.2 * body[:, 0] + 0.4 * body[:, 1])
    assert (np.linalg.norm(s[:, :3] - [3, 3, 3], axis=1) < 1e-9).sum() == 1  # the isolated vertex, once


def test_pieces_and_isolated_on_a_toy_graph():
    # a triangle 0-1-2, a curve 3-4-5, and two loose spheres 6, 7
    skel = SkeletalMesh(centers=np.zeros((8, 3)), radii=np.ones(8), edges=[[3, 4], [4, 5]], faces=[[0, 1, 2]])
    assert metrics.pieces(skel) == (4, 2)
    assert abs(metrics.curve_share(skel) - 2 / 5) < 1e-12
    joined = SkeletalMesh(
        centers=np.zeros((8, 3)), radii=np.ones(8), edges=[[3, 4], [4, 5], [2, 3], [5, 6], [6, 7]], faces=[[0, 1, 2]]
    )
    assert metrics.pieces(joined) == (1, 0)
    assert metrics.free_ends(skel) == 2 and metrics.free_ends(joined) == 1  # 3 and 5; then only 7


def test_crossing_triangles_found_and_adjacent_ones_not():
    v = np.array(
        [
            [0, 0, 0],
            [2, 0, 0],
            [0, 2, 0],  # 0-2: in z = 0
            [0.5, 0.5, -1],
            [0.5, 0.5, 1],
            [3, 3, 0],  # 3-5: pierces the first one
        ],
        float,
    )
    assert metrics.crossing_triangles(v, [[0, 1, 2], [3, 4, 5]]).tolist() == [[0, 1]]
    # shared edge 0-1, folded up to 90 degrees: adjacent, not a crossing
    v2 = np.vstack([v[:3], [[1, 0, 1]]])
    assert len(metrics.crossing_triangles(v2, [[0, 1, 2], [0, 1, 3]])) == 0
    # a shared vertex only, and the other triangle leaves through the first one's interior
    v3 = np.vstack([v[:3], [[1.0, 0.5, -1], [1.0, 0.5, 1]]])
    assert len(metrics.crossing_triangles(v3, [[0, 1, 2], [0, 3, 4]])) == 1
    # a shared vertex, the other triangle off to the side: they only touch
    v4 = np.vstack([v[:3], [[-1, -1, 1], [-1, 0, 1]]])
    assert len(metrics.crossing_triangles(v4, [[0, 1, 2], [0, 3, 4]])) == 0
    # far apart, and parallel
    assert len(metrics.crossing_triangles(np.vstack([v[:3], v[:3] + [0, 0, 0.5]]), [[0, 1, 2], [3, 4, 5]])) == 0


def test_coplanar_overlap_is_a_crossing_and_a_shared_edge_strip_is_not():
    v = np.array([[0, 0, 0], [2, 0, 0], [0, 2, 0], [0.5, 0.5, 0], [3, 0.5, 0], [0.5, 3, 0]], float)
    assert len(metrics.crossing_triangles(v, [[0, 1, 2], [3, 4, 5]])) == 1
    strip = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0], [2, 1, 0]], float)
    assert len(metrics.crossing_triangles(strip, [[0, 1, 2], [1, 3, 2], [1, 4, 3]])) == 0


def test_cloud_surface_distance_and_sphere_fit_on_a_sphere():
    points, normals = _sphere_points(4000, radius=1.0)
    q = np.array([[0, 0, 0], [0.5, 0, 0], [0, 0.9, 0], [0, 0, 1.3]])
    d = metrics.cloud_surface_distance(q, points, normals)
    assert np.allclose(d, [1.0, 0.5, 0.1, 0.3], atol=0.01)
    diag = 2 * np.sqrt(3)
    fit = metrics.sphere_fit(q, np.array([1.0, 0.5, 0.2, 0.01]), d, np.array([True, True, True, False]), diag)
    # the third pokes out by 0.1 > 0.02 diag (0.069), the fourth lies outside by 0.3
    assert abs(fit["poke"] - 0.5) < 1e-9 and abs(fit["inside"] - 0.75) < 1e-9
    assert abs(fit["ratio"] - 1.0) < 0.05


def test_mesh_distance_and_winding_on_a_box():
    box = trimesh.creation.box(extents=[2, 1, 1])
    q = np.array([[0, 0, 0], [0.9, 0, 0], [2, 0, 0], [0, 0, 0.75]])
    assert np.allclose(metrics.mesh_surface_distance(q, box.vertices, box.faces), [0.5, 0.1, 1.0, 0.25])
    w = metrics.mesh_winding_number(q, box.vertices, box.faces)
    assert np.allclose(w, [1, 1, 0, 0], atol=1e-6)


def test_orientation_agreement():
    ref = np.array([[0, 0, 1], [1, 0, 0], [0, 1, 0], [0, 0, 0]], float)
    est = np.array([[0, 0.2, 1], [-1, 0, 0], [0, 1, 0], [1, 0, 0]], float)
    assert abs(metrics.orientation_agreement(est, ref) - 2 / 3) < 1e-12
    assert metrics.orientation_agreement(-ref[:3], ref[:3]) == 0.0


# ----------------------------------------------------------------------------- medial references

from tools import medial_reference  # noqa: E402


def test_cd_mat_of_a_capsules_exact_axis_skeleton_is_about_zero():
    axis = medial_reference.segment([0, 0, -0.68], [0, 0, 0.68], 5000)
    skel = SkeletalMesh(
        centers=axis[np.linspace(0, 4999, 10).astype(int)],
        radii=np.full(10, 0.12),
        edges=[[i, i + 1] for i in range(9)],
    )
    sampled = metrics.sample_skeletal_mesh(skel, 5000)[:, :3]
    cd, hd = metrics.chamfer_sum_hausdorff(sampled, axis)
    assert cd < 1e-3 and hd < 0.005
    bent = SkeletalMesh(
        centers=skel.centers + [[0.1 * (i % 2), 0, 0] for i in range(10)], radii=skel.radii, edges=skel.edges
    )
    assert metrics.chamfer_sum_hausdorff(metrics.sample_skeletal_mesh(bent, 5000)[:, :3], axis)[1] > 0.09


def test_box_medial_surface_is_where_two_faces_are_nearest():
    ext = np.array([1.0, 0.6, 0.4])
    x = medial_reference.box_medial_surface(ext, 6000, seed=2)
    h = ext / 2
    d = np.sort(np.concatenate([h - x, h + x], 1), 1)
    assert len(x) == 6000 and (np.abs(x) <= h + 1e-12).all()
    assert np.allclose(d[:, 0], d[:, 1], atol=1e-9)
    # the mid-rectangle z = 0 (|x| <= 0.3, |y| <= 0.1) and the 45-degree pieces are both there
    mid = np.abs(x[:, 2]) < 1e-9
    assert 0.05 < mid.mean() < 0.9 and (np.abs(x[mid, 0]) <= 0.3 + 1e-9).all()
    # a thin plate's medial surface is mostly its mid-rectangle (the rest: 45-degree strips 0.042 wide at the rim)
    plate = medial_reference.box_medial_surface([1.6, 1.0, 0.06], 4000)
    assert 0.7 < (np.abs(plate[:, 2]) < 1e-9).mean() < 0.85


def test_voronoi_poles_of_a_capsule_and_a_torus_lie_on_their_axes():
    capsule = trimesh.creation.capsule(height=1.0, radius=0.15, count=[32, 32])
    poles = medial_reference.voronoi_poles(capsule, samples=6000)
    axis = medial_reference.segment([0, 0, -0.5], [0, 0, 0.5])
    cd, hd = metrics.chamfer_sum_hausdorff(poles, axis)
    assert len(poles) > 100 and cd < 0.01 and hd < 0.03
    torus = trimesh.creation.torus(major_radius=0.5, minor_radius=0.1, major_sections=64, minor_sections=24)
    poles = medial_reference.voronoi_poles(torus, samples=6000)
    ring = np.hypot(poles[:, 0], poles[:, 1])
    assert np.percentile(np.abs(ring - 0.5), 95) < 0.02 and np.percentile(np.abs(poles[:, 2]), 95) < 0.02


def test_hoppe_baseline_orients_a_sphere_and_a_flipped_estimate_scores_zero():
    from tools import evaluate_orientation

    points, normals = _sphere_points(2000)
    est = evaluate_orientation.hoppe_normals(points)
    assert metrics.orientation_agreement(est, normals) > 0.99
    assert metrics.orientation_agreement(-est, normals) < 0.01


def test_score_of_an_ideal_capsule_skeleton_and_the_u_tube_reference():
    from tools import evaluate_shapes

    mesh, reference = evaluate_shapes.analytic_shapes()["capsule"]()
    ref = reference(5000)
    points = trimesh.sample.sample_surface(mesh, 2000, seed=0)[0]
    ends = ref[[0, -1]]
    centers = ends[0] + np.linspace(0, 1, 12)[:, None] * (ends[1] - ends[0])
    ideal = SkeletalMesh(centers=centers, radii=np.full(12, 0.12), edges=[[i, i + 1] for i in range(11)])
    s = evaluate_shapes.score(ideal, mesh, points, ref, seed=0)
    assert (s["pieces"], s["isolated"], s["crossing"], s["faces"]) == (1, 0, 0, 0) and s["curve_share"] == 1.0
    assert abs(s["ratio"] - 1) < 0.01 and s["poke"] == 0 and s["inside"] == 1
    assert s["cd_mat"] < 1e-3 and s["hd_mat"] < 0.01 and s["authors_cd"] < 0.02
    # the U: a closed tube whose reference curve lies 0.1 inside its surface everywhere
    u, u_ref = evaluate_shapes.analytic_shapes()["U"]()
    assert u.is_watertight and u.volume > 0
    d = metrics.mesh_surface_distance(u_ref(200), u.vertices, u.faces)
    assert np.allclose(d, 0.1, atol=0.003)


def test_trivial_baseline_spheres_touch_the_cloud_and_spread_over_it():
    from tools import baselines

    points, _ = _sphere_points(2000)
    order = baselines.farthest_points(points, 100)
    assert order[0] == 0 and len(set(order.tolist())) == 100
    chosen = points[order]
    gaps = np.linalg.norm(chosen[:, None] - chosen[None], axis=-1) + np.eye(100) * 9
    assert gaps.min() > 0.15  # 100 farthest points on a unit sphere are ~0.35 apart
    skel = baselines.trivial_skeleton(points)
    assert skel.num_vertices == 100 and len(skel.edges) == len(skel.faces) == 0
    nearest = np.linalg.norm(skel.centers[:, None] - points[None], axis=-1).min(1)
    assert np.allclose(skel.radii, nearest, atol=1e-6)
    assert (np.linalg.norm(skel.centers, axis=1) < 1).all()  # the mean of a cap lies inside the sphere


def test_centers_inside_holds_in_a_plate_thinner_than_the_spacing():
    """evaluate.centers_inside: the mid-plane of a plate 0.01 thick, sampled 0.05 apart on both
    faces, is inside, where the winding number of the sparse sample alone calls it outside; points
    0.0125 and 0.02 above the plate are outside; so are a sphere's center and a point outside it."""
    from tools import evaluate

    g = np.stack(np.meshgrid(np.arange(-0.5, 0.5, 0.05), np.arange(-0.5, 0.5, 0.05)), -1).reshape(-1, 2)
    top = np.column_stack([g, np.full(len(g), 0.005)])
    bottom = np.column_stack([g + 0.025, np.full(len(g), -0.005)])
    pts = np.vstack([top, bottom])
    nrm = np.vstack([np.tile([0, 0, 1.0], (len(g), 1)), np.tile([0, 0, -1.0], (len(g), 1))])
    q = np.array([[0.01, 0.02, 0.0], [0.03, 0.01, 0.0], [0.01, 0.02, 0.0175], [0.03, 0.01, 0.025]])
    assert evaluate.centers_inside(q, pts, nrm).tolist() == [True, True, False, False]
    assert not evaluate.winding_inside(q[:2], pts, nrm).any()  # the dipole sum is blind below the spacing
    sphere = trimesh.creation.icosphere(3)
    got = evaluate.centers_inside(np.array([[0.0, 0, 0], [0, 0, 1.2]]), sphere.vertices, sphere.vertex_normals)
    assert got.tolist() == [True, False]


def test_part_thickness_is_the_opposite_walls_depth_in_spacings():
    """evaluate.part_thickness: a center in a plate 0.01 thick, sampled 0.05 apart on both faces,
    lies in a part a fifth of the spacing thick (the 8th-nearest distance, 0.05); a unit sphere's
    center has no opposite wall among its nearest samples' neighbours (inf)."""
    from tools import evaluate

    g = np.stack(np.meshgrid(np.arange(-0.5, 0.5, 0.05), np.arange(-0.5, 0.5, 0.05)), -1).reshape(-1, 2)
    top = np.column_stack([g, np.full(len(g), 0.005)])
    bottom = np.column_stack([g + 0.025, np.full(len(g), -0.005)])
    pts = np.vstack([top, bottom])
    nrm = np.vstack([np.tile([0, 0, 1.0], (len(g), 1)), np.tile([0, 0, -1.0], (len(g), 1))])
    spacing = np.median(np.sort(np.linalg.norm(pts[:, None] - pts[None], axis=-1), 1)[:, 8])
    got = evaluate.part_thickness(np.array([[0.01, 0.02, 0.0], [0.2, -0.1, 0.001]]), pts, nrm)
    np.testing.assert_allclose(got, 0.01 / spacing, rtol=1e-6)
    sphere = trimesh.creation.icosphere(3)
    assert np.isinf(evaluate.part_thickness(np.zeros((1, 3)), sphere.vertices, sphere.vertex_normals)).all()


def test_zero_thickness_sheets_are_found_and_their_centers_not_scored():
    """evaluate.zero_thickness / decidable: a one-layer sheet scanned from both sides (each
    sample's normal up or down at random) is a zero-thickness sheet; a plate 0.01 thick sampled
    on both faces (a fifth of the spacing) and a sphere are not; a center beside the sheet is
    not decidable, one in the plate is."""
    from tools import evaluate

    rng = np.random.default_rng(0)
    g = np.stack(np.meshgrid(np.arange(-0.5, 0.5, 0.05), np.arange(-0.5, 0.5, 0.05)), -1).reshape(-1, 2)
    sheet = np.column_stack([g, np.zeros(len(g))])
    flips = np.where(rng.random(len(g)) < 0.5, -1.0, 1.0)
    sheet_n = np.column_stack([np.zeros((len(g), 2)), flips])
    top = np.column_stack([g, np.full(len(g), 0.005)])
    bottom = np.column_stack([g + 0.025, np.full(len(g), -0.005)])
    plate = np.vstack([top, bottom]) + [0, 0, 2.0]  # far from the sheet
    plate_n = np.vstack([np.tile([0, 0, 1.0], (len(g), 1)), np.tile([0, 0, -1.0], (len(g), 1))])
    pts, nrm = np.vstack([sheet, plate]), np.vstack([sheet_n, plate_n])
    zero = evaluate.zero_thickness(pts, nrm)
    inner = (np.abs(pts[:, :2]) < 0.4).all(1)  # away from the rims
    assert zero[: len(g)][inner[: len(g)]].mean() > 0.95 and not zero[len(g) :].any()
    sphere = trimesh.creation.icosphere(3)
    assert not evaluate.zero_thickness(sphere.vertices, sphere.vertex_normals).any()
    q = np.array([[0.01, 0.02, 0.002], [0.01, 0.02, 2.0]])
    assert evaluate.decidable(q, pts, nrm).tolist() == [False, True]


def test_holes_loops_and_folds_of_a_triangulated_square_ring():
    """A 4 x 4 grid of vertices triangulated: no hole; without the middle square's two triangles:
    one sheet hole, one open loop of 17 (a loop per triangle); a ring of curve edges: an open loop, no sheet hole; a
    triangle laid back onto its neighbour: a fold."""
    x, y = np.meshgrid(np.arange(4.0), np.arange(4.0))
    v = np.column_stack([x.ravel(), y.ravel(), np.zeros(16)])
    quads = [(i + 4 * j, i + 1 + 4 * j, i + 5 + 4 * j, i + 4 + 4 * j) for j in range(3) for i in range(3)]
    full = np.array([t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))])
    grid = SkeletalMesh(centers=v, radii=np.full(16, 0.1), faces=full)
    assert metrics.sheet_holes(grid) == 0 and metrics.loops(grid) == (0, 18) and metrics.folded_pairs(v, full) == 0
    holed = SkeletalMesh(centers=v, radii=np.full(16, 0.1), faces=np.delete(full, [8, 9], axis=0))
    assert metrics.sheet_holes(holed) == 1 and metrics.loops(holed) == (1, 17)
    assert metrics.unfilled_share(holed) == 1 / 17
    ring = SkeletalMesh(centers=v[:4], radii=np.full(4, 0.1), edges=[[0, 1], [1, 2], [2, 3], [3, 0]])
    assert metrics.sheet_holes(ring) == 0 and metrics.open_loops(ring) == 1
    folded = np.array([[0, 1, 5], [0, 1, 4]])  # (0, 1, 4) lies over (0, 1, 5), on the same side of 0-1
    assert metrics.folded_pairs(v, folded) == 1 and metrics.folded_pairs(v, full[:2]) == 0


def test_front_offset_measures_how_far_out_in_spacings():
    """evaluate.front_offset: on a unit sphere of 642 vertices, points 0.15 and 0.03 out of the
    surface are that far in front of their nearest vertex, in spacings; the center is far behind."""
    from tools import evaluate

    sphere = trimesh.creation.icosphere(3)
    spacing = np.median(np.sort(np.linalg.norm(sphere.vertices[:, None] - sphere.vertices[None], axis=-1), 1)[:, 8])
    q = np.array([[0, 0, 1.15], [0, 0, 1.03], [0, 0, 0]])
    got = evaluate.front_offset(q, sphere.vertices, sphere.vertex_normals)
    np.testing.assert_allclose(got[:2], [0.15 / spacing, 0.03 / spacing], rtol=0.05)
    assert got[2] < -2
