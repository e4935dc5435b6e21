"""The bundled model end to end, asserting on geometry."""

import warnings

import numpy as np
import pytest
import trimesh

from point2skeleton_addon.core import InputError, SkeletalMesh, SkeletonizeOptions, WeightsError, skeletonize
from tests.support.shapes import FINGERS_X, box_points, capsule_mesh, capsule_points, hand_mesh, torus_arc_points


def _axis_distance(points, a, b):
    d = np.asarray(b, float) - a
    t = np.clip(((points - a) @ d) / (d @ d), 0, 1)
    return np.linalg.norm(points - (a + t[:, None] * d), axis=1)


@pytest.fixture(scope="module")
def capsule_skeleton():
    """The capsule as a mesh: surface samples with face normals, so the spheres are refined."""
    return skeletonize(capsule_mesh())


def test_capsule_spheres_lie_on_the_axis_with_the_capsule_radius(capsule_skeleton):
    s = capsule_skeleton
    assert isinstance(s, SkeletalMesh)
    # the network's 100 spheres and a few more where they leave the surface uncovered, less the spurs
    # beside the axis (curves.prune_spurs): one curve
    assert s.centers.dtype == np.float64 and 20 <= len(s.centers) <= 125 and s.radii.shape == (len(s.centers),)
    assert len(s.edges) == len(s.centers) - 1 and not len(s.faces)
    dist = _axis_distance(s.centers, [-0.8, 0, 0], [0.8, 0, 0])
    assert np.median(dist) < 0.04 and dist.max() < 0.25 / 2  # on the axis (r = 0.25)
    assert np.median(np.abs(s.radii - 0.25)) < 0.1 * 0.25
    assert np.ptp(s.centers[:, 0]) > 1.2  # spread along the whole axis


def test_without_refinement_the_network_spheres_are_inscribed(capsule):
    """The network alone (the paper's pipeline): its spheres sit inside, between the axis and
    the surface, each nearly touching the surface; refine=False ignores the normals."""
    s = skeletonize(capsule, options=SkeletonizeOptions(refine=False))
    dist = _axis_distance(s.centers, [-0.8, 0, 0], [0.8, 0, 0])
    assert (dist < 0.25).all()
    assert np.median(np.abs(dist + s.radii - 0.25)) < 0.3 * 0.25
    assert 0.2 * 0.25 < np.median(s.radii) <= 0.25
    normals = capsule / np.linalg.norm(capsule, axis=1, keepdims=True)
    with_normals = skeletonize(capsule, normals, SkeletonizeOptions(refine=False))
    assert np.array_equal(with_normals.centers, s.centers)


def test_mesh_indices_are_valid_and_radii_positive(capsule_skeleton):
    s = capsule_skeleton
    assert (s.radii > 0).all()
    for idx in (s.edges, s.faces):
        assert idx.size == 0 or (idx.min() >= 0 and idx.max() < s.num_vertices)
    assert len(np.unique(np.sort(s.faces, axis=1), axis=0)) == len(s.faces)


def test_centers_stay_inside_the_bounding_box(capsule, capsule_skeleton):
    lo, hi = capsule_mesh().bounds
    for s in (skeletonize(capsule), capsule_skeleton):
        assert ((s.centers >= lo - 1e-5) & (s.centers <= hi + 1e-5)).all()


@pytest.mark.parametrize("as_mesh", [False, True])
def test_thin_plate_produces_faces(as_mesh):
    plate = trimesh.creation.box(extents=[2.0, 1.2, 0.04])
    s = skeletonize(plate if as_mesh else box_points([2.0, 1.2, 0.04]))
    assert len(s.faces) > 10
    assert np.abs(s.centers[:, 2]).max() < 0.02 + 1e-6  # the sheet lies inside the plate, near its mid-plane


