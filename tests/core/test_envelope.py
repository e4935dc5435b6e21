from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import trimesh
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from point2skeleton_addon.core import skeletonize
from point2skeleton_addon.core.envelope import envelope, envelope_distance
from point2skeleton_addon.core.envelope.cover import covered_primitives, merged_pairs
from point2skeleton_addon.core.envelope.primitives import (
    EDGE_FRACTION,
    MAX_SCALE,
    polytope_depth,
    polytope_scale,
    primitive_spheres,
    safe_radii,
)
from point2skeleton_addon.core.errors import InputError
from point2skeleton_addon.core.skeleton.skeletal_mesh import SkeletalMesh
from tests.support import characters


def _closed(mesh):
    return mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0


def _diag(mesh):
    return float(np.linalg.norm(mesh.bounds[1] - mesh.bounds[0]))


def _chord_depth(radius, level):
    """How far inside a sphere of ``radius`` the faces of its level-``level`` icosphere can lie:
    r (1 - cos(edge angle)). Each polytope holds the ball of radius r cos(edge angle), so the
    watertight union lies between the true envelope and the true envelope eroded by this."""
    edge = trimesh.creation.icosphere(subdivisions=level).edges_unique_length.max()
    return radius * (1 - np.cos(edge))


def _poke(radius, level):
    """How far outside a sphere of ``radius`` its scaled level-``level`` polytope's vertices lie."""
    return radius * (polytope_scale(level) - 1)


@pytest.mark.parametrize(("r", "d"), [(0.3, 1.0), (0.1, 2.0)])
def test_two_spheres_give_the_capsule(r, d):
    mesh = envelope(SkeletalMesh([[0, 0, 0], [d, 0, 0]], [r, r], [[0, 1]]), resolution=4, edge_fraction=0)
    assert _closed(mesh)
    volume = 4 / 3 * np.pi * r**3 + np.pi * r * r * d
    area = 4 * np.pi * r * r + 2 * np.pi * r * d
    assert abs(mesh.volume / volume - 1) < 0.02
    assert abs(mesh.area / area - 1) < 0.02


def test_unequal_spheres_give_the_tangent_cone():
    skel = SkeletalMesh([[0, 0, 0], [1, 0, 0]], [0.4, 0.1], [[0, 1]])
    prims = envelope(skel, resolution=4, watertight=False)
    assert np.abs(envelope_distance(skel, prims.vertices)).max() < 1e-6  # the Gauss map: exactly on it
    mesh = envelope(skel, resolution=4, edge_fraction=0)
    assert _closed(mesh)
    d = envelope_distance(skel, mesh.vertices)
    # on the spheres' polytopes, scaled to hold their balls' volume: a hair outside, never deep inside
    assert d.max() < _poke(0.4, 4) + 1e-9 and d.min() > -_chord_depth(0.4, 4)
    on_poly = np.isclose(d, _poke(0.4, 4), atol=1e-9) | np.isclose(d, _poke(0.1, 4), atol=1e-9)
    assert on_poly.mean() > 0.9  # most vertices are the polytopes' own, on a scaled sphere
    # A point on the tangent line between the spheres' tops is on the surface.
    s = (0.4 - 0.1) / 1.0
    top0 = np.array([0.4 * s, 0.4 * np.sqrt(1 - s * s), 0])
    assert abs(envelope_distance(skel, top0[None])[0]) < 1e-6


def test_three_equal_spheres_give_a_flat_plate_of_thickness_2r():
    r = 0.05
    skel = SkeletalMesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [r, r, r], faces=[[0, 1, 2]])
    mesh = envelope(skel, resolution=3, edge_fraction=0)
    assert _closed(mesh)
    # its spheres' polytopes scaled to their balls' volume
    assert np.isclose(mesh.bounds[1, 2] - mesh.bounds[0, 2], 2 * r * polytope_scale(3), rtol=1e-6)
    # Probe the plate: at the triangle's centroid it spans exactly z in [-r, r].
    probe = np.array([[1 / 3, 1 / 3, z] for z in (-r, 0.0, r, 1.5 * r)])
    np.testing.assert_allclose(envelope_distance(skel, probe), [0, -r, 0, 0.5 * r], atol=1e-6)
    # Volume: the plate (area 1/2 times 2r), half-cylinder rims along the perimeter and the
    # corner caps, which together make one sphere: V = A·2r + (π r²/2)·P + 4/3 π r³.
    perimeter = 2 + np.sqrt(2)
    expected = 0.5 * 2 * r + np.pi * r * r / 2 * perimeter + 4 / 3 * np.pi * r**3
    assert abs(mesh.volume / expected - 1) < 0.02


