"""Scan noise: measured on clean and scattered samples, taken out by the projection, and a noisy
bare capsule skeletonized as a curve on its axis while a clean cloud is left as it is; a scanned
(bumpy) capsule mesh likewise, its face normals replaced by its points' own axes."""

import numpy as np
import pytest
import trimesh

from point2skeleton_addon.core import SkeletonizeOptions, skeletonize
from point2skeleton_addon.core.geometry.neighbours import Neighbours
from point2skeleton_addon.core.surface import condition
from point2skeleton_addon.core.surface.denoise import GIVEN_NOISY, NOISY, point_noise, project, resurface
from tests.support.shapes import capsule_mesh
from tools import metrics


def _sphere(n: int = 2000, seed: int = 0) -> np.ndarray:
    u = np.random.default_rng(seed).normal(size=(n, 3))
    return u / np.linalg.norm(u, axis=1, keepdims=True)


def test_the_noise_of_clean_and_scattered_samples_of_a_sphere():
    """Clean samples of a unit sphere (spacing about 0.08) read as noise-free; scattered by 0.02
    (a quarter spacing) they read 0.6-1.2 of it, and count as noisy."""
    clean = _sphere()
    noise, spacing = point_noise(clean, Neighbours.of(clean), clean)
    assert noise < 0.01 * spacing
    noisy = clean + np.random.default_rng(1).normal(scale=0.02, size=clean.shape)
    found, spacing = point_noise(noisy, Neighbours.of(noisy), clean)
    assert 0.6 * 0.02 < found < 1.2 * 0.02 and found > NOISY * spacing


def test_a_thin_plate_sampled_on_both_faces_is_not_noise():
    """A plate a fifth of a spacing thick: the two faces' samples, fitted as one surface, would
    look like scatter; fitted each on its own side (their normals) they are clean."""
    rng = np.random.default_rng(2)
    xy = rng.uniform(-1, 1, size=(2000, 2))
    side = np.where(np.arange(2000) % 2, 1.0, -1.0)
    points = np.column_stack([xy, 0.005 * side])  # spacing about 0.06: 0.01 apart is 0.16 spacings
    normals = np.column_stack([np.zeros((2000, 2)), side])
    noise, spacing = point_noise(points, Neighbours.of(points), normals)
    assert noise < NOISY * spacing / 4


def test_the_projection_takes_most_of_the_scatter_out():
    clean = _sphere()
    noisy = clean + np.random.default_rng(3).normal(scale=0.02, size=clean.shape)
    moved, near = project(noisy, Neighbours.of(noisy), clean)  # the true normals as the orientation
    before = np.abs(np.linalg.norm(noisy, axis=1) - 1)
    after = np.abs(np.linalg.norm(moved, axis=1) - 1)
    assert np.sqrt((after**2).mean()) < 0.5 * np.sqrt((before**2).mean())
    np.testing.assert_allclose(near.points, moved)


def _capsule_cloud(noise: float) -> tuple[np.ndarray, trimesh.Trimesh]:
    mesh = capsule_mesh()  # radius 0.25, axis x in [-0.8, 0.8]
    points = np.asarray(trimesh.sample.sample_surface(mesh, 2000, seed=0)[0])
    diagonal = float(np.linalg.norm(mesh.extents))
    return points + np.random.default_rng(0).normal(scale=noise * diagonal, size=points.shape), mesh


def _assert_a_curve_on_the_axis(skel, off_axis: float, rtol: float) -> None:
    """The capsule's skeleton (axis x in [-0.8, 0.8], radius 0.25) is a curve: few triangles, the
    centers a median ``off_axis`` or less from the axis, spanning it, the radii within ``rtol``.
    Few against the spheres: the topology stage breaks a tube's rings, so the links are fewer."""
    assert len(skel.faces) <= 0.1 * len(skel.centers)
    axis = np.hypot(skel.centers[:, 1], skel.centers[:, 2])
    assert np.median(axis) < off_axis and np.ptp(skel.centers[:, 0]) > 1.2
    np.testing.assert_allclose(np.median(skel.radii), 0.25, rtol=rtol)


def _changed_by(monkeypatch, data, switch: str) -> bool:
    """Whether ``skeletonize(data)`` differs from its result with ``condition.<switch>`` at infinity
    (the check it names turned off)."""
    options = SkeletonizeOptions(seed=0)
    with_it = skeletonize(data, options=options)
    monkeypatch.setattr(condition, switch, np.inf)
    without = skeletonize(data, options=options)
    return not (len(with_it.centers) == len(without.centers) and np.array_equal(with_it.centers, without.centers))