def test_sheets_thinner_than_the_spacing_keep_their_centers_between_their_faces():
    """A T of two sheets 0.01 thick, a fifth of the samples' spacing, with its face normals: a
    ball at one face is not stopped by the other (it is nearer than the margin), so the depth
    comes from the opposite face's samples (``OrientedCloud.opposite_offset``). Without it
    73-75 % of the centers lay between the faces."""
    top = trimesh.creation.box(extents=[2.0, 1.0, 0.01]).apply_translation([0, 0, 0.3])
    web = trimesh.creation.box(extents=[2.0, 0.01, 0.8]).apply_translation([0, 0, -0.1])
    tee = trimesh.boolean.union([top, web], engine="manifold")
    pts, face = trimesh.sample.sample_surface(tee, 2000, seed=0)
    s = skeletonize(pts, normals=tee.face_normals[face])
    c = s.centers
    between = (np.abs(c - [0, 0, 0.3]) < [1, 0.5, 0.005]).all(1) | (np.abs(c - [0, 0, -0.1]) < [1, 0.005, 0.4]).all(1)
    assert between.mean() >= 0.95 and len(s.faces) > 10


@pytest.mark.parametrize("with_normals", [False, True])
def test_thin_tube_produces_edges(with_normals):
    pts, normals = torus_arc_points(normals=True)
    s = skeletonize(pts, normals=normals if with_normals else None)
    assert len(s.edges) > 10
    ring = np.hypot(s.centers[:, 0], s.centers[:, 1])
    off_axis = np.hypot(ring - 1.0, s.centers[:, 2])
    assert np.quantile(off_axis, 0.9) < 0.05 / 2  # on the tube's centerline (minor radius 0.05)


def test_same_input_and_seed_give_identical_output(capsule):
    options = SkeletonizeOptions(seed=4)
    a, b = skeletonize(capsule, options=options), skeletonize(capsule, options=options)
    for k in ("centers", "radii", "edges", "faces"):
        assert np.array_equal(getattr(a, k), getattr(b, k))


def test_results_follow_the_input_frame_and_units(capsule):
    a = skeletonize(capsule)
    b = skeletonize(capsule * 30.0 + [100, -5, 7])
    np.testing.assert_allclose(b.centers, a.centers * 30.0 + [100, -5, 7], atol=1e-2)
    np.testing.assert_allclose(b.radii, a.radii * 30.0, rtol=1e-3, atol=1e-3)
    assert np.array_equal(a.faces, b.faces) and np.array_equal(a.edges, b.edges)


GEOREFERENCED = np.array([512_000.0, 5_420_000.0, 310.0])  # metres: a scan in UTM coordinates


def test_a_scan_in_georeferenced_coordinates_keeps_its_geometry(capsule, tmp_path):
    """A capsule 1.6 m long placed 5420 km from the origin, as a scan's UTM coordinates put it:
    in float32 the centers would round to 0.5 m, a third of the capsule. The skeleton is the one
    near the origin (within 1.5 cm: the points' last bits round differently, which moves a few
    tie-breaks; 1.4 cm with the numpy network, 1.2 with torch's), and its files and envelope keep it."""
    from point2skeleton_addon.core import envelope

    near, far = skeletonize(capsule), skeletonize(capsule + GEOREFERENCED)
    moved = far.centers - GEOREFERENCED
    assert _axis_distance(moved, [-0.8, 0, 0], [0.8, 0, 0]).max() < 0.25 / 2 and np.ptp(moved[:, 0]) > 1.2
    gap = np.linalg.norm(moved[:, None] - near.centers[None], axis=-1)
    assert max(gap.min(0).max(), gap.min(1).max()) < 0.015  # metres
    for suffix in (".npz", ".ply", ".obj"):
        back = SkeletalMesh.load(far.save(tmp_path / f"far{suffix}"))
        np.testing.assert_allclose(back.centers, far.centers, rtol=0, atol=1e-6)
    env_near, env_far = envelope(near), envelope(far)
    assert env_far.is_watertight and env_far.volume == pytest.approx(env_near.volume, rel=1e-3)
    np.testing.assert_allclose(env_far.bounds - GEOREFERENCED, env_near.bounds, atol=1e-3)


def test_fewer_skeletal_points():
    s = skeletonize(capsule_points(), options=SkeletonizeOptions(skeletal_points=30, refine=False))
    assert s.num_vertices == 30 and (s.radii > 0).all()
    refined = skeletonize(capsule_points(), options=SkeletonizeOptions(skeletal_points=30))
    assert 20 <= refined.num_vertices <= 30 + 30 // 4 and (refined.radii > 0).all()
    with pytest.raises(InputError, match="between 1 and 100"):
        skeletonize(capsule_points(), options=SkeletonizeOptions(skeletal_points=101))