def _mixed():
    t = np.linspace(0, 3, 30)
    chain = np.column_stack([np.cos(t), np.sin(t), 0.2 * t])
    g = np.stack(np.meshgrid(np.linspace(0, 1, 5), np.linspace(0, 1, 5)), -1).reshape(-1, 2)
    sheet = np.column_stack([g + 2, np.zeros(25)])
    idx = np.arange(25).reshape(5, 5) + 30
    faces = [[idx[i, j], idx[i, j + 1], idx[i + 1, j + 1]] for i in range(4) for j in range(4)]
    faces += [[idx[i, j], idx[i + 1, j + 1], idx[i + 1, j]] for i in range(4) for j in range(4)]
    radii = np.concatenate([np.linspace(0.05, 0.15, 30), np.full(25, 0.06)])
    edges = np.column_stack([np.arange(29), np.arange(1, 30)])
    return SkeletalMesh(np.vstack([chain, sheet, [[4, 4, 4]]]), np.append(radii, 0.2), edges, faces)


def test_watertight_vertices_lie_on_the_true_envelope():
    skel = _mixed()
    mesh = envelope(skel, watertight=True)
    assert _closed(mesh)
    err = np.abs(envelope_distance(skel, mesh.vertices))
    assert err.max() < 0.01 * _diag(mesh)
    assert len(mesh.split(only_watertight=False)) == 3  # the curve, the sheet and the lone sphere


def test_primitive_vertices_lie_on_their_own_primitive():
    skel = _mixed()
    mesh = envelope(skel, watertight=False, edge_fraction=0)  # one level: the same vertex count per primitive
    prims = primitive_spheres(skel)
    assert mesh.is_watertight and mesh.is_winding_consistent
    per = len(mesh.vertices) // len(prims)
    for p in range(len(prims)):
        one = SkeletalMesh(skel.centers[prims[p]], skel.radii[prims[p]], faces=[[0, 1, 2]])
        assert np.abs(envelope_distance(one, mesh.vertices[p * per : (p + 1) * per])).max() < 1e-5
    assert all(part.is_watertight and part.volume > 0 for part in mesh.split(only_watertight=False))


def test_union_removes_the_inside():
    skel = _mixed()
    union = envelope(skel, watertight=True)
    parts = envelope(skel, watertight=False)
    assert union.volume < parts.volume
    inside = envelope_distance(skel, union.vertices) < -0.01 * _diag(union)
    assert not inside.any()


@pytest.mark.parametrize(
    "skel",
    [
        SkeletalMesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [0, 0, 0], [[0, 1]], [[0, 1, 2]]),
        SkeletalMesh([[0, 0, 0], [1, 0, 0]], [1e-9, 0.2], [[0, 1]]),
        SkeletalMesh([[0, 0, 0], [1, 0, 0], [2, 0, 0]], [0.1, 0.1, 0.1], faces=[[0, 1, 2]]),
        SkeletalMesh([[0, 0, 0], [0, 0, 0], [1, 0, 0]], [0.1, 0.1, 0.1], [[0, 1], [1, 2]]),
        SkeletalMesh([[0, 0, 0], [0.1, 0, 0]], [1.0, 0.2], [[0, 1]]),
        SkeletalMesh([[0, 0, 0], [1, 0, 0], [5, 5, 5]], [0.1, 0.1, 0.3], [[0, 1]]),
        SkeletalMesh([[0, 0, 0]], [0.5]),
    ],
    ids=[
        "zero-radii",
        "tiny-radius",
        "collinear-face",
        "duplicate-centers",
        "sphere-in-sphere",
        "isolated-vertex",
        "single-sphere",
    ],
)
def test_degenerate_skeletons_still_give_a_closed_surface(skel):
    for watertight in (True, False):
        mesh = envelope(skel, watertight=watertight)
        assert _closed(mesh)