def test_a_noisy_scan_of_a_capsule_is_a_curve_on_its_axis():
    """Scattered by 1 % of the diagonal (a third of the spacing): not denoised, the scatter stops
    the capsule's balls short and small balls fill the gaps to the surface, linked into a sheet of
    150-290 triangles; denoised it is a curve on the axis with about the capsule's radius (within
    15 %)."""
    points, _ = _capsule_cloud(0.01)
    _assert_a_curve_on_the_axis(skeletonize(points, options=SkeletonizeOptions(seed=0)), 0.04, 0.15)


@pytest.mark.parametrize("noise", [0.0, 0.01])
def test_only_a_noisy_cloud_is_denoised(monkeypatch, noise):
    """A clean bare cloud gives exactly what it gave without the denoising; a noisy one does not."""
    points, _ = _capsule_cloud(noise)
    assert _changed_by(monkeypatch, points, "NOISY") == (noise > 0)


@pytest.mark.parametrize("noise", [0.0, 0.001])
def test_a_lightly_scattered_cloud_is_signed_at_a_scans_sheet_width(monkeypatch, noise):
    """Scattered by 0.1 % of the diagonal, too little to be denoised, a bare cloud's signs are
    solved at a scan's wider sheet width (``denoise.SCATTERED``; at the narrow one the 80
    validation shapes so scattered lost 0.003 of HD envelope) and it is still a curve on the
    capsule's axis; a clean cloud keeps the narrow width."""
    points, _ = _capsule_cloud(noise)
    assert _changed_by(monkeypatch, points, "SCATTERED") == (noise > 0)
    _assert_a_curve_on_the_axis(skeletonize(points, options=SkeletonizeOptions(seed=0)), 0.03, 0.1)


def _bumpy_capsule(noise: float) -> trimesh.Trimesh:
    """The capsule as a scan's mesh (``tools/metrics.bumpy``: edges of at most 2 % of the
    diagonal, each vertex moved along its normal by Gaussian noise of ``noise`` times it)."""
    mesh = capsule_mesh()
    return metrics.bumpy(mesh, noise, float(np.linalg.norm(mesh.extents)))


def test_a_scanned_mesh_gets_its_points_own_normals_signed_as_its_faces():
    """A capsule mesh whose vertices are displaced by 0.25 % of the diagonal: its face normals are
    a median 65 degrees off the surface's (its long thin facets tilt most), its points barely off
    it. ``resurface`` gives normals 3 degrees off, all but a few facing out as the faces do."""
    mesh = _bumpy_capsule(0.0025)
    points, faces = trimesh.sample.sample_surface(mesh, 2000, seed=0)
    points, given = np.asarray(points), np.asarray(mesh.face_normals)[faces]
    near = Neighbours.of(points)
    noise, spacing = point_noise(points, near, given)
    assert noise > GIVEN_NOISY * spacing
    moved, near, normals = resurface(points, near, given)
    true = moved.copy()  # the capsule's outward normal: away from the nearest point of its axis
    true[:, 0] -= np.clip(true[:, 0], -0.8, 0.8)
    true /= np.linalg.norm(true, axis=1, keepdims=True)
    before = np.degrees(np.arccos(np.clip((given * true).sum(1), -1, 1)))
    after = np.degrees(np.arccos(np.clip((normals * true).sum(1), -1, 1)))
    assert np.median(before) > 30 and np.median(after) < 5
    assert (after < 90).mean() > 0.99 and (after < 90).mean() > (before < 90).mean()
    np.testing.assert_allclose(near.points, moved)


def test_a_scanned_mesh_of_a_capsule_is_a_curve_on_its_axis():
    """The bumpy capsule mesh (0.25 %): its tilted face normals stopped the shrinking balls at
    the bumps (median radius 0.018 of 0.25, the centers 0.24 off the axis) and linked them into
    a sheet of 175 triangles (the check off); with its points' own axes it is a curve of 25 links
    on the axis with the capsule's radius."""
    _assert_a_curve_on_the_axis(skeletonize(_bumpy_capsule(0.0025), options=SkeletonizeOptions(seed=0)), 0.03, 0.1)


@pytest.mark.parametrize("noise", [0.0, 0.0025])
def test_only_a_noisy_mesh_is_resurfaced(monkeypatch, noise):
    """A clean mesh gives exactly what it gave with its face normals as they are; a bumpy one does not."""
    assert _changed_by(monkeypatch, _bumpy_capsule(noise), "GIVEN_NOISY") == (noise > 0)
