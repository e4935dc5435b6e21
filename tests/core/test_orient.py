"""Oriented normals for bare clouds: consistent on closed, thin and holed shapes; the bare
engine puts a capsule's spheres on its axis and a U's in its arms."""

import numpy as np
import trimesh
from shapes import capsule_mesh, mesh_samples, plate_mesh, u_shape

from point2skeleton_addon.core import skeletonize
from point2skeleton_addon.core.orient import orient_normals


def _agreement(mesh, n=2000):
    pts, truth = mesh_samples(mesh, n)
    found = orient_normals(pts)
    return float(((found.normals * truth).sum(1) > 0).mean()), found


def test_a_torus_is_oriented_outwards():
    share, found = _agreement(trimesh.creation.torus(1.0, 0.3))
    assert share >= 0.98
    assert np.allclose(np.linalg.norm(found.normals, axis=1), 1, atol=1e-5)


def test_a_thin_plate_is_oriented_on_both_sides():
    share, _ = _agreement(plate_mesh((2.0, 1.2, 0.08)))
    assert share >= 0.95


def test_a_bare_capsule_has_its_spheres_on_the_axis():
    pts, _ = mesh_samples(capsule_mesh(0.25, 1.6), 2000)
    s = skeletonize(pts)
    axis = np.hypot(np.hypot(s.centers[:, 1], s.centers[:, 2]), np.maximum(np.abs(s.centers[:, 0]) - 0.8, 0))
    assert np.median(axis) < 0.04 and np.quantile(axis, 0.9) < 0.25 / 2
    assert np.median(np.abs(s.radii - 0.25)) < 0.1 * 0.25


def test_a_bare_u_shape_has_its_spheres_in_its_arms():
    pts, _ = mesh_samples(u_shape(), 2000)
    s = skeletonize(pts)
    in_gap = (np.abs(s.centers[:, 0]) < 0.45 - 0.02) & (s.centers[:, 2] > 0.15 + 0.02)
    assert not in_gap.any()
    assert (s.centers[:, 2] > 0.8).sum() >= 10  # the arms have spheres up to their tops