def test_empty_skeleton_is_a_clear_error():
    with pytest.raises(ValueError, match="empty"):
        envelope(SkeletalMesh(np.empty((0, 3)), np.empty(0)))


def test_small_spheres_get_coarser_tessellations():
    """Each primitive takes the coarsest icosphere whose edges on its largest sphere are at
    most ``edge_fraction`` of the diagonal; the watertight polytopes are scaled to their balls'
    volume (the icosahedron's by ``MAX_SCALE``)."""
    skel = SkeletalMesh([[0, 0, 0], [1.0, 0, 0], [2.5, 0, 0]], [0.5, 0.02, 0.01], edges=[[0, 1]])
    mesh = envelope(skel, watertight=False)
    fine = envelope(skel, watertight=False, edge_fraction=0)
    assert len(mesh.faces) == 1280 + 20  # capsule r=0.5: level 3; lone sphere r=0.01: level 0
    assert len(fine.faces) == 2 * 1280
    assert len(envelope(skel, watertight=False, resolution=1).faces) == 80 + 20  # never finer than asked
    diag = np.linalg.norm(np.ptp(np.r_[skel.centers + 0.5, skel.centers - 0.5], axis=0))
    assert 0.5 * 0.14 < EDGE_FRACTION * diag < 0.5 * 0.28  # level 3's edges (0.14 r) fit, level 2's do not
    wt = envelope(skel)
    d = envelope_distance(skel, wt.vertices)
    # Watertight, each sphere takes its own level: r 0.5 level 3, r 0.02 and 0.01 level 0, the
    # icosahedra scaled by MAX_SCALE: they poke out by a tenth of their small radius at most.
    assert _closed(wt) and MAX_SCALE == polytope_scale(0) < polytope_scale(1) * 1.1
    assert d.max() < max(_poke(0.5, 3), _poke(0.02, 0)) + 1e-9
    assert d.max() > _poke(0.01, 0) - 1e-9  # the lone sphere's icosahedron is scaled
    wt_volume = 4 / 3 * np.pi * 0.01**3
    lone = wt.split(only_watertight=False)
    assert abs(min(b.volume for b in lone) / wt_volume - 0.605 * MAX_SCALE**3) < 0.01  # icosahedron, scaled
    assert d.min() > -max(_chord_depth(0.5, 3), _chord_depth(0.02, 0))


def _sheet_tube(center, radius=0.3, length=1.0, ring=8, rows=6, r=0.12):
    """A criss-crossing sheet of triangles around a tube's axis, as the network gives for a limb:
    rings of spheres off the axis, every quad split both ways, so faces overlap and share spheres."""
    a = np.linspace(0, 2 * np.pi, ring, endpoint=False)
    x = np.linspace(0, length, rows)
    pts = (
        np.stack(
            [
                np.broadcast_to(x[:, None], (rows, ring)),
                0.3 * radius * np.cos(a)[None].repeat(rows, 0),
                0.3 * radius * np.sin(a)[None].repeat(rows, 0),
            ],
            -1,
        ).reshape(-1, 3)
        + center
    )
    idx = np.arange(rows * ring).reshape(rows, ring)
    i, j = np.meshgrid(np.arange(rows - 1), np.arange(ring), indexing="ij")
    q = [idx[i, j], idx[i, (j + 1) % ring], idx[i + 1, (j + 1) % ring], idx[i + 1, j]]
    faces = np.concatenate(
        [
            np.stack([q[0], q[1], q[2]], -1),
            np.stack([q[0], q[2], q[3]], -1),
            np.stack([q[0], q[1], q[3]], -1),
            np.stack([q[1], q[2], q[3]], -1),
        ]
    ).reshape(-1, 3)
    radii = r * (1 + 0.3 * np.sin(3 * pts[:, 0]))
    return pts, radii, faces


