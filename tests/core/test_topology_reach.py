"""The topology stage's cuts priced by the surface's reach: the prices of ``topology_reach`` on a
chain of spheres, and real shapes whose skeleton reaches the surface as well after the stage as
before it."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree  # pyright: ignore[reportAttributeAccessIssue]

from point2skeleton_addon.core import SkeletonizeOptions, skeletonize
from point2skeleton_addon.core.skeleton import medial
from point2skeleton_addon.core.skeleton.skeletal_mesh import SkeletalMesh
from point2skeleton_addon.core.skeleton.topology_reach import Reach, face_keys, link_keys
from tests.support.shapes import capsule_mesh, mesh_samples
from tools import metrics, shapenet

REACHED = 0.1  # spacings: the worst point-to-sphere error may grow by this much at the most
# validation shapes with rings to break (an earphone and two mugs) and, with their seeds, a mug
# with crowded rings, a chair with a hole's band and an airplane with a pinched tunnel link
SHAPES = ((863, 0), (872, 0), (878, 0), (878, 2), (92, 1), (3, 1))


def _chain(count: int = 9) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Spheres along a capsule's axis (radius 0.25, from x -0.8 to 0.8), linked in a chain,
    with a second chain's link bridging spheres 2 and 6 (a ring) and the capsule's samples."""
    c = np.column_stack([np.linspace(-0.55, 0.55, count), np.zeros(count), np.zeros(count)])
    r = np.full(count, 0.25)
    e = np.column_stack([np.arange(count - 1), np.arange(1, count)])
    e = np.vstack([e, [[2, 6]]])
    points, _ = mesh_samples(capsule_mesh(0.25, 1.6), 2000)
    return c, r, e, points


def test_a_cut_is_priced_by_the_worst_error_it_leaves_where_it_took_the_nearest_sphere():
    """The bridge across the ring lies on the chain's own axis: its interpolated spheres are
    the chain's, so the points they reached fall to the chain's at little loss; the chain's first
    link, which no other covers, leaves the points around its middle to the spheres at its ends,
    a larger error; a link that is no sample's takes nothing."""
    c, r, e, points = _chain()
    e = np.sort(e, axis=1)
    reach = Reach(c, r, e, np.empty((0, 3), np.int64), points)
    alive = reach.alive(e, np.empty((0, 3), np.int64))
    assert alive.all()
    keys = link_keys(e, len(c))
    missing = link_keys(np.array([[0, 8]]), len(c))
    price = reach.cost(alive, np.concatenate([keys, missing])[:, None])
    bridge, chain = price[len(e) - 1], price[0]
    assert price[-1] == 0.0
    assert 0.0 <= bridge < chain
    # the chain's link, its end spheres 0.1375 apart: a point by its middle falls to an end
    assert chain == pytest.approx(np.hypot(0.25, 0.1375 / 2) - 0.25, rel=0.3)
    # removing the link from the mesh leaves that error at the points it reached
    took = reach.found[1][:, 0] == keys[0]
    left = reach.now(reach.alive(e[1:], np.empty((0, 3), np.int64)))
    assert took.any() and left[took].max() == pytest.approx(chain, rel=1e-9)


def test_a_triangle_cut_with_its_neighbour_is_priced_with_both():
    """A cut of two triangles at once takes the points that either reached."""
    c = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]])
    r = np.full(4, 0.05)
    f = np.array([[0, 1, 2], [1, 2, 3]])
    g = np.linspace(0.05, 0.95, 12)
    points = np.column_stack([np.repeat(g, len(g)), np.tile(g, len(g)), np.full(len(g) ** 2, 0.05)])
    e = np.empty((0, 2), np.int64)
    reach = Reach(c, r, e, f, points)
    alive = reach.alive(e, f)
    k = face_keys(f, 4)
    one, both = reach.cost(alive, np.array([[k[0], -2], [k[0], k[1]]]))
    assert 0.0 < one <= both


def _through_the_stage(i: int, seed: int) -> tuple[tuple, tuple, np.ndarray, float]:
    """Validation shape ``i`` skeletonized with its normals and ``seed``: the skeletal mesh
    ``(c, r, e, f)`` that the topology stage (``medial.match_genus``) was given and the one it
    returned, the surface samples it priced its cuts by, and their spacing."""
    data = shapenet.load(shapenet.DEFAULT_DATA, "val")
    seen: list[tuple] = []
    stage = medial.match_genus

    def recorded(c, r, e, f, *args):
        out = stage(c, r, e, f, *args)
        seen.append(((c, r, e, f), out, args[-1], args[2]))
        return out

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(medial, "match_genus", recorded)
        skeletonize(data.points[i], data.normals[i], SkeletonizeOptions(seed=seed))
    return seen[0]


@pytest.mark.skipif(not shapenet.DEFAULT_DATA.exists(), reason="the ShapeNet data are not here")
def test_real_shapes_keep_their_reach_through_the_topology_stage():
    """An earphone, two mugs, a chair and an airplane, with their normals: the rings, pinched
    tunnel links, crumpled sheets and bands that the topology stage cuts are cut where their
    interpolated spheres' surface stays reached, and a round's cuts are priced together, so
    the worst point-to-sphere error (the authors' protocol on 50000 sample spheres) after the
    stage is at most ``REACHED`` spacings above the skeleton's before it (the cuts chosen by
    area and by cover lost up to 0.38 spacings on these)."""
    for i, seed in SHAPES:
        before, after, surface, spacing = _through_the_stage(i, seed)
        worst = []
        for c, r, e, f in (before, after):
            s = metrics.sample_skeletal_mesh(SkeletalMesh(c, r, e, f), 50000, 0)
            d, j = cKDTree(s[:, :3]).query(surface)
            worst.append(float(np.abs(d - s[j, 3]).max()))
        assert worst[1] <= worst[0] + REACHED * spacing, (i, seed, worst, spacing)


# validation mugs, with their seeds, whose thin walls are read as sheets with many holes
WALLS = ((872, 0), (876, 0), (872, 2))
MEAN_REACHED = 0.005  # spacings: the authors' CD may grow by this much at the most


@pytest.mark.skipif(not shapenet.DEFAULT_DATA.exists(), reason="the ShapeNet data are not here")
def test_a_mugs_wall_keeps_its_mean_reach_through_the_topology_stage():
    """Two mugs with their normals, whose sparse walls the power diagram leaves as sheets with
    many holes: cutting a side between two holes merges them (a wider window) and loses the
    surface the side's triangles reached without making the skeleton readable, so those cuts
    are not kept, and the authors' CD (mean point-to-sphere plus sphere-to-point error, on
    50000 sample spheres) after the stage is at most ``MEAN_REACHED`` spacings above the
    skeleton's before it (the cuts kept: +0.006, +0.015 and +0.011 spacings)."""
    for i, seed in WALLS:
        before, after, surface, spacing = _through_the_stage(i, seed)
        cd = [
            metrics.sphere_recon(surface, metrics.sample_skeletal_mesh(SkeletalMesh(*mesh), 50000, 0))[0]
            for mesh in (before, after)
        ]
        assert cd[1] <= cd[0] + MEAN_REACHED * spacing, (i, seed, cd, spacing)
