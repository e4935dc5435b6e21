"""The skeletal mesh's unfilled loops (``core.skeleton.loops``) and the stage that makes them the
shape's tunnels (``core.skeleton.topology``): the GF(2) rank, the first Betti number of known
complexes, and the loops of real characters, a mug, a doubled tube and legs side by side."""

from __future__ import annotations

from pathlib import Path

import manifold3d as m3
import numpy as np
import pytest
import trimesh

from point2skeleton_addon.core.engine import skeletonize
from point2skeleton_addon.core.skeleton.loops import (
    Closing,
    betti1,
    betti_counts,
    count_pieces,
    gf2_kernel,
    gf2_rank,
    pack_bits,
    rank_without,
    side_rows,
    spanning_tree,
    unfilled_loops,
)
from point2skeleton_addon.core.skeleton.topology import match_genus
from point2skeleton_addon.core.surface.cloud import OrientedCloud
from tests.support.shapes import capsule_mesh, mesh_samples
from tools import evaluate_parts, metrics

CHARACTERS = Path(__file__).resolve().parents[3] / "shared" / "data" / "characters"
REAL = ("alligator.obj", "beast.obj", "crane/mesh_0000.obj", "wolf/wolf-1.obj")


def test_the_spanning_forest_is_scipys_with_equal_weights_and_its_walk_is_rooted_at_each_first_sphere():
    """Graphs with many equal weights: the links kept are those of scipy's minimum spanning
    tree, each sphere's parent is one link up towards its piece's first sphere, and the pieces
    are scipy's connected components."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import connected_components, minimum_spanning_tree

    rng = np.random.default_rng(2)
    for trial in range(200):
        n = int(rng.integers(3, 60))
        pairs = np.sort(rng.integers(0, n, (3 * n, 2)), axis=1)
        links = np.unique(pairs[pairs[:, 0] != pairs[:, 1]], axis=0)
        weight = rng.integers(1, 4, len(links)).astype(float) if trial % 2 else np.ones(len(links))
        graph = csr_matrix((weight, (links[:, 0], links[:, 1])), shape=(n, n))
        tree = minimum_spanning_tree(graph).tocoo()
        in_tree, parent, depth = spanning_tree(n, links, weight)
        assert sorted(map(tuple, links[in_tree].tolist())) == sorted(zip(tree.row.tolist(), tree.col.tolist()))
        pieces, label = connected_components(graph, directed=False)
        roots = np.flatnonzero(parent < 0)
        assert count_pieces(n, links) == pieces == len(roots)
        assert (roots == np.unique(label, return_index=True)[1]).all()  # each piece's first sphere
        child = np.flatnonzero(parent >= 0)
        up = np.sort(np.column_stack([child, parent[child]]), axis=1)
        assert sorted(map(tuple, up.tolist())) == sorted(map(tuple, links[in_tree].tolist()))
        assert (depth[child] == depth[parent[child]] + 1).all() and (depth[roots] == 0).all()


def test_side_rows_are_the_packed_rows():
    """A triangle's row from its sides' columns (-1: none) is the integer of ``pack_bits``'
    words, a column given twice cancelling."""
    cols = np.array([[0, 3, 70], [5, -1, 5], [-1, -1, -1], [64, 63, 1]])
    rows = np.repeat(np.arange(len(cols)), 3)
    ok = cols.ravel() >= 0
    packed = pack_bits(rows[ok], cols.ravel()[ok], (len(cols), 71))
    assert side_rows(cols) == [int.from_bytes(w.astype("<u8").tobytes(), "little") for w in packed]
    assert side_rows(cols)[1] == 0 and side_rows(cols)[2] == 0


def _rank_by_hand(m: np.ndarray) -> int:
    """GF(2) rank of a small 0/1 matrix by row reduction, one row and column at a time."""
    a = m.astype(bool).copy()
    rank = 0
    for col in range(a.shape[1]):
        rows = np.flatnonzero(a[rank:, col]) + rank
        if not len(rows):
            continue
        a[[rank, rows[0]]] = a[[rows[0], rank]]
        others = np.flatnonzero(a[:, col])
        others = others[others != rank]
        a[others] ^= a[rank]
        rank += 1
        if rank == a.shape[0]:
            break
    return rank


@pytest.mark.parametrize("shape", [(5, 7), (40, 70), (130, 90), (64, 64), (3, 200)])
def test_the_packed_gf2_rank_is_the_rank_by_hand(shape):
    rng = np.random.default_rng(shape[0] * 1000 + shape[1])
    for density in (0.05, 0.3, 0.5):
        m = rng.random(shape) < density
        if shape[0] > 2:  # dependent rows: sums of others
            m[-1] = m[0] ^ m[1]
        r, c = np.nonzero(m)
        assert gf2_rank(pack_bits(r, c, shape)) == _rank_by_hand(m)


def test_a_pair_given_twice_cancels():
    packed = pack_bits(np.array([0, 0, 1]), np.array([3, 3, 70]), (2, 71))
    assert packed.shape == (2, 2)
    assert not packed[0].any() and gf2_rank(packed) == 1


@pytest.mark.parametrize("shape", [(12, 9), (60, 40), (90, 130)])
def test_the_rank_without_some_rows_follows_from_the_dependencies(shape):
    """``gf2_kernel``'s dependencies each sum their rows to zero, ``R - rank`` of them, and the
    rank of the rows left after removing a subset (``rank_without``) is the rank by hand of
    those rows, on matrices with repeated rows and sums of rows (the closed sheets of a mesh)."""
    rng = np.random.default_rng(shape[0] + shape[1])
    m = rng.random(shape) < 0.1
    m[-3:] = [m[0] ^ m[1], m[2], m[3] ^ m[4] ^ m[5]]  # dependent rows
    r, c = np.nonzero(m)
    packed = pack_bits(r, c, shape)
    rank, kernel = gf2_kernel(packed, shape[1])
    assert rank == _rank_by_hand(m) and len(kernel) == shape[0] - rank >= 3
    for dep in kernel:
        rows = [i for i in range(shape[0]) if dep >> i & 1]
        assert rows and not np.logical_xor.reduce(m[rows], axis=0).any()
    for _ in range(40):
        gone = np.flatnonzero(rng.random(shape[0]) < rng.choice([0.05, 0.2, 0.5]))
        left = np.setdiff1d(np.arange(shape[0]), gone)
        assert rank_without(rank, kernel, gone) == _rank_by_hand(m[left])


def test_a_mesh_with_triangles_added_has_the_betti_number_counted_anew():
    """``Closing``: the first Betti number of the bare mug's skeleton (its handle) and of it
    with random triangles over its spheres added (loops closed, pieces joined, closed sheets
    made) is ``betti_counts``' of the whole mesh each time."""
    mesh = evaluate_parts.labelled_union("mug")[0]
    s = skeletonize(np.asarray(trimesh.sample.sample_surface(mesh, evaluate_parts.CLOUD_POINTS, seed=0)[0]))
    n, e, f = len(s.centers), s.edges, s.faces
    state = Closing(n, e, f)
    assert state.b1 == betti_counts(n, e, f)[0] >= 1
    rng = np.random.default_rng(3)
    seen = set()
    for k in (1, 1, 2, 3, 5, 8, 20):
        tri = np.array([rng.choice(n, 3, replace=False) for _ in range(k)])
        if k == 2:
            tri[1] = f[0]  # a face already there changes nothing
        want = betti_counts(n, e, np.concatenate([f, tri]))[0]
        assert state.b1_with(tri) == want
        seen.add(want)
    assert len(seen) > 1


