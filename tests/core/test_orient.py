"""Oriented normals for bare clouds: consistent on closed, thin and holed shapes; the bare
engine puts a capsule's spheres on its axis and a U's in its arms."""

import numpy as np
import trimesh

from point2skeleton_addon.core import skeletonize
from point2skeleton_addon.core.surface.orient import orient_normals
from tests.support.shapes import capsule_mesh, mesh_samples, plate_mesh, u_shape


def _agreement(mesh, n=2000):
    pts, truth = mesh_samples(mesh, n)
    found = orient_normals(pts)
    return float(((found.normals * truth).sum(1) > 0).mean()), found


def _spacing(points):
    """Median distance to the 8th nearest point."""
    d = np.sqrt(((points[:, None] - points[None]) ** 2).sum(-1))
    return float(np.median(np.sort(d, 1)[:, 8]))


def test_a_torus_is_oriented_outwards():
    share, found = _agreement(trimesh.creation.torus(1.0, 0.3))
    assert share >= 0.98
    assert np.allclose(np.linalg.norm(found.normals, axis=1), 1, atol=1e-5)


def test_a_thin_plate_is_oriented_on_both_sides():
    share, _ = _agreement(plate_mesh((2.0, 1.2, 0.08)))
    assert share >= 0.95


def test_a_plate_thinner_than_the_point_spacing_is_oriented_on_both_sides():
    # 0.04 thick, its samples about 0.06 apart: a point's neighbours lie on both faces, and the
    # face it lies on is told by its offset from their centroid and by its same-face neighbours
    pts, truth = mesh_samples(plate_mesh((2.0, 1.2, 0.04)), 2000)
    assert _spacing(pts) > 0.04
    found = orient_normals(pts)
    assert ((found.normals * truth).sum(1) > 0).mean() >= 0.99


def test_a_rod_thinner_than_the_point_spacing_is_oriented_outwards():
    # radius 0.02, 300 samples about 0.04 apart: the neighbourhood wraps around the rod, so the
    # plane fit's normal lies in the surface; the offset from the neighbours' centroid does not
    pts, truth = mesh_samples(capsule_mesh(0.02, 1.6), 300)
    assert _spacing(pts) > 1.5 * 0.02
    found = orient_normals(pts)
    share = ((found.normals * truth).sum(1) > 0).mean()
    assert share >= 0.98
    assert (np.abs((found.normals * truth).sum(1)) > 0.7).mean() >= 0.9  # across the rod, not along it


def test_an_open_sheet_is_in_doubt_and_a_closed_surface_is_not():
    rng = np.random.default_rng(0)
    sheet = np.c_[rng.uniform(-1, 1, (2000, 2)), np.zeros(2000)]  # seen from both sides: no outside
    assert (orient_normals(sheet).confidence < 0.3).mean() > 0.5
    pts, _ = mesh_samples(trimesh.creation.torus(1.0, 0.3), 2000)
    assert (orient_normals(pts).confidence < 0.3).mean() < 0.05


def test_a_bare_capsule_has_its_spheres_on_the_axis():
    pts, _ = mesh_samples(capsule_mesh(0.25, 1.6), 2000)
    s = skeletonize(pts)
    axis = np.hypot(np.hypot(s.centers[:, 1], s.centers[:, 2]), np.maximum(np.abs(s.centers[:, 0]) - 0.8, 0))
    assert np.median(axis) < 0.04 and np.quantile(axis, 0.9) < 0.25 / 2
    assert np.median(np.abs(s.radii - 0.25)) < 0.1 * 0.25


def test_a_thin_bare_capsule_sampled_unevenly_has_no_sphere_off_its_axis():
    """Random surface samples clump: a point beside a gap is far from its neighbours' centroid along
    the surface, which must not make that offset its normal (a sphere then sat 0.5-0.7 radii off the
    axis of a capsule 5 spacings thick, a spur)."""
    for seed in (0, 2, 3):
        pts, _ = mesh_samples(trimesh.creation.capsule(height=1.36, radius=0.12, count=[48, 48]), 2000, seed=seed)
        s = skeletonize(pts)
        assert np.hypot(s.centers[:, 0], s.centers[:, 1]).max() < 0.35 * 0.12


def test_a_bare_u_shape_has_its_spheres_in_its_arms():
    pts, _ = mesh_samples(u_shape(), 2000)
    s = skeletonize(pts)
    in_gap = (np.abs(s.centers[:, 0]) < 0.45 - 0.02) & (s.centers[:, 2] > 0.15 + 0.02)
    assert not in_gap.any()
    assert (s.centers[:, 2] > 0.8).sum() >= 10  # the arms have spheres up to their tops