def test_mesh_input_is_surface_sampled_or_uses_vertices():
    box = trimesh.creation.box(extents=[2.0, 0.3, 0.3])
    s = skeletonize(box)
    assert np.ptp(s.centers[:, 0]) > 1.0
    with pytest.raises(InputError, match=r"identical|at least 4"):
        skeletonize(trimesh.Trimesh(np.zeros((3, 3)), [[0, 1, 2]]), options=SkeletonizeOptions(vertices_only=True))


@pytest.mark.parametrize(
    ("points", "message"),
    [
        (np.empty((0, 3)), "no points"),
        (np.eye(3), "at least 4"),
        (np.ones((9, 3)), "identical"),
        (np.full((9, 3), np.inf), "NaN or inf"),
        (np.zeros((9, 4)), "shape"),
    ],
)
def test_bad_input_is_a_value_error(points, message):
    with pytest.raises(ValueError, match=message):
        skeletonize(points)


def test_missing_and_corrupt_weights_name_the_file(tmp_path, capsule):
    with pytest.raises(WeightsError, match=r"nope\.pt"):
        skeletonize(capsule, model_file=tmp_path / "nope.pt")
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"\x00not a model")
    with pytest.raises(WeightsError, match=r"bad\.pt"):
        skeletonize(capsule, model_file=bad)


@pytest.mark.parametrize("count", [5, 16, 42])
def test_a_sparse_cloud_is_skeletonized_not_rejected(count):
    """A few dozen scattered points (a low-poly model's vertices) are upsampled to the network's
    2000 by repeating them: each lone point's copies stay one part with the others, never a part
    of their own that ``prepare_points`` would reject as 'all points are identical'."""
    points = np.random.default_rng(count).normal(size=(count, 3))
    skel = skeletonize(points, options=SkeletonizeOptions(seed=0))
    assert skel.num_vertices >= 1 and np.isfinite(skel.centers).all() and (skel.radii > 0).all()
    lo, hi = points.min(0), points.max(0)
    assert ((skel.centers >= lo - 1e-6) & (skel.centers <= hi + 1e-6)).all()


@pytest.mark.parametrize(("name", "count"), [("human", 400), ("human", 800), ("cow", 400)])
def test_a_sparse_scan_of_a_character_is_one_piece_inside_it(name, count):
    """A few hundred samples of a figure (a sparse scan, a low-poly model's vertices) are padded
    to the network's 2000 with repeats; the refinement takes each position once
    (``PreparedInput.distinct``): counted with the repeats, the spacing would shrink and the
    human's 400 and 800 samples fall into 4 pieces, the cow's 400 into 7. It is one piece."""
    from tests.support import characters
    from tools import metrics

    mesh = characters.make(name, 20_000)
    points = np.asarray(trimesh.sample.sample_surface(mesh, count, seed=0)[0])
    skel = skeletonize(points, options=SkeletonizeOptions(seed=0))
    assert metrics.pieces(skel) == (1, 0)
    assert (metrics.mesh_winding_number(skel.centers, mesh.vertices, mesh.faces) > 0.5).mean() >= 0.9


@pytest.mark.parametrize("seed", [0, 1])
def test_a_bare_cups_wall_about_a_spacing_thick_is_one_sheet(seed):
    """A cup whose wall is 0.1 thick, about a point spacing: the triangles on the wall's
    mid-surface lie up to 0.86 spacings from the nearest sample, where the estimated normals'
    winding number is unreliable (a slack of 0.75 spacings would cut 12 (8) holes in it). Over 8
    samples it has 3-7 holes (a mean of 4.38), 6 (4) for these two."""
    from tools import evaluate_shapes, metrics

    cup, _ = evaluate_shapes.cad_shapes()["cup"]()  # the cup of python -m tools.evaluate_shapes --cad
    points = np.asarray(trimesh.sample.sample_surface(cup, 2000, seed=seed)[0])
    skel = skeletonize(points, options=SkeletonizeOptions(seed=0))
    assert metrics.sheet_holes(skel) <= 6 and len(skel.faces) >= 250
    assert not len(metrics.crossing_triangles(skel.centers, skel.faces))
    assert (metrics.mesh_winding_number(skel.centers, cup.vertices, cup.faces) > 0.5).mean() >= 0.95