def _torus(n: int = 8, m: int = 6) -> tuple[np.ndarray, np.ndarray]:
    """A triangulated torus: ``n * m`` vertices, ``2 n m`` triangles."""
    u, v = np.meshgrid(np.arange(n), np.arange(m), indexing="ij")
    a, b = 2 * np.pi * u / n, 2 * np.pi * v / m
    pts = np.stack([(2 + np.cos(b)) * np.cos(a), (2 + np.cos(b)) * np.sin(a), np.sin(b)], -1).reshape(-1, 3)

    def idx(i, j):
        return (i % n) * m + (j % m)

    i, j = u.ravel(), v.ravel()
    faces = np.concatenate(
        [
            np.column_stack([idx(i, j), idx(i + 1, j), idx(i + 1, j + 1)]),
            np.column_stack([idx(i, j), idx(i + 1, j + 1), idx(i, j + 1)]),
        ]
    )
    return pts, faces


def test_betti_numbers_of_known_complexes():
    octa = trimesh.creation.icosphere(1)
    assert betti1(octa.vertices, np.empty((0, 2)), octa.faces) == 0  # a sphere's surface
    pts, faces = _torus()
    assert betti1(pts, np.empty((0, 2)), faces) == 2  # a torus: two loops no triangles fill
    ring = np.column_stack([np.arange(6), (np.arange(6) + 1) % 6])
    circle = np.column_stack([np.cos(np.arange(6)), np.sin(np.arange(6)), np.zeros(6)])
    assert betti1(circle, ring, np.empty((0, 3))) == 1  # a ring of curves
    fan = np.column_stack([np.zeros(4, int), np.arange(1, 5), np.arange(2, 6)])
    assert betti1(circle, ring, fan) == 0  # the ring spanned by a fan
    annulus = fan[1:]  # one triangle short: the ring's hole opens
    assert betti1(circle, ring, annulus) == 1
    two = np.vstack([circle, circle + 5])
    assert betti1(two, np.vstack([ring, ring + 6]), np.empty((0, 3))) == 2  # one per piece
    assert unfilled_loops(two, np.vstack([ring, ring + 6]), np.empty((0, 3))).pieces == 2


