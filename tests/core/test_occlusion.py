"""The normal-free inside test (core/occlusion.py) and its use for bare clouds in OrientedCloud:
concavities are in sight, the solid is hidden, and a closed surface is found closed whatever its
normals' signs."""

import numpy as np
import trimesh

from point2skeleton_addon.core.geometry.measure import point_areas
from point2skeleton_addon.core.surface.cloud import OrientedCloud
from point2skeleton_addon.core.surface.occlusion import VIEWS, Occlusion
from tests.support.shapes import mesh_samples, u_shape


def _occlusion(mesh, n=2000):
    pts, normals = mesh_samples(mesh, n)
    spacing = float(np.median(np.sqrt(8 * point_areas(pts) / np.pi)))
    return Occlusion.of(pts, spacing), pts, normals


def _cup() -> trimesh.Trimesh:
    """A cup: a cylinder (radius 0.5, height 1, z from -0.5 to 0.5) with a cavity of radius 0.4
    from z = -0.35 up through its open top."""
    outer = trimesh.creation.cylinder(radius=0.5, height=1.0, sections=48)
    cavity = trimesh.creation.cylinder(radius=0.4, height=1.0, sections=48)
    cavity.apply_translation([0, 0, 0.15])  # z from -0.35 to 0.65
    return trimesh.boolean.difference([outer, cavity], engine="manifold")


def _radii(n: int) -> np.ndarray:
    """``(n, 1)`` scales in [0.9, 1.1]: points spread about the torus's core circle."""
    return np.random.default_rng(2).uniform(0.9, 1.1, (n, 1))


def test_the_gap_of_a_u_is_in_sight_and_its_arms_are_hidden():
    occ, _, _ = _occlusion(u_shape())
    gap = np.array([[0.0, 0, 0.8], [0.0, 0, 0.4], [0.3, 0, 1.2]])  # between the arms (x in -0.45..0.45, above 0.15)
    arms = np.array([[-0.6, 0, 0.75], [0.6, 0, 1.3], [0.6, 0.1, 0.3], [0.0, 0, 0.0]])  # inside an arm or the base
    assert (occ.seen(gap) >= 8).all()  # open to the top: a cone of directions
    assert occ.hidden(arms).all()


def test_a_cups_cavity_is_in_sight_and_its_wall_and_bottom_are_hidden():
    occ, _, _ = _occlusion(_cup())
    cavity = np.array([[0.0, 0, 0.0], [0.0, 0, -0.3], [0.3, 0, 0.2]])
    solid = np.array([[0.45, 0, 0.0], [0.0, -0.45, 0.3], [0.0, 0, -0.42]])  # in the wall (0.1 thick), the bottom
    assert (occ.seen(cavity) >= 2).all()
    assert not occ.hidden(cavity).any()
    assert occ.hidden(solid).all()


def test_inside_a_torus_is_hidden_and_its_hole_and_surroundings_are_not():
    occ, pts, normals = _occlusion(trimesh.creation.torus(1.0, 0.3))
    angle = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    ring = np.c_[np.cos(angle), np.sin(angle), np.zeros(24)]
    assert occ.hidden(ring).all() and occ.hidden(1.2 * ring).all() and occ.hidden(0.85 * ring).all()
    outside = np.concatenate([[[0.0, 0, 0]], 0.5 * ring, 1.5 * ring, ring + [0, 0, 0.45]])
    assert not occ.hidden(outside).any()
    assert (occ.seen(pts + 0.1 * normals) > 0).mean() > 0.9  # just off the surface: in sight (0.1 is 1.5 spacings)


def test_beside_an_open_sheet_half_the_directions_see():
    rng = np.random.default_rng(0)
    sheet = np.c_[rng.uniform(-1, 1, (2000, 2)), np.zeros(2000)]
    occ = Occlusion.of(sheet, float(np.median(np.sqrt(8 * point_areas(sheet) / np.pi))))
    beside = np.c_[rng.uniform(-0.5, 0.5, (50, 2)), np.full(50, 0.2)]
    seen = occ.seen(beside)
    assert (np.abs(seen - VIEWS) <= VIEWS // 4).all()  # 2 VIEWS directions, the upper half of them see


def test_a_bare_closed_cloud_with_half_its_normals_wrong_is_closed_and_a_sheet_is_not():
    pts, normals = mesh_samples(trimesh.creation.torus(1.0, 0.3), 2000)
    noisy = np.where(normals[:, 2:] > 0, -normals, normals)  # the upper half's normals point inwards
    assert 0.45 < (normals[:, 2] > 0).mean() < 0.55
    angle = np.linspace(0, 2 * np.pi, 60, endpoint=False)
    core = np.c_[np.cos(angle), np.sin(angle), np.zeros(60)] * _radii(60)  # spheres about the tube's core
    assert not OrientedCloud.from_arrays(pts, noisy).closed(core)  # the winding number alone: no outside found
    assert OrientedCloud.from_arrays(pts, noisy, estimated=True).closed(core)
    rng = np.random.default_rng(0)
    sheet = np.c_[rng.uniform(-1, 1, (2000, 2)), np.zeros(2000)]
    up = np.tile([0.0, 0, 1], (2000, 1))
    beside = np.c_[rng.uniform(-0.8, 0.8, (60, 2)), rng.uniform(-0.1, 0.1, 60)]
    assert not OrientedCloud.from_arrays(sheet, up, estimated=True).closed(beside)


def test_a_bare_clouds_inside_needs_the_points_hidden():
    # a torus whose normals are all right: the winding number and the occlusion agree inside the
    # tube, and the occlusion takes out the points of the hole that wrong normals would let in
    pts, normals = mesh_samples(trimesh.creation.torus(1.0, 0.3), 2000)
    angle = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    ring = np.c_[np.cos(angle), np.sin(angle), np.zeros(24)]
    plain, bare = OrientedCloud.from_arrays(pts, normals), OrientedCloud.from_arrays(pts, normals, estimated=True)
    assert plain.occlusion is None and bare.occlusion is not None
    assert plain.inside(ring).all() and bare.inside(ring).all()
    hole = np.r_[[[0.0, 0, 0]], 0.4 * ring]
    facing_hole = (pts[:, :2] * normals[:, :2]).sum(1, keepdims=True) < 0
    inward = np.where(facing_hole, -normals, normals)  # the side facing the hole flipped
    assert OrientedCloud.from_arrays(pts, inward).inside(hole).mean() > 0.5  # wrong normals: the hole is "inside"
    assert not OrientedCloud.from_arrays(pts, inward, estimated=True).inside(hole).any()


def test_a_cups_cavity_stays_outside_when_its_inner_wall_is_signed_inwards():
    """The inner wall's normals all turned (the cavity reads as solid, winding number about
    1.6): the views still call the cavity outside, though a scan's inside may be seen through a
    hole along a few directions (``OrientedCloud.inside``), since a winding number that far
    above 1 is no closed surface's."""
    pts, normals = mesh_samples(_cup(), 2000)
    inner = (np.hypot(pts[:, 0], pts[:, 1]) < 0.45) & (pts[:, 2] > -0.36)
    normals = np.where(inner[:, None], -normals, normals)
    cloud = OrientedCloud.from_arrays(pts, normals, estimated=True)
    grid = np.mgrid[-0.3:0.31:0.1, -0.3:0.31:0.1, -0.3:0.61:0.1].reshape(3, -1).T
    cavity = grid[np.hypot(grid[:, 0], grid[:, 1]) < 0.35]
    assert np.median(cloud._winding(cavity)) > 1.2
    assert cloud.inside(cavity).mean() <= 0.15