def _parts(k):
    """``k`` separate tubes (criss-crossing sheets) and a curve chain, as one skeletal mesh."""
    centers, radii, faces = [], [], []
    for p in range(k - 1):
        c, r, f = _sheet_tube(np.array([0.0, 1.5 * p, 0.0]))
        faces.append(f + sum(len(x) for x in centers))
        centers.append(c)
        radii.append(r)
    t = np.linspace(0, 2, 12)
    chain = np.column_stack([t, np.full(12, -1.5), 0.2 * np.sin(3 * t)])
    start = sum(len(x) for x in centers)
    edges = np.column_stack([np.arange(11), np.arange(1, 12)]) + start
    return SkeletalMesh(
        np.vstack([*centers, chain]), np.concatenate([*radii, np.full(12, 0.08)]), edges, np.concatenate(faces)
    )


def _min_vertex_gap(v):
    """The smallest distance between two of the vertices ``(V, 3)``, in blocks of rows."""
    sq = (v * v).sum(1)
    best = np.inf
    for a in range(0, len(v), 1024):
        d2 = sq[a : a + 1024, None] + sq[None] - 2 * v[a : a + 1024] @ v.T
        d2[np.arange(len(d2)), np.arange(a, a + len(d2))] = np.inf
        best = min(best, float(d2.min()))
    return np.sqrt(max(best, 0.0))


@pytest.mark.parametrize("k", [2, 3])
def test_one_body_per_connected_skeleton(k):
    skel = _parts(k)
    mesh = envelope(skel)
    assert _closed(mesh)
    bodies = mesh.split(only_watertight=False)
    assert len(bodies) == k
    assert all(b.volume > 0 for b in bodies)  # no inner shell around a void


@pytest.mark.parametrize("k", [2, 3])
def test_envelope_survives_merging_close_vertices(k, tmp_path):
    """Merging close vertices (trimesh's default load, Blender's Merge by Distance) and a PLY round
    trip keep it closed and in the same number of bodies: no pinched vertex, no zero-length edge."""
    skel = _parts(k)
    mesh = envelope(skel)
    diag = _diag(mesh)
    merged = trimesh.Trimesh(mesh.vertices, mesh.faces, process=True)
    assert merged.is_watertight and len(merged.split(only_watertight=False)) == k
    mesh.export(tmp_path / "e.ply")
    loaded = trimesh.load(tmp_path / "e.ply")
    assert loaded.is_watertight and len(loaded.faces) == len(mesh.faces)
    assert np.abs(envelope_distance(skel, mesh.vertices)).max() < 0.01 * diag


@pytest.mark.parametrize("k", [2, 3])
def test_no_zero_area_faces_and_no_coincident_vertices(k):
    skel = _parts(k)
    mesh = envelope(skel)
    diag = _diag(mesh)
    assert mesh.area_faces.min() > 1e-12 * diag**2
    assert _min_vertex_gap(np.asarray(mesh.vertices)) >= 1e-6 * diag


def _components(skel):
    """The number of connected parts of a skeletal mesh (an isolated sphere is one)."""
    e = skel.all_edges()
    graph = coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(skel.num_vertices,) * 2)
    return connected_components(graph, directed=False)[0]


@pytest.fixture(scope="module")
def character_skeletons():
    """The engine's skeletons of two procedural characters, and of both side by side (two parts)."""
    cow, bird = characters.make("cow", 15_000), characters.make("bird", 15_000)
    bird.apply_translation([3.0, 0, 0])
    return {"cow": skeletonize(cow), "bird": skeletonize(bird), "cow+bird": skeletonize(cow + bird)}