def test_each_unfilled_loop_is_a_closed_walk_of_links():
    pts, faces = _torus(10, 7)
    loops = unfilled_loops(pts, np.empty((0, 2)), faces)
    assert loops.b1 == 2 and loops.independent == len(loops.links) - len(pts) + 1
    linked = {tuple(x) for x in loops.links.tolist()}
    for i in range(loops.b1):
        cyc = loops.cycle(i)
        steps = np.sort(np.column_stack([cyc, np.roll(cyc, -1)]), axis=1)
        assert len(set(cyc.tolist())) == len(cyc) >= 3
        assert all(tuple(s) in linked for s in steps.tolist())
        assert tuple(np.sort(cyc[[0, -1]])) == tuple(loops.links[loops.closing[i]])


def _skeleton_b1(data) -> int:
    s = skeletonize(data)
    loops, _ = metrics.loops(s)
    assert loops == betti1(s.centers, s.edges, s.faces)  # the GF(2) rank agrees with the real one here
    return loops


def test_real_characters_have_at_most_two_unfilled_loops_and_one_on_average():
    found = [CHARACTERS / p for p in REAL if (CHARACTERS / p).exists()]
    if not found:
        pytest.skip(f"the real characters are not here ({CHARACTERS} is absent)")
    b1 = []
    for path in found:
        mesh = trimesh.load_mesh(path, process=False)
        b1.append(_skeleton_b1(mesh))
        b1.append(_skeleton_b1(np.asarray(trimesh.sample.sample_surface(mesh, 20000, seed=0)[0])))
    assert max(b1) <= 2 and np.mean(b1) <= 1.0, b1  # genus 0: before the stage 0-37, mean 19


def _mug_loops(data) -> tuple[int, bool]:
    """The unfilled loops of a mug's skeleton and whether one of them runs through its handle
    (the half ring beyond the body's wall, x > 0.32)."""
    s = skeletonize(data)
    loops = unfilled_loops(s.centers, s.edges, s.faces)
    through = any((s.centers[loops.cycle(i), 0] > 0.32).any() for i in range(loops.b1))
    return loops.b1, through


@pytest.mark.parametrize("bare", [False, True])
def test_a_mug_keeps_its_handle_loop(bare):
    mesh, _ = evaluate_parts.labelled_union("mug")
    data = np.asarray(trimesh.sample.sample_surface(mesh, 4000, seed=0)[0]) if bare else mesh
    b1, through = _mug_loops(data)
    assert through and b1 >= 1  # the handle is a tunnel: its loop stays


