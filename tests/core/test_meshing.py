import numpy as np

from point2skeleton_addon.core.skeleton.meshing import (
    MeshingOptions,
    NetworkLinks,
    build_mesh,
    chordless_quads,
    distance_to_mesh,
    reestimate_radii,
    triangles,
)


def _adj(n, edges):
    a = np.zeros((n, n), dtype=bool)
    e = np.asarray(edges)
    a[e[:, 0], e[:, 1]] = a[e[:, 1], e[:, 0]] = True
    return a


def _grid(rows, cols):
    idx = np.arange(rows * cols).reshape(rows, cols)
    edges = [(idx[r, c], idx[r, c + 1]) for r in range(rows) for c in range(cols - 1)]
    edges += [(idx[r, c], idx[r + 1, c]) for r in range(rows - 1) for c in range(cols)]
    centers = np.array([[c, r, 0.0] for r in range(rows) for c in range(cols)])
    return _adj(rows * cols, edges), centers


def test_triangles_of_k4_and_a_path():
    k4 = _adj(5, [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3), (3, 4)])
    assert sorted(map(tuple, triangles(k4))) == [(0, 1, 2), (0, 1, 3), (0, 2, 3), (1, 2, 3)]
    assert len(triangles(_adj(4, [(0, 1), (1, 2), (2, 3)]))) == 0


def test_chordless_quads_listed_once_and_chorded_ones_skipped():
    a, _ = _grid(3, 3)
    quads = chordless_quads(a)
    assert len(quads) == 4
    for q in quads:
        assert all(a[q[i], q[(i + 1) % 4]] for i in range(4))
        assert not a[q[0], q[2]] and not a[q[1], q[3]]
    a[0, 4] = a[4, 0] = True  # a chord in the first square
    assert len(chordless_quads(a)) == 3


def test_hole_filling_by_point_support():
    a, centers = _grid(3, 3)
    radii = np.full(9, 0.2)
    rng = np.random.default_rng(0)
    sheet = rng.uniform([0, 0, -0.1], [2, 2, 0.1], size=(400, 3))
    mesh = build_mesh(a, np.zeros((9, 9)), centers, radii, sheet)
    assert len(mesh.faces) == 8 and len(mesh.edges) == 0
    # The same grid with input points over one square only: one quad is filled.
    corner = rng.uniform([0, 0, -0.1], [1, 1, 0.1], size=(100, 3))
    mesh = build_mesh(a, np.zeros((9, 9)), centers, radii, corner)
    assert len(mesh.faces) == 2
    assert len(mesh.edges) == 12 - 4  # the grid's 12 links minus the filled square's sides


def test_hole_filling_by_gae_link_uses_the_predicted_diagonal():
    a, centers = _grid(2, 2)  # one square 0-1-3-2
    prob = np.zeros((4, 4))
    prob[1, 2] = prob[2, 1] = 0.9
    mesh = build_mesh(a, prob, centers, np.full(4, 0.1), np.empty((0, 3)))
    assert len(mesh.faces) == 2
    assert all(1 in f and 2 in f for f in mesh.faces)


def test_holes_stay_open_without_evidence():
    a, centers = _grid(2, 2)
    mesh = build_mesh(a, np.zeros((4, 4)), centers, np.full(4, 0.1), np.empty((0, 3)))
    assert len(mesh.faces) == 0 and len(mesh.edges) == 4


def test_boundary_refinement_closes_a_triangle_the_gae_predicts():
    # Faces 0-1-2 and 2-3-4 meet at node 2; the GAE links boundary nodes 1 and 3, closing 1-2-3.
    centers = np.array([[0, 0, 0], [1, 0, 0], [0.5, 1, 0], [1.5, 1, 0], [1, 2, 0]], float)
    a = _adj(5, [(0, 1), (1, 2), (0, 2), (2, 3), (3, 4), (2, 4)])
    prob = np.zeros((5, 5))
    prob[1, 3] = prob[3, 1] = 0.9
    mesh = build_mesh(a, prob, centers, np.full(5, 0.1), np.empty((0, 3)), MeshingOptions(min_support=10**9))
    assert sorted(map(tuple, mesh.faces)) == [(0, 1, 2), (1, 2, 3), (2, 3, 4)]
    assert len(mesh.edges) == 0


def test_distance_to_mesh_and_radius_reestimation():
    centers = np.array([[0, 0, 0], [2, 0, 0], [0, 2, 0]], float)
    q = np.array([[0.5, 0.5, 0.3], [1, -1, 0], [5, 0, 0]])
    np.testing.assert_allclose(
        distance_to_mesh(q, centers, np.empty((0, 2), int), np.array([[0, 1, 2]])), [0.3, 1.0, 3.0], atol=1e-9
    )
    np.testing.assert_allclose(
        distance_to_mesh(q, centers, np.array([[0, 1]]), np.empty((0, 3), int)),
        [np.hypot(0.5, 0.3), 1.0, 3.0],
        atol=1e-9,
    )
    w = np.array([[1.0, 0, 0], [0, 0.5, 0], [0, 0.5, 1.0]])  # (K'=3, N=3), columns sum to 1
    r = reestimate_radii(w, q, centers, np.empty((0, 2), int), np.array([[0, 1, 2]]))
    np.testing.assert_allclose(r, [0.3, 2.0, 3.0], atol=1e-9)


def test_network_radii_hold_no_input_point():
    """Spheres crowded in the middle of a tube of radius 0.25, each the mean of context points
    along the whole tube: Wᵀ D averages the far ends' distances (about 0.5), but each radius is
    bounded by the nearest input point, so it is the tube's inscribed ball at its center."""
    rng = np.random.default_rng(0)
    angle, x = rng.uniform(0, 2 * np.pi, 4000), rng.uniform(-1, 1, 4000)
    points = np.c_[x, 0.25 * np.cos(angle), 0.25 * np.sin(angle)]
    context = points[:256]
    centers = np.c_[np.linspace(-0.2, 0.2, 9), np.full(9, 0.05), np.zeros(9)]
    links = NetworkLinks(
        existing=np.zeros((9, 9), bool),
        link_prob=np.zeros((9, 9)),
        points=points,
        combination=np.full((256, 9), 1 / 256),
        context_xyz=context,
    )
    paper = reestimate_radii(links.combination, context, centers, np.empty((0, 2), int), np.empty((0, 3), int))
    assert (paper > 0.35).all()  # the bound below is not idle
    r = links.radii(centers, np.empty((0, 2), int), np.empty((0, 3), int))
    nearest = np.linalg.norm(points[None] - centers[:, None], axis=-1).min(1)
    assert (r <= nearest + 1e-12).all()
    np.testing.assert_allclose(r, 0.2, atol=0.01)  # 0.25 - 0.05 off the axis