@pytest.mark.parametrize("name", ["cow", "bird", "cow+bird"])
def test_character_envelopes_survive_merging_close_vertices(character_skeletons, name, tmp_path):
    """On real skeletons (the engine's, of a quadruped, a bird and both as one input): no
    zero-area face, no two vertices within 1e-6 of the diagonal, one body per connected skeleton,
    and merging close vertices or a PLY round trip keeps it closed in as many bodies."""
    skel = character_skeletons[name]
    mesh = envelope(skel)
    diag = _diag(mesh)
    assert _closed(mesh)
    assert mesh.area_faces.min() > 1e-12 * diag**2
    assert _min_vertex_gap(np.asarray(mesh.vertices)) >= 1e-6 * diag
    bodies = len(mesh.split(only_watertight=False))
    assert bodies == _components(skel)
    if name == "cow+bird":
        assert bodies >= 2
    merged = trimesh.Trimesh(mesh.vertices, mesh.faces, process=True)
    assert merged.is_watertight and len(merged.split(only_watertight=False)) == bodies
    mesh.export(tmp_path / "e.ply")
    loaded = trimesh.load(tmp_path / "e.ply")
    assert loaded.is_watertight and len(loaded.faces) == len(mesh.faces)
    # Its vertices lie on the spheres of the envelope's own radii (fitted to the surface).
    assert skel.envelope_radii is not None
    d = envelope_distance(replace(skel, radii=skel.envelope_radii), mesh.vertices)
    assert d.max() < (MAX_SCALE - 1) * skel.envelope_radii.max() + 1e-6 * diag and d.min() > -0.01 * diag


def test_a_closed_sheet_gives_one_body_without_the_inner_shell():
    """The four faces of a tetrahedron enclose an empty pocket; the envelope is one solid body."""
    corners = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], dtype=float)
    skel = SkeletalMesh(corners, np.full(4, 0.1), faces=[[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]])
    mesh = envelope(skel, edge_fraction=0)
    assert _closed(mesh)
    assert len(mesh.split(only_watertight=False)) == 1
    assert np.abs(envelope_distance(skel, mesh.vertices)).max() < 0.01 * _diag(mesh)
    # The pocket is filled: one shell, and it holds more than the tetrahedron (volume 8/3).
    assert mesh.volume > 8 / 3


def test_timings_name_the_stages_and_change_nothing():
    skel = _mixed()
    t: dict[str, float] = {}
    timed_mesh, plain = envelope(skel, timings=t), envelope(skel)
    assert {"hulls", "union", "weld", "hulls cpu", "union cpu", "weld cpu"} <= t.keys()
    assert all(v >= 0 for v in t.values())
    np.testing.assert_array_equal(timed_mesh.faces, plain.faces)
    np.testing.assert_allclose(timed_mesh.vertices, plain.vertices)


def test_a_cone_inside_a_big_sphere_is_left_out_and_the_shape_stays():
    # A big sphere with a small one just inside its surface: the cone between them lies inside the
    # big sphere's other cone, so only one cone reaches the union; the envelope stays within the
    # spheres' tessellation error of the one with every primitive.
    skel = SkeletalMesh(
        np.array([[-1.0, 0, 0], [0, 0, 0], [0.2, 0.1, 0]]), np.array([0.3, 0.5, 0.1]), np.array([[0, 1], [1, 2]])
    )
    prims = primitive_spheres(skel)
    radii, _ = safe_radii(skel)
    depth = radii * polytope_depth(3)
    drop = covered_primitives(skel.centers.astype(np.float64), radii, prims, depth, np.ones(len(prims)))
    np.testing.assert_array_equal(drop, [False, True])
    fast, full = envelope(skel), envelope(skel, drop_covered=False)
    assert _closed(fast)
    assert abs(fast.volume - full.volume) < 1e-3 * full.volume
    assert np.abs(envelope_distance(skel, fast.vertices)).max() < 2 * depth.max()