def test_a_bare_mug_has_only_its_handle_loop():
    """The mug's bare cloud: the holes of the sheets in its solid body are filled along their
    rims or cut (the one behind a second loop through the handle too), so the handle's loop is
    the only one, as its genus says."""
    mesh, _ = evaluate_parts.labelled_union("mug")
    b1, through = _mug_loops(np.asarray(trimesh.sample.sample_surface(mesh, 4000, seed=0)[0]))
    assert b1 == 1 and through


def test_a_mug_mesh_has_only_its_handle_loop():
    """The mug's mesh: the cone-shaped sheets under its top and bottom are bands along their
    rims whose holes no fan fills (every fan folds onto the band); each band is cut across from
    its hole's rim, so the handle's loop is the only one, as its genus says."""
    b1, through = _mug_loops(evaluate_parts.labelled_union("mug")[0])
    assert b1 == 1 and through


def test_a_doubled_tube_becomes_one_curve():
    """Two chains of spheres side by side along a capsule's axis, joined at both ends (the
    doubled spine of a crowded body): the loop between them lies inside the spheres, so one
    link goes and the rest stay, spheres and triangles unchanged."""
    mesh = capsule_mesh(0.25, 1.6)  # axis x from -0.8 to 0.8
    p, n = mesh_samples(mesh, 3000)
    cloud = OrientedCloud.from_arrays(p, n)
    x = np.linspace(-0.6, 0.6, 9)
    a = np.column_stack([x, np.full(9, 0.04), np.zeros(9)])
    b = np.column_stack([x[1:-1], np.full(7, -0.04), np.zeros(7)])
    c = np.vstack([a, b])
    chain = np.column_stack([np.arange(8), np.arange(1, 9)])
    other = np.column_stack([np.arange(9, 15), np.arange(10, 16)])
    ends = np.array([[0, 9], [8, 15]])
    edges = np.vstack([chain, other, ends])
    r = cloud.radius(c)
    assert betti1(c, edges, np.empty((0, 3))) == 1
    c2, r2, e2, f2 = match_genus(c, r, edges, np.empty((0, 3), np.int64), cloud.inside, cloud.radius, cloud.spacing)
    assert betti1(c2, e2, f2) == 0
    assert len(e2) == len(edges) - 1 and len(f2) == 0
    assert np.array_equal(c2, c) and np.allclose(r2, r)


def test_legs_side_by_side_are_not_linked_to_each_other():
    """Two legs under a body, 5 cm apart (about the spacing of the cloud's samples, which the
    inside test of the links does not resolve): no curve link runs from a sphere well inside one
    leg (more than 3.5 cm from the gap) to one well inside the other below the body."""
    legs = [m3.Manifold.cylinder(1.0, 0.1, 0.1, 32).translate((x, 0, 0)) for x in (-0.125, 0.125)]
    body = m3.Manifold.cube((0.7, 0.3, 0.25), center=True).translate((0, 0, 1.1))
    out = (legs[0] + legs[1] + body).to_mesh()
    mesh = trimesh.Trimesh(np.asarray(out.vert_properties)[:, :3], np.asarray(out.tri_verts))
    for data in (mesh, np.asarray(trimesh.sample.sample_surface(mesh, 4000, seed=0)[0])):
        s = skeletonize(data)
        a, b = s.centers[s.edges[:, 0]], s.centers[s.edges[:, 1]]
        below = (a[:, 2] < 0.85) & (b[:, 2] < 0.85)
        across = below & (a[:, 0] * b[:, 0] < 0) & (np.abs(a[:, 0]) > 0.06) & (np.abs(b[:, 0]) > 0.06)
        assert not across.any(), s.centers[s.edges[across]]