def test_a_scan_with_floaters_is_skeletonized_as_without_them(capsule):
    """Three floaters 1.5-3 diagonals from a bare capsule scan: ignored (a warning counts them),
    the skeleton is the clean scan's. Kept (Ignore Strays off), they shrink the capsule to a
    speck of the network's frame and make it look open: its spheres are its surface samples."""
    rng = np.random.default_rng(0)
    d = rng.normal(size=(3, 3))
    floaters = d / np.linalg.norm(d, axis=1, keepdims=True) * rng.uniform(3, 6, (3, 1))
    noisy = np.vstack([capsule, floaters])
    options = SkeletonizeOptions(seed=0)
    with pytest.warns(UserWarning, match="ignored 3 of 4003 points as strays"):
        skel = skeletonize(noisy, options=options)
    clean = skeletonize(capsule, options=options)
    assert np.array_equal(skel.centers, clean.centers) and np.array_equal(skel.edges, clean.edges)
    dist = _axis_distance(skel.centers, [-0.8, 0, 0], [0.8, 0, 0])
    assert dist.max() < 0.25 / 2 and np.ptp(skel.centers[:, 0]) > 1.2
    kept = skeletonize(noisy, options=SkeletonizeOptions(seed=0, ignore_strays=False))
    assert np.median(_axis_distance(kept.centers, [-0.8, 0, 0], [0.8, 0, 0])) > 0.2


def test_unoriented_normals_are_left_out_and_the_cloud_oriented_as_a_bare_one():
    """Normals whose signs were never oriented (half flipped at random, as a plain PCA estimate
    leaves them) are worse than none: a warning says they were left out, and the skeleton is the
    bare cloud's. Oriented normals are used as they are, without a warning."""
    mesh = capsule_mesh()
    points, face = trimesh.sample.sample_surface(mesh, 3000, seed=0)
    normals = mesh.face_normals[face]
    options = SkeletonizeOptions(seed=0)
    bare = skeletonize(points, None, options)
    # seed 0 draws what trimesh drew to pick each sample's face: the signs come in patches, as a
    # failed orientation leaves them; seed 1: each point's own
    for seed in (0, 1):
        signs = np.where(np.random.default_rng(seed).random(len(points)) < 0.5, -1.0, 1.0)[:, None]
        with pytest.warns(UserWarning, match="normals given with the points are not oriented"):
            skel = skeletonize(points, normals * signs, options)
        assert np.array_equal(skel.centers, bare.centers) and np.array_equal(skel.edges, bare.edges)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        oriented = skeletonize(points, normals, options)
        inwards = skeletonize(points, -normals, options)  # consistent, all inwards: turned, not left out
    assert not np.array_equal(oriented.centers, bare.centers)  # the given normals were used
    assert np.array_equal(inwards.centers, oriented.centers)
    dist = _axis_distance(oriented.centers, [-0.8, 0, 0], [0.8, 0, 0])
    assert np.median(dist) < 0.04 and dist.max() < 0.25 / 2


def test_an_open_sheets_oriented_normals_are_kept():
    """A wavy open sheet with its normals all to one side: the bare estimate is in doubt on most of
    its points (both sides are seen), so it does not judge the given signs: no warning."""
    xy = np.random.default_rng(0).uniform(-1, 1, (3000, 2))
    points = np.column_stack([xy, 0.2 * np.sin(3 * xy[:, 0])])
    normals = np.column_stack([-0.6 * np.cos(3 * xy[:, 0]), np.zeros(3000), np.ones(3000)])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        skel = skeletonize(points, normals / np.linalg.norm(normals, axis=1, keepdims=True), SkeletonizeOptions(seed=0))
    assert np.abs(skel.centers[:, 2] - 0.2 * np.sin(3 * skel.centers[:, 0])).max() < 0.01  # on the sheet


def _without_bottom(mesh: trimesh.Trimesh, share: float) -> trimesh.Trimesh:
    """The mesh without its faces in the lowest ``share`` of its height (z): a scan of an
    object that stood on its base, open where it was not seen."""
    lo, hi = mesh.bounds[:, 2]
    return trimesh.Trimesh(mesh.vertices, mesh.faces[mesh.triangles_center[:, 2] > lo + share * (hi - lo)])