def test_coplanar_slabs_merge_and_a_folded_pair_does_not():
    # Four equal spheres in a plane: the two slabs' hull is their union (a flat plate). Folded
    # by 90 degrees along the shared edge, the hull would fill the fold.
    flat = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]])
    folded = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 0, 1]])
    faces = np.array([[0, 1, 2], [1, 2, 3]])
    for centers, merged in ((flat, 1), (folded, 0)):
        skel = SkeletalMesh(centers, np.full(4, 0.2), faces=faces)
        prims = primitive_spheres(skel)
        radii, _ = safe_radii(skel)
        assert len(merged_pairs(centers, radii, prims, radii * polytope_depth(3))) == merged
    fast, full = (
        envelope(SkeletalMesh(flat, np.full(4, 0.2), faces=faces)),
        envelope(SkeletalMesh(flat, np.full(4, 0.2), faces=faces), drop_covered=False),
    )
    assert _closed(fast)
    assert abs(fast.volume - full.volume) < 1e-2 * full.volume


def _manifold(mesh: trimesh.Trimesh):
    import manifold3d as m3

    return m3.Manifold(
        m3.Mesh(vert_properties=np.asarray(mesh.vertices, np.float32), tri_verts=np.asarray(mesh.faces, np.uint32))
    )


@pytest.mark.parametrize("kind", ["mesh", "cloud"])
def test_part_shapes_envelopes_keep_their_volume_and_stay_inside(kind):
    """The part-labelled unions (table, chair, figure, animal, tree, lamp, mug, plane) as meshes
    and as bare clouds of 4000 points: the watertight envelope of the default skeleton holds at
    least 0.93 of each source's volume, at least 0.85 of it inside the source (0.9 on average), and no more than a
    tenth of the source's volume lies outside it (exact booleans)."""
    from tools import evaluate_parts

    kept, outside, whole = [], [], []
    for name in evaluate_parts.SHAPES:
        mesh = evaluate_parts.labelled_union(name)[0]
        src = _manifold(trimesh.Trimesh(mesh.vertices, mesh.faces))
        if kind == "mesh":
            data = mesh
        else:
            data = np.asarray(trimesh.sample.sample_surface(mesh, evaluate_parts.CLOUD_POINTS, seed=0)[0])
        env = _manifold(envelope(skeletonize(data)))
        whole.append(env.volume() / src.volume())
        kept.append((src ^ env).volume() / src.volume())
        outside.append((env - src).volume() / src.volume())
    assert min(whole) >= 0.93, whole
    assert min(kept) >= 0.85 and np.mean(kept) >= 0.9, kept
    assert max(outside) <= 0.1, outside


def _tube_samples(a: float, b: float, length: float, count: int, seed: int = 0) -> np.ndarray:
    """Area-uniform samples ``(count, 3)`` of the side of an elliptic cylinder along x, half axes
    ``a`` (y) and ``b`` (z), from x = 0 to ``length``."""
    t = np.linspace(0, 2 * np.pi, 4000, endpoint=False)
    ring = np.column_stack([a * np.cos(t), b * np.sin(t)])
    step = np.linalg.norm(np.roll(ring, -1, 0) - ring, axis=1)  # arc length per parameter step
    rng = np.random.default_rng(seed)
    pick = rng.choice(len(t), count, p=step / step.sum())
    return np.column_stack([rng.uniform(0, length, count), ring[pick]])