def test_a_fill_folded_onto_a_face_or_an_earlier_fill_is_refused():
    """A face (0, 1, 2) in the plane z = 0 and fills across its side 0-1 whose third corner
    lies at 30 degrees above the face (folded back onto it) or at 150 degrees (continuing the
    sheet with a bend): a sheet's hole (60 degrees) refuses the folded one, a ring of sides
    (10 degrees) takes it, and the flat one is taken by both. Of two fills taken for two holes,
    the later one folded onto the earlier one waits."""
    from point2skeleton_addon.core.skeleton import topology_fill

    a = np.radians(30.0)
    c = np.array(
        [[0, 0, 0], [1, 0, 0], [0.5, 1, 0], [0.5, np.cos(a), np.sin(a)], [0.5, -np.cos(a), np.sin(a)]], np.float64
    )
    r = np.full(len(c), 0.01)
    face = np.array([[0, 1, 2]])
    folded, flat = np.array([[0, 1, 3]]), np.array([[0, 1, 4]])

    def wide(x):
        return np.ones(len(x))

    ok = topology_fill.clear_fills(c, r, face, [folded, flat], np.array([60.0, 60.0]), wide)
    assert ok.tolist() == [False, True]
    ok = topology_fill.clear_fills(c, r, face, [folded, flat], np.array([10.0, 10.0]), wide)
    assert ok.tolist() == [True, True]
    later = topology_fill.folded_on_earlier(c, np.empty((0, 3), np.int64), [face, folded, flat], np.full(3, 60.0))
    assert later.tolist() == [False, True, False]


def _annulus(inner: int = 24, outer: int = 8, r_in: float = 0.3, r_out: float = 0.7):
    """A flat annulus of triangles in the plane z = 0: ``inner`` spheres on a circle of radius
    ``r_in`` (the hole's rim) and ``outer`` on one of ``r_out`` (the sheet's outer rim), each
    outer sphere fanned to ``inner // outer + 1`` inner ones. Returns the centers and faces."""
    a_in = np.linspace(0, 2 * np.pi, inner, endpoint=False)
    a_out = np.linspace(0, 2 * np.pi, outer, endpoint=False) + np.pi / inner
    c = np.vstack(
        [
            np.column_stack([r_in * np.cos(a_in), r_in * np.sin(a_in), np.zeros(inner)]),
            np.column_stack([r_out * np.cos(a_out), r_out * np.sin(a_out), np.zeros(outer)]),
        ]
    )
    step = inner // outer
    j = np.arange(outer)
    t = np.arange(step)
    spokes = np.column_stack(
        [
            np.repeat(inner + j, step),
            (step * j[:, None] + t).ravel() % inner,
            (step * j[:, None] + t + 1).ravel() % inner,
        ]
    )
    rim = np.column_stack([inner + j, inner + (j + 1) % outer, (step * (j + 1)) % inner])
    return c, np.vstack([spokes, rim])


def test_a_hole_is_filled_along_its_own_rim_not_the_sheets_outer_one():
    """The medial sheet of a flat disc with a hole in its middle, the outer rim (8 spheres)
    shorter than the hole's (24): the outer rim's fan would double the sheet, so the hole's own
    rim is filled, every new triangle inside it, and the loop is gone."""
    from point2skeleton_addon.core.skeleton import topology_fill
    from point2skeleton_addon.core.skeleton.topology_discs import ShapeTests

    mesh = trimesh.creation.cylinder(radius=1.0, height=0.3, sections=64)
    p, n = mesh_samples(mesh, 6000)
    cloud = OrientedCloud.from_arrays(p, n)
    c, f = _annulus()
    r = cloud.radius(c)
    e = np.empty((0, 2), np.int64)
    assert betti1(c, e, f) == 1
    f2, changed = topology_fill.fill_rims(ShapeTests(c, r, cloud.inside, cloud.radius, cloud.spacing), e, f)
    new = f2[~np.isin(np.sort(f2, 1) @ [10000, 100, 1], np.sort(f, 1) @ [10000, 100, 1])]
    assert changed and betti1(c, e, f2) == 0
    assert len(new) and np.linalg.norm(c[new].mean(1)[:, :2], axis=1).max() < 0.3
    # the hole's fill does not lie on the sheet: no new triangle folds onto an old one
    from point2skeleton_addon.core.skeleton.cleanup import folded_pairs

    assert len(folded_pairs(c, f2, topology_fill.FILL_FOLD)) == 0


