"""A curve of the skeleton continued across a hole it stops at (Fill Missing): two stumps of a
thin part joined across the gap, on a procedural pole and on a ShapeNet validation lamp, and
left apart inside a thick part or where they do not point at each other."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import trimesh
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree  # pyright: ignore[reportAttributeAccessIssue]

from point2skeleton_addon.core import SkeletonizeOptions, fill_missing, skeletonize
from point2skeleton_addon.core.completion.complete import PartialInputWarning
from point2skeleton_addon.core.completion.spans import curve_ends, span_gaps
from point2skeleton_addon.core.envelope.distance import envelope_distance
from point2skeleton_addon.core.geometry.neighbours import Neighbours
from point2skeleton_addon.core.skeleton.medial import RefineOptions
from point2skeleton_addon.core.surface.cloud import OrientedCloud
from point2skeleton_addon.core.surface.orient import orient_normals
from tools import shapenet
from tools.evaluate_completion import ball_holes, evaluate


def bare_cloud(points: np.ndarray) -> OrientedCloud:
    near = Neighbours.of(points)
    return OrientedCloud.from_arrays(points, orient_normals(points, near).normals, near, estimated=True)


@pytest.fixture(scope="module")
def validation():
    if not shapenet.DEFAULT_DATA.is_file():
        pytest.skip(f"needs the ShapeNet data file {shapenet.DEFAULT_DATA}")
    return shapenet.load(shapenet.DEFAULT_DATA, "val")


def _pole(radius: float, gap: float, n: int = 3000) -> np.ndarray:
    """``(n', 3)`` surface samples of a capped cylinder of ``radius`` along x from -1 to 1, the
    samples within ``gap`` of its middle (x = 0) removed: the whole section of the part."""
    m = trimesh.creation.capsule(height=2 - 2 * radius, radius=radius, count=[24, 24])
    m.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
    p = np.asarray(trimesh.sample.sample_surface(m, n, seed=3)[0])
    return p[np.abs(p[:, 0]) > gap]


def _stumps(radius: float, gap: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A skeleton of two curves along the x axis, from each end of the pole to ``gap`` beyond
    its middle: centers ``(N, 3)``, radii ``(N,)`` and the chains' edges ``(N - 2, 2)``."""
    x = np.concatenate([np.linspace(-0.9, -gap - radius, 12), np.linspace(gap + radius, 0.9, 12)])
    c = np.stack([x, np.zeros_like(x), np.zeros_like(x)], axis=1)
    chain = np.stack([np.arange(11), np.arange(1, 12)], axis=1)
    return c, np.full(len(c), radius), np.vstack([chain, chain + 12])


def test_a_curve_is_continued_across_the_hole_it_stops_at():
    """A thin pole (radius 0.03) with its whole section missing across its middle (0.4 long):
    the two stumps of its curve point at each other across the gap, and ``span_gaps`` joins
    their ends by a chain of spheres along the axis, of their radius, every half radius or
    spacing at most; the triangles and the spheres before are kept, the curve is one."""
    cloud = bare_cloud(_pole(0.03, 0.2))
    c, r, e = _stumps(0.03, 0.2)
    assert len(curve_ends(len(c), e, np.empty((0, 3), np.int64))[0]) == 4
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        c2, r2, e2 = span_gaps(c, r, e, np.empty((0, 3), np.int64), cloud)
    assert [w for w in caught if issubclass(w.category, PartialInputWarning)]
    new = c2[len(c) :]
    assert len(new) >= 8 and np.array_equal(c2[: len(c)], c)
    assert np.abs(new[:, 1:]).max() < 1e-9 and np.abs(new[:, 0]).max() < 0.23  # between the ends
    np.testing.assert_allclose(r2[len(c) :], 0.03)
    links = coo_matrix((np.ones(len(e2)), (e2[:, 0], e2[:, 1])), shape=(len(c2),) * 2)
    assert connected_components(links, directed=False)[0] == 1
    assert len(curve_ends(len(c2), e2, np.empty((0, 3), np.int64))[0]) == 2


def test_a_curve_broken_inside_a_thick_part_is_not_joined():
    """The same two stumps inside a full pole ten times thicker (radius 0.3, nothing removed):
    the segment between their ends runs under the part's surface, about a radius from it, not
    through a gap; nothing is added. And stumps that do not point at each other (one turned
    aside) are not joined across a gap either."""
    c, r, e = _stumps(0.3, 0.2)
    with warnings.catch_warnings():
        warnings.simplefilter("error", PartialInputWarning)
        c2, _, e2 = span_gaps(c, r, e, np.empty((0, 3), np.int64), bare_cloud(_pole(0.3, 0.0)))
    assert len(c2) == len(c) and len(e2) == len(e)
    c, r, e = _stumps(0.03, 0.2)
    c[12:, 1] = 0.8 * (c[12:, 0] - 0.23)  # the second curve leaves its end at 39 degrees to the first
    with warnings.catch_warnings():
        warnings.simplefilter("error", PartialInputWarning)
        c2, _, _ = span_gaps(c, r, e, np.empty((0, 3), np.int64), bare_cloud(_pole(0.03, 0.2)))
    assert len(c2) == len(c)


def test_shapenet_hole_through_a_lamps_pole_is_closed_across_it(validation):
    """Three holes of 20 % in all on the first validation lamp, bare, all on its axis, where no
    mirror image and no bridge closes them: the hole through its pole takes the pole's whole
    section, and the curve goes on across it. The removed points of that hole lie on the
    envelope (their distance to it under 0.3 of that to the kept points; measured 0.06, 1.01
    without the completion), the lamp's ratio falls under 0.9 (measured 0.75, 1.11 without),
    the envelope stays on the full shape (within 0.01 of its diagonal; measured 0.0038), and
    the fill (Fill Missing's output) has points in that hole."""
    i = int(np.flatnonzero(validation.categories == "lamp")[0])
    p = validation.points[i].astype(np.float64)
    keep = ball_holes(p, np.random.default_rng(i))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        on = skeletonize(p[keep], None, SkeletonizeOptions(seed=i), refinement=RefineOptions(complete=True))
    assert any("went on across it" in str(w.message) for w in caught if issubclass(w.category, PartialInputWarning))
    removed = p[~keep]
    diag = float(np.linalg.norm(np.ptp(p, axis=0)))
    pairs = cKDTree(removed).query_pairs(0.03 * diag, output_type="ndarray")
    links = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(len(removed),) * 2)
    count, hole = connected_components(links, directed=False)
    assert count == 3
    height = np.array([removed[hole == k, 1].mean() for k in range(3)])
    pole = removed[hole == np.argsort(height)[1]]  # the middle hole, through the pole
    to_kept = cKDTree(p[keep]).query(pole)[0].mean()
    assert np.abs(envelope_distance(on, pole)).mean() < 0.3 * to_kept
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = evaluate(p, "holes", i, 4000)
    assert r["ratio"] < 0.9 and r["env_full"] < 0.01
    fill = fill_missing(p[keep], on)
    assert (cKDTree(pole).query(fill.points)[0] < 0.03).sum() > 10