def test_fitted_radii_of_a_round_tube_stay_and_a_flattened_one_grow_to_its_section():
    """A chain of spheres on a tube's axis: on a round tube (the spheres fill it) the envelope
    radii are the radii; on an elliptic one (half axes 2 and 1, the balls of radius 1 keep half its
    section) they grow to the round section that keeps most of it: between the quantile over the
    directions of the section's distance from the axis and its median (1.22-1.27 here), within a
    few percent; the envelope then keeps more than 0.65 of the tube instead of half, with under a
    tenth of it outside."""
    from point2skeleton_addon.core.envelope.fit import MAX_GROWTH, MIN_GROWTH, QUANTILE, envelope_radii

    x = np.linspace(0, 8, 17)
    chain = np.column_stack([np.arange(16), np.arange(1, 17)])
    round_tube = SkeletalMesh(np.column_stack([x, np.zeros((17, 2))]), np.ones(17), chain)
    inner = slice(3, -3)  # spheres away from the open ends
    fitted = envelope_radii(round_tube, _tube_samples(1.0, 1.0, 8.0, 20000))
    assert np.all(np.abs(fitted[inner] - 1) < 0.02), fitted
    flat = envelope_radii(round_tube, _tube_samples(2.0, 1.0, 8.0, 20000))
    theta = np.linspace(0, 2 * np.pi, 100_000, endpoint=False)
    polar = 1 / np.sqrt((np.cos(theta) / 2) ** 2 + np.sin(theta) ** 2)  # the section's distance from the axis
    low, high = np.quantile(polar, QUANTILE), np.median(polar)
    assert 1.2 < low < high < MAX_GROWTH and MIN_GROWTH <= 1
    assert np.all((flat[inner] > 0.97 * low) & (flat[inner] < 1.03 * high)), (flat, low, high)
    import manifold3d as m3

    # The cylinder from x = 1 to 7 (away from the open ends) against the envelopes there.
    solid = m3.Manifold.cylinder(6.0, 1.0, 1.0, 512).scale((1.0, 2.0, 1.0)).rotate((0.0, 90.0, 0.0))
    solid = solid.translate((1.0, 0.0, 0.0))
    lo, hi = np.array([1.0, -3, -3]), np.array([7.0, 3, 3])
    grown = _within(_manifold(envelope(replace(round_tube, envelope_radii=flat))), lo, hi)
    balls = _within(_manifold(envelope(round_tube)), lo, hi)
    kept, outside = (grown ^ solid).volume() / solid.volume(), (grown - solid).volume() / solid.volume()
    assert kept > 0.65 and outside < 0.1, (kept, outside)
    assert (balls ^ solid).volume() / solid.volume() < 0.52


def test_fitted_radii_of_a_slab_are_the_weighted_quantiles_of_its_points_distances():
    """Three equal spheres spanning a slab, points above and below the inside of its triangle and
    points around one rim. An inside point's nearest place is on a tangent plane and its
    interpolated sphere the one at its projection's barycentric weights: its ratio is its height
    over the radius. A rim point's is on the round cone (here a cylinder) of that edge's two
    spheres, its sphere the one at its projection on the edge: its ratio is its distance from the
    edge over the radius. Each sphere's envelope radius is then the radius times the ``QUANTILE``
    of its points' ratios weighted by their interpolation weights of it over their distances,
    computed here directly."""
    from point2skeleton_addon.core.envelope.fit import MAX_GROWTH, MIN_GROWTH, QUANTILE, envelope_radii

    r = 0.1
    corners = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    slab = SkeletalMesh(corners, np.full(3, r), faces=np.array([[0, 1, 2]]))
    rng = np.random.default_rng(0)
    bary = rng.dirichlet(np.ones(3), 3000)
    bary = bary[(bary > 0.05).all(1)]
    height = r * rng.uniform(0.9, 1.5, len(bary)) * rng.choice([-1.0, 1.0], len(bary))
    inside = np.column_stack([bary @ corners[:, :2], height])
    along = rng.uniform(0.15, 0.85, 600)  # the rim from sphere 0 to sphere 1 (y = z = 0), beyond y < 0
    reach = r * rng.uniform(1.0, 1.4, len(along))
    angle = rng.uniform(-1.2, 1.2, len(along))
    rim = np.column_stack([along, -reach * np.cos(angle), reach * np.sin(angle)])
    fitted = envelope_radii(slab, np.vstack([inside, rim]))
    distance = np.concatenate([np.abs(height), reach])
    weights = np.vstack([bary, np.column_stack([1 - along, along, np.zeros_like(along)])]) / distance[:, None]
    ratio = distance / r
    order = np.argsort(ratio)
    for sphere in range(3):
        weight = weights[order, sphere]
        cum = np.cumsum(weight)
        quantile = ratio[order][np.searchsorted(cum, QUANTILE * cum[-1])]
        assert 1 < quantile < 1.3
        np.testing.assert_allclose(fitted[sphere], r * np.clip(quantile, MIN_GROWTH, MAX_GROWTH), rtol=1e-6)
    # Points that reach into the balls shrink them, down to MIN_GROWTH.
    shrunk = envelope_radii(slab, np.column_stack([inside[:, :2], 0.5 * height]))
    np.testing.assert_allclose(shrunk, MIN_GROWTH * r, rtol=1e-6)