def test_part_shapes_keep_few_loops_beyond_their_genus():
    """The part-labelled unions (table, chair, figure, animal, tree, lamp, mug, plane) as meshes
    and as bare clouds of 4000 samples: the crumpled sheets inside their solid parts (a figure's
    body, an animal's legs) are filled or cut, so the loops beyond the genus (1 for the mug's
    handle) average at most 1 on the meshes and 0.25 on the clouds, at most 2 on a mesh and 1 on
    a cloud."""
    extra: dict[str, list[int]] = {"mesh": [], "cloud": []}
    for name in evaluate_parts.SHAPES:
        mesh = evaluate_parts.labelled_union(name)[0]
        cloud = np.asarray(trimesh.sample.sample_surface(mesh, evaluate_parts.CLOUD_POINTS, seed=0)[0])
        for kind, data in (("mesh", mesh), ("cloud", cloud)):
            s = skeletonize(data)
            extra[kind].append(betti1(s.centers, s.edges, s.faces) - (name == "mug"))
    assert np.mean(extra["mesh"]) <= 1.0 and max(extra["mesh"]) <= 2, extra
    assert np.mean(extra["cloud"]) <= 0.25 and max(extra["cloud"]) <= 1, extra


def _band_tests(c: np.ndarray, hole_inside: bool, bands: bool = True):
    """``ShapeTests`` for the annulus's spheres ``c`` in a shape that holds the whole disc, or
    (``hole_inside`` False) a washer whose hole (within 0.35 of the axis) is outside; ``bands``:
    whether a band may be cut (the normals known)."""
    from point2skeleton_addon.core.skeleton.topology_discs import ShapeTests

    def inside(x):
        return np.ones(len(x), bool) if hole_inside else np.linalg.norm(x[:, :2], axis=1) > 0.35

    def radius(x):
        return np.full(len(x), 0.1) if hole_inside else np.abs(np.linalg.norm(x[:, :2], axis=1) - 0.35) + 0.05

    r = np.where(np.linalg.norm(c[:, :2], axis=1) < 0.5, 0.04, 0.3)  # small along the hole, large outside
    return ShapeTests(c, r, inside, radius, 0.05, bands)


@pytest.mark.parametrize("hole_inside", [True, False])
def test_a_band_whose_hole_no_fill_closes_is_cut_across_unless_its_hole_is_a_tunnel(hole_inside):
    """The annulus of a sheet inside a solid part (its hole inside the shape, no fill tried
    here: ``cut_sides`` is what is left when every fill folds) is cut across by a strip of a few
    triangles from a rim to the other: no loop is left, the sheet stays one piece and keeps
    most of its triangles. The same annulus around a washer's hole (a tunnel) keeps its loop."""
    from point2skeleton_addon.core.skeleton.topology_cuts import cut_sides

    c, f = _annulus()
    e = np.empty((0, 2), np.int64)
    loops = unfilled_loops(c, e, f)
    assert loops.b1 == 1
    f2, changed, after = cut_sides(_band_tests(c, hole_inside), e, f, loops)
    if hole_inside:
        assert changed and after is not None and after.b1 == 0 and after.pieces == 1
        assert betti_counts(len(c), e, f2) == (0, 1)
        assert len(f) - 3 <= len(f2) < len(f)
        assert np.isin(np.sort(f2, 1) @ [10000, 100, 1], np.sort(f, 1) @ [10000, 100, 1]).all()  # only removed
    else:
        assert not changed and np.array_equal(f2, f)


def test_a_band_stays_uncut_where_the_normals_were_estimated():
    """The same annulus inside a solid part, judged with estimated normals (``bands`` False: the
    inside test may take a thick handle's loop for a hole's): its loop stays, no face removed."""
    from point2skeleton_addon.core.skeleton.topology_cuts import cut_sides

    c, f = _annulus()
    e = np.empty((0, 2), np.int64)
    f2, changed, _ = cut_sides(_band_tests(c, True, bands=False), e, f, unfilled_loops(c, e, f))
    assert not changed and np.array_equal(f2, f) and betti1(c, e, f2) == 1