@pytest.mark.parametrize(
    "name, share",
    [("ellipsoid", 0.02), ("ellipsoid", 0.05), ("capsule", 0.05)],
)
def test_a_bare_scan_open_at_its_base_keeps_its_inside(name, share):
    """A blob scanned without its base: its inside is seen through the hole along a few of the
    views, so holding every point to every view would put the spheres onto the surface (the
    ellipsoid missing 5 %: median radius 0.32 -> 0.03). The skeleton is as thick as the closed
    one's and its centers are inside the closed shape."""
    from tools import metrics

    if name == "ellipsoid":
        solid = trimesh.creation.icosphere(4)
        solid.apply_scale([1.0, 0.5, 0.35])
    else:
        solid = capsule_mesh(0.3, 1.6)  # lying along x: the base is a strip along its length
    radius = {}
    for tag, mesh in (("closed", solid), ("open", _without_bottom(solid, share))):
        points = np.asarray(trimesh.sample.sample_surface(mesh, 3000, seed=0)[0])
        skel = skeletonize(points, options=SkeletonizeOptions(seed=0))
        radius[tag] = float(np.median(skel.radii))
        assert (metrics.mesh_winding_number(skel.centers, solid.vertices, solid.faces) > 0.5).mean() >= 0.95
    assert radius["open"] >= 0.6 * radius["closed"], radius


def _finger_links(skel: SkeletalMesh) -> tuple[np.ndarray, np.ndarray]:
    """hand_mesh's skeleton: each center's nearest finger ``(N,)``, and the links (curve edges and
    triangle sides) above the palm (z > 0.55) that join two fingers' spheres."""
    c = skel.centers
    finger = np.abs(c[:, [0]] - np.array(FINGERS_X)).argmin(1)
    f = np.asarray(skel.faces, np.int64).reshape(-1, 3)
    links = np.vstack([np.asarray(skel.edges, np.int64).reshape(-1, 2), f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    above = c[:, 2] > 0.55
    a, b = links.T
    return finger, links[above[a] & above[b] & (finger[a] != finger[b])]


def test_more_surface_points_keep_fingers_held_together_apart():
    # a dense bare scan of a mitten whose fingers are 0.04 apart, under the spacing of 2000 points
    points = np.asarray(trimesh.sample.sample_surface(hand_mesh(), 20000, seed=0)[0])
    _, bridges = _finger_links(skeletonize(points))  # the default reads 2000 of them: the fingers are webbed
    assert len(bridges) > 5
    skel = skeletonize(points, options=SkeletonizeOptions(surface_points=8000))
    finger, bridges = _finger_links(skel)
    assert len(bridges) == 0
    c = skel.centers
    off_axis = np.hypot(c[:, 0] - np.array(FINGERS_X)[finger], c[:, 1])
    for i in range(len(FINGERS_X)):  # each finger is a curve of spheres on its own axis
        assert ((finger == i) & (c[:, 2] > 0.6) & (off_axis < 0.03)).sum() >= 3
    assert (skel.radii > 0).all() and len(skel.centers) <= 100 * 2.5


def test_more_surface_points_than_a_cloud_has_use_all_of_them_and_a_mesh_is_sampled_more():
    cloud = skeletonize(capsule_points(1500), options=SkeletonizeOptions(surface_points=8000))
    mesh = skeletonize(capsule_mesh(), options=SkeletonizeOptions(surface_points=8000))
    for s in (cloud, mesh):  # the capsule's axis, radius 0.25, one curve
        assert np.abs(s.centers[:, 1:]).max() < 0.05 and not len(s.faces) and np.ptp(s.centers[:, 0]) > 1.3
        np.testing.assert_allclose(np.median(s.radii), 0.25, atol=0.02)


def test_a_noisy_dense_scan_is_read_at_the_surface_points_its_noise_allows():
    # scattered by 0.5 % of the diagonal, 8000 surface points would be 0.6 spacings of noise: the
    # denoising then lost the surface (199 spheres, 378 triangles on the skin); read at 2000, a curve
    points = capsule_points(20000)
    scatter = 0.005 * np.linalg.norm(np.ptp(points, 0))
    points = points + np.random.default_rng(1).normal(scale=scatter, size=points.shape)
    with pytest.warns(UserWarning, match="read at 2000 surface points instead of 8000"):
        skel = skeletonize(points, options=SkeletonizeOptions(surface_points=8000))
    assert len(skel.faces) <= 10 and np.median(np.abs(skel.centers[:, 1:])) < 0.05
    np.testing.assert_allclose(np.median(skel.radii), 0.25, atol=0.03)