def test_envelope_radii_are_used_only_when_fitted(tmp_path):
    """``fitted=False`` (or a skeletal mesh without envelope radii) gives the balls' envelope and
    distance; the skeleton's files keep the balls' radii only (the .npz its four keys), and a
    wrong count of envelope radii is refused."""
    skel = SkeletalMesh(np.array([[0.0, 0, 0], [1, 0, 0]]), np.full(2, 0.2), np.array([[0, 1]]))
    grown = replace(skel, envelope_radii=np.full(2, 0.3))
    assert envelope(grown).volume > 1.5 * envelope(skel).volume
    np.testing.assert_allclose(envelope(grown, fitted=False).vertices, envelope(skel).vertices)
    q = np.array([[0.5, 0.25, 0.0]])
    np.testing.assert_allclose(envelope_distance(grown, q), [-0.05], atol=1e-6)
    np.testing.assert_allclose(envelope_distance(grown, q, fitted=False), [0.05], atol=1e-6)
    with np.load(grown.save(tmp_path / "s.npz")) as d:
        assert sorted(d.files) == ["centers", "edges", "faces", "radii"]
    assert SkeletalMesh.load(tmp_path / "s.npz").envelope_radii is None
    with pytest.raises(InputError):
        SkeletalMesh(np.zeros((1, 3)), np.full(1, 0.2), envelope_radii=np.full(2, 0.3))


DANCER = Path(__file__).resolve().parents[3] / "shared" / "data" / "characters" / "crane" / "mesh_0000.obj"


def _within(manifold, lo, hi):
    """The part of a manifold3d solid inside the box from ``lo`` to ``hi`` ``(3,)``."""
    import manifold3d as m3

    return manifold ^ m3.Manifold.cube(tuple((hi - lo).tolist())).translate(tuple(lo.tolist()))


@pytest.mark.parametrize("kind", ["mesh", "cloud"])
def test_the_dancer_keeps_its_volume_and_its_hands(kind):
    """The captured dancer (watertight; its thighs and torso are not round, so the balls' round
    cones kept 0.80-0.84 of it), as a mesh and as a bare cloud of 20000 points: the watertight
    envelope holds at least 0.93 of the source's volume with at most a tenth of it outside
    (exact booleans), and each hand (the outer 12 % of the arm span) keeps at least 0.7 of its
    volume (the balls kept 0.5-0.6) with at most a tenth of it outside: hands, not cones."""
    if not DANCER.is_file():
        pytest.skip(f"needs the character {DANCER}")
    mesh = trimesh.load_mesh(DANCER, process=False)
    source = trimesh.Trimesh(mesh.vertices, mesh.faces)
    assert source.is_watertight
    data = mesh if kind == "mesh" else np.asarray(trimesh.sample.sample_surface(mesh, 20000, seed=0)[0])
    skel = skeletonize(data)
    src, env = _manifold(source), _manifold(envelope(skel))
    assert _closed(envelope(skel))
    volume, outside = env.volume() / src.volume(), (env - src).volume() / src.volume()
    assert volume >= 0.93 and outside <= 0.1, (volume, outside)
    balls = _manifold(envelope(skel, fitted=False)).volume() / src.volume()
    assert balls < volume - 0.05, (balls, volume)
    lo, hi = source.bounds
    span = int(np.argmax(np.delete(hi - lo, 1))) * 2  # the arms' axis (y is up): x or z
    for end in (0, 1):
        a, b = lo - 0.1, hi + 0.1
        if end == 0:
            b[span] = lo[span] + 0.12 * (hi - lo)[span]
        else:
            a[span] = hi[span] - 0.12 * (hi - lo)[span]
        hand = _within(src, a, b).volume()
        kept, out = _within(env, a, b).volume() / hand, _within(env - src, a, b).volume() / hand
        assert kept >= 0.7 and out <= 0.1, (end, kept, out)
