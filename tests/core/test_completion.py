"""Partial scans: the mirror plane, the completion of holes and missing rows before the refinement,
and the fill (Fill Missing) through the API and the command line, on a procedural shape of one
mirror symmetry, ShapeNet validation shapes and a real character."""

from __future__ import annotations

import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
import trimesh
from scipy.spatial import cKDTree  # pyright: ignore[reportAttributeAccessIssue]

from point2skeleton_addon.core import InputError, SkeletonizeOptions, envelope, fill_missing, skeletonize
from point2skeleton_addon.core.completion.boundary import boundary_points, open_sectors
from point2skeleton_addon.core.completion.complete import PartialInputWarning, complete
from point2skeleton_addon.core.completion.fill import write_fill
from point2skeleton_addon.core.completion.symmetry import _pairs, _scores, mirror_planes, reflect
from point2skeleton_addon.core.geometry.neighbours import Neighbours
from point2skeleton_addon.core.skeleton.medial import RefineOptions
from point2skeleton_addon.core.skeleton.skeletal_mesh import SkeletalMesh
from point2skeleton_addon.core.surface.cloud import OrientedCloud
from point2skeleton_addon.core.surface.io import read_geometry
from point2skeleton_addon.core.surface.orient import orient_normals
from tools import shapenet
from tools.evaluate_completion import ball_holes, completion_scores, cut_side, evaluate, visible

ROOT = Path(__file__).resolve().parents[2]
CHARACTERS = ROOT.parent / "shared" / "data" / "characters"
AXES = np.array([1.0, 0.6, 0.35])  # the ellipsoid's half axes
BUMP, BUMP_RADIUS = np.array([0.0, 0.5, 0.15]), 0.35  # a ball on its top: the x = 0 plane is its one symmetry


def bumped_ellipsoid(n: int = 4000, seed: int = 1) -> np.ndarray:
    """``(n', 3)`` samples of the union of an ellipsoid and a ball on its top, off its middle in
    y and z, so that its only mirror plane is x = 0."""
    e = trimesh.creation.icosphere(4)
    e.apply_scale(AXES)
    b = trimesh.creation.icosphere(3, radius=BUMP_RADIUS)
    b.apply_translation(BUMP)
    ne = int(n * e.area / (e.area + b.area))
    pe = np.asarray(trimesh.sample.sample_surface(e, ne, seed=seed)[0])
    pb = np.asarray(trimesh.sample.sample_surface(b, n - ne, seed=seed + 1)[0])
    return np.vstack([pe[np.linalg.norm(pe - BUMP, axis=1) > BUMP_RADIUS], pb[((pb / AXES) ** 2).sum(1) > 1]])


def two_holes(p: np.ndarray) -> np.ndarray:
    """Kept mask: two balls (9 % of the points) removed on the +x side, off the mirror plane."""
    keep = np.ones(len(p), dtype=bool)
    for at in ([0.6, -0.3, 0.25], [0.5, 0.3, -0.25]):
        c = p[np.argmin(np.linalg.norm(p - at, axis=1))]
        keep &= np.linalg.norm(p - c, axis=1) > 0.28
    return keep


def wobbly_blob(n: int, seed: int = 1) -> np.ndarray:
    """``(n, 3)`` samples of a squashed sphere whose radius wobbles with the angles: smooth, with
    no mirror plane that its reflections land on well enough to fill a hole."""
    m = trimesh.creation.icosphere(5)
    v = np.asarray(m.vertices)
    theta, phi = np.arccos(v[:, 2]), np.arctan2(v[:, 1], v[:, 0])
    r = 1 + 0.18 * np.sin(3 * theta + 0.7) * np.cos(2 * phi + 0.4) + 0.12 * np.cos(5 * phi - 1.1) * np.sin(theta) ** 2
    blob = trimesh.Trimesh(v * r[:, None] * [1.0, 0.8, 0.6], m.faces)
    return np.asarray(trimesh.sample.sample_surface(blob, n, seed=seed)[0])


def surface_distance(x: np.ndarray) -> np.ndarray:
    """Approximate distance ``(X,)`` of points to the bumped ellipsoid's surface (its dense samples)."""
    return np.asarray(cKDTree(bumped_ellipsoid(40000, seed=7)).query(x)[0])


def unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def bare_cloud(points: np.ndarray) -> OrientedCloud:
    near = Neighbours.of(points)
    return OrientedCloud.from_arrays(points, orient_normals(points, near).normals, near, estimated=True)


def _skeleton(points: np.ndarray, complete_gaps: bool = True) -> tuple[SkeletalMesh, list[str]]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        skel = skeletonize(points, None, SkeletonizeOptions(seed=0), refinement=RefineOptions(complete=complete_gaps))
    return skel, [str(w.message) for w in caught if issubclass(w.category, PartialInputWarning)]


@pytest.fixture(scope="module")
def shape() -> np.ndarray:
    return bumped_ellipsoid()


def test_the_mirror_plane_of_a_turned_shape_is_found(shape):
    """Turned and moved, the one mirror plane comes back from the principal axes: within 3 degrees
    and 1 % of the size; its reflections land on the shape."""
    rng = np.random.default_rng(3)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    turned = shape @ q.T + [0.3, -0.2, 0.5]
    near = Neighbours.of(turned)
    normals = orient_normals(turned, near).normals
    spacing = float(np.median(near.distance[:, 8]))
    planes = mirror_planes(turned, normals, spacing, near)
    assert planes
    normal, offset, score = planes[0]
    truth = q @ np.array([1.0, 0, 0])
    assert abs(float(normal @ truth)) > np.cos(np.radians(3))
    assert abs(offset - float(normal @ np.array([0.3, -0.2, 0.5]))) < 0.02
    assert score > 0.9
    mirrored, _ = reflect(turned, normals, (normal, offset))
    assert np.median(cKDTree(turned).query(mirrored)[0]) < spacing


def test_a_full_cloud_is_left_as_it_is(shape):
    """Nothing is added to a full cloud: no completion, no warning, the same skeleton as with the
    completion off, and an empty fill."""
    assert complete(bare_cloud(shape)) is None
    skel, warned = _skeleton(shape)
    off, _ = _skeleton(shape, complete_gaps=False)
    assert not warned
    np.testing.assert_array_equal(skel.centers, off.centers)
    assert fill_missing(shape, skel).empty


def test_the_default_settings_warn_but_do_not_complete(shape):
    """Without Fill Missing a scan with holes is refined as it is given (no completion) with a
    warning that names Fill Missing; with it, the holes are completed (warned once each)."""
    kept = shape[two_holes(shape)]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        default = skeletonize(kept, None, SkeletonizeOptions(seed=0))
        filled = skeletonize(kept, None, SkeletonizeOptions(seed=0, fill_missing=True))
    off, _ = _skeleton(kept, complete_gaps=False)
    np.testing.assert_array_equal(default.centers, off.centers)
    said = [str(w.message) for w in caught if issubclass(w.category, PartialInputWarning)]
    assert len(said) == 2
    assert "open or partial" in said[0] and "Fill Missing" in said[0]
    assert "completed" in said[1]
    assert not np.array_equal(filled.centers, off.centers)


def test_boundary_points_are_the_rims_of_holes(shape, validation):
    """The points within a spacing of a removed region are flagged as boundary points, the others
    mostly not: two holes in the bumped ellipsoid (measured 0.75 at the rims, 0.08 elsewhere, 0.07
    on the full shape) and three in a ShapeNet mug (0.69 and 0.12)."""
    keep = two_holes(shape)
    full = bare_cloud(shape)
    assert boundary_points(full.points, full.normals, full.neighbours).mean() < 0.12
    i = int(np.flatnonzero(validation.categories == "mug")[0])
    mug = validation.points[i].astype(np.float64)
    for p, kept in ((shape, keep), (mug, ball_holes(mug, np.random.default_rng(i)))):
        cloud = bare_cloud(p[kept])
        flagged = boundary_points(cloud.points, cloud.normals, cloud.neighbours)
        rim = cKDTree(p[~kept]).query(cloud.points)[0] < cloud.spacing
        assert flagged[rim].mean() > 0.6 and flagged[~rim].mean() < 0.15


def test_ball_holes_are_completed_from_the_mirror_image(shape):
    """Two holes: the samples added lie on the true surface, in the holes; the envelope closes
    them (the removed points' distance to it is under 0.35 of their distance to the kept points,
    0.74 without the completion; measured 0.24), a warning says so."""
    keep = two_holes(shape)
    kept = shape[keep]
    with warnings.catch_warnings(record=True):
        warnings.simplefilter("always")
        done = complete(bare_cloud(kept))
    assert done is not None and done.share > 0.02
    assert np.quantile(surface_distance(done.added), 0.9) < 0.03
    assert np.quantile(cKDTree(shape[~keep]).query(done.added)[0], 0.9) < 0.06  # in the holes
    skel, warned = _skeleton(kept)
    off, _ = _skeleton(kept, complete_gaps=False)
    on_ratio = completion_scores(shape, keep, envelope(skel), 4000, 0)["ratio"]
    off_ratio = completion_scores(shape, keep, envelope(off), 4000, 0)["ratio"]
    assert on_ratio < 0.35 < 0.6 < off_ratio
    assert warned and "mirror image" in warned[0]


@pytest.mark.parametrize("toward", [[1.0, 0.0, 0.0], [0.9, 0.0, 0.45]])
def test_a_side_cut_away_is_completed_from_the_mirror_image(shape, toward):
    """A quarter of the points cut away by a plane across the mirror plane, along it and at a
    slant: the reflections land beyond the cut, outside the kept cloud's bounding box, on the
    true surface (90 % within 0.08; measured 0.029 and 0.061), covering the side cut away (all
    but 5 % of the removed points within 0.08 of a sample; measured 1.0 and 0.98); the envelope
    closes it (ratio under 0.3, measured 0.17 and 0.18; 1.03 and 1.04 without the completion)."""
    d = np.array(toward) / np.linalg.norm(toward)
    along = shape @ d
    keep = along < np.quantile(along, 0.75)
    with warnings.catch_warnings(record=True):
        warnings.simplefilter("always")
        done = complete(bare_cloud(shape[keep]))
    assert done is not None and done.share > 0.1
    assert ((done.added @ d) > along[keep].max()).mean() > 0.9  # beyond the cut
    assert np.quantile(surface_distance(done.added), 0.9) < 0.08
    assert (cKDTree(done.added).query(shape[~keep])[0] < 0.08).mean() > 0.95
    skel, warned = _skeleton(shape[keep])
    off, _ = _skeleton(shape[keep], complete_gaps=False)
    on_ratio = completion_scores(shape, keep, envelope(skel), 4000, 0)["ratio"]
    off_ratio = completion_scores(shape, keep, envelope(off), 4000, 0)["ratio"]
    assert on_ratio < 0.3 < 0.9 < off_ratio
    assert warned and "mirror image" in warned[0]


@pytest.mark.parametrize("at", [[0.9, 0.2, 0.2], [-0.3, -0.2, 0.55]])
def test_a_hole_no_mirror_image_shows_is_bridged_from_its_rim(at):
    """A hole (3 % of the points) in a smooth blob whose mirror image does not fill it: the
    bridges from rim to rim add samples on the true surface (90 % within 0.03; measured 0.015 and
    0.027), all in the hole (within 0.07 of a removed point; measured at most 0.059), covering
    most of it (measured 0.81 and 0.80 of the removed points within 0.08 of a sample)."""
    p = wobbly_blob(4000)
    c = p[np.argmin(np.linalg.norm(p - np.array(at), axis=1))]
    keep = np.linalg.norm(p - c, axis=1) > 0.3
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        done = complete(bare_cloud(p[keep]))
    assert done is not None and not done.planes  # no mirror plane filled it
    assert any("rims" in str(w.message) for w in caught)
    dense = wobbly_blob(60000, seed=7)
    assert np.quantile(cKDTree(dense).query(done.added)[0], 0.9) < 0.03
    assert cKDTree(p[~keep]).query(done.added)[0].max() < 0.07
    assert (cKDTree(done.added).query(p[~keep])[0] < 0.08).mean() > 0.7


def test_the_rims_open_towards_their_hole(shape):
    """At the rim of a hole the direction out of the surface (the middle of the widest empty
    sector, in the tangent plane) points into the hole: within 60 degrees of the way to its
    middle, seen in the tangent plane, for most rim points (measured all 72); the boundary of
    some points is theirs in the whole."""
    keep = two_holes(shape)
    cloud = bare_cloud(shape[keep])
    _, out = open_sectors(cloud.points, cloud.normals, cloud.neighbours)
    assert np.abs((out * cloud.normals).sum(1)).max() < 1e-9
    whole = boundary_points(cloud.points, cloud.normals, cloud.neighbours)
    some = np.flatnonzero(whole)[::3]
    np.testing.assert_array_equal(boundary_points(cloud.points, cloud.normals, cloud.neighbours, some), whole[some])
    removed = shape[~keep]
    label = np.linalg.norm(removed - [0.6, -0.3, 0.25], axis=1) > np.linalg.norm(removed - [0.5, 0.3, -0.25], axis=1)
    middles = np.array([removed[~label].mean(0), removed[label].mean(0)])
    dist, j = cKDTree(removed).query(cloud.points)
    rim = whole & (dist < cloud.spacing)
    way = middles[label[j[rim]].astype(int)] - cloud.points[rim]
    way -= (way * cloud.normals[rim]).sum(1, keepdims=True) * cloud.normals[rim]  # in the tangent plane
    assert rim.sum() > 20
    assert ((out[rim] * unit(way)).sum(1) > 0.5).mean() > 0.8


def test_the_mirror_scores_are_those_of_a_search_per_offset(validation):
    """The mirror planes' offsets are scored for all the tried normals at once from the pairs of
    points near each reflection's line: at each offset, the count of reflections whose nearest
    point is within reach and faces as they do is the one a nearest-point search per reflection
    gives, on a validation chair for the three axes at 25 offsets across it."""
    p = validation.points[int(np.flatnonzero(validation.categories == "chair")[0])].astype(np.float64)
    near = Neighbours.of(p)
    n = orient_normals(p, near).normals
    spacing = float(np.median(near.distance[:, 8]))
    ps, ns = p[::16], n[::16]
    d = np.eye(3)
    along = p @ d.T
    offsets = np.linspace(along.min(0), along.max(0), 25, axis=1)  # (3, 25)
    pairs = _pairs(p, ps, d, spacing)
    mirrored = ns[None] - 2 * (ns @ d.T).T[..., None] * d[:, None]
    middle = ((ps @ d.T)[pairs[1], pairs[0]] + along[pairs[2], pairs[0]]) / 2
    facing = (mirrored[pairs[0], pairs[1]] * n[pairs[2]]).sum(1) > 0
    fast = _scores(pairs, middle, facing, offsets, len(ps), spacing)
    for k in range(3):
        x = ps[None] - 2 * ((ps @ d[k])[None] - offsets[k][:, None])[..., None] * d[k]  # (25, S, 3)
        dist, j = near.tree.query(x.reshape(-1, 3))
        faces = (mirrored[k][None] * n[np.asarray(j).reshape(25, -1)]).sum(-1) > 0
        slow = ((np.asarray(dist).reshape(25, -1) < spacing) & faces).sum(1)
        np.testing.assert_array_equal(fast[k], slow)
    assert fast.max() > 0.8 * len(ps)  # the chair's mirror plane is among them


def test_the_fill_lies_in_the_holes_where_the_input_had_no_points(shape):
    """The fill's points and patch: in the holes (each within 0.07 of a removed point; measured at
    most 0.062), on the true surface (0.06: the envelope's own fit; measured 0.047), none within
    the fill's gap of an input point, with outward normals, the patch's faces wound outwards."""
    keep = two_holes(shape)
    kept = shape[keep]
    skel, _ = _skeleton(kept)
    fill = fill_missing(kept, skel)
    assert len(fill.points) > 20 and len(fill.faces) >= 8
    assert cKDTree(shape[~keep]).query(fill.points)[0].max() < 0.07
    assert surface_distance(fill.points).max() < 0.06
    spacing = float(np.median(Neighbours.of(kept, 9).distance[:, -1]))
    assert cKDTree(kept).query(fill.points)[0].min() > 0.9 * spacing
    assert ((fill.normals * (fill.points - shape.mean(0))).sum(1) > 0).mean() > 0.9
    tri = fill.vertices[fill.faces]
    wound = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    assert ((wound * (tri.mean(1) - shape.mean(0))).sum(1) > 0).mean() > 0.9


def test_missing_rows_are_closed_and_a_single_view_is_no_worse(shape):
    """A band of missing rows (11 % of the points across the +x end): the envelope closes it
    (ratio under 0.5; measured 0.43, 0.89 without the completion). A single view (hidden-point
    removal from a camera, 57 % unseen), whose unseen side the mirror image does not show: no
    worse than without the completion."""
    band = ~((shape[:, 0] > 0.3) & (shape[:, 0] < 0.5))
    view = visible(shape, np.array([4.0, 1.0, 2.0]))
    for keep, bound in ((band, 0.5), (view, 1.1)):
        on, _ = _skeleton(shape[keep])
        off, _ = _skeleton(shape[keep], complete_gaps=False)
        on_s = completion_scores(shape, keep, envelope(on), 4000, 0)
        off_s = completion_scores(shape, keep, envelope(off), 4000, 0)
        assert on_s["ratio"] < bound
        assert on_s["ratio"] <= off_s["ratio"] + 0.02
        assert on_s["env_full"] <= off_s["env_full"] + 0.002


@pytest.fixture(scope="module")
def validation():
    if not shapenet.DEFAULT_DATA.is_file():
        pytest.skip(f"needs the ShapeNet data file {shapenet.DEFAULT_DATA}")
    return shapenet.load(shapenet.DEFAULT_DATA, "val")


def _holes_scored(validation, category: str, which: int) -> tuple[dict, dict]:
    """``evaluate``'s scores of the ``which``-th validation shape of ``category`` with three ball
    holes, bare, with the completion and without it."""
    i = int(np.flatnonzero(validation.categories == category)[which])
    p = validation.points[i].astype(np.float64)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return evaluate(p, "holes", i, 4000), evaluate(p, "holes", i, 4000, complete=False)


@pytest.mark.parametrize("which", [0, 1])
def test_shapenet_ball_holes_are_closed(validation, which):
    """Three holes of 20 % in all on the first two validation mugs, bare: the removed points'
    distance to the envelope is under 0.35 of no completion (measured 0.18 and 0.15; 1.03 and
    0.87 with the completion off, whose envelope, fitted to the surface around the holes, reaches
    a little into them), and the envelope stays within 2 % of the diagonal of the full shape."""
    r, off = _holes_scored(validation, "mug", which)
    assert r["ratio"] < 0.35 < 0.8 < off["ratio"]
    assert r["env_full"] < 0.02


@pytest.mark.parametrize("which", [0, 1])
def test_shapenet_holes_are_closed_from_several_planes(validation, which):
    """Three holes of 20 % in all on the first two validation earphones, bare: their mirror planes
    (each across a hole another misses) close them: the ratio is under 0.65 (measured 0.57 and
    0.55; 0.78 and 0.81 from the best plane alone; above 0.9 with the completion off), and the
    envelope stays within 2 % of the diagonal of the full shape."""
    r, off = _holes_scored(validation, "earphone", which)
    assert r["ratio"] < 0.65 < 0.9 < off["ratio"]
    assert r["env_full"] < 0.02


def test_shapenet_holes_no_mirror_image_shows_are_bridged(validation):
    """Three holes of 20 % in all on the second validation lamp, bare, which no mirror plane
    fills: the bridges from the rims close most of two of them: the ratio is under 0.65
    (measured 0.54; 0.95 with the completion off), and the envelope stays within 2 % of the
    diagonal of the full shape."""
    r, off = _holes_scored(validation, "lamp", 1)
    assert r["ratio"] < 0.65 < 0.9 < off["ratio"]
    assert r["env_full"] < 0.02


def _side_scored(validation, category: str, which: int) -> tuple[dict, dict]:
    """``evaluate``'s scores of the ``which``-th validation shape of ``category`` with a quarter
    cut away by a plane, bare, with the completion and without it."""
    i = int(np.flatnonzero(validation.categories == category)[which])
    p = validation.points[i].astype(np.float64)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return evaluate(p, "side", i, 4000), evaluate(p, "side", i, 4000, complete=False)


def test_shapenet_side_cut_is_completed_from_a_lesser_plane(validation):
    """A quarter of the second validation table cut away at a slant: its best mirror plane,
    along the cut, shows nothing missing, the plane across it shows the side cut away beyond the
    cloud: the ratio is under 0.35 (measured 0.21; 1.03 with the completion off), and the
    envelope stays within 3 % of the diagonal of the full shape (measured 0.024)."""
    r, off = _side_scored(validation, "table", 1)
    assert r["ratio"] < 0.35 < 0.9 < off["ratio"]
    assert r["env_full"] < 0.03


def test_shapenet_side_cut_walls_go_on_across_the_cut(validation):
    """A quarter of the second validation chair cut away, the cut crossing its mirror plane, so
    that the image shows only part of what is missing: the walls that leave the cut go on across
    it (a leg of the star base comes back): the ratio is under 0.65 (measured 0.52; 0.77 with
    the mirror image alone, 1.07 with the completion off), and the envelope stays within 2 % of
    the diagonal of the full shape (measured 0.0135)."""
    r, off = _side_scored(validation, "chair", 1)
    assert r["ratio"] < 0.65 < 0.9 < off["ratio"]
    assert r["env_full"] < 0.02


def _assert_none_completed(validation) -> None:
    """The first five validation shapes of each category, full and bare, as the evaluation seeds
    them, skeletonized with Fill Missing: none warns of a partial input (none is completed)."""
    for i in shapenet.first_per_category(validation.categories, 5):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            options = SkeletonizeOptions(seed=int(i), fill_missing=True)
            skeletonize(validation.points[i].astype(np.float64), None, options)
        assert not [w for w in caught if issubclass(w.category, PartialInputWarning)], (validation.categories[i], i)


def test_fill_missing_completes_no_bare_full_validation_cloud(validation):
    """The first five validation shapes of each category, full and bare, as the evaluation
    seeds them: Fill Missing completes none of them (no partial-input warning, so the skeleton
    is the default settings' one); a full table's facing edges or a wing's rim are no hole."""
    _assert_none_completed(validation)


def test_shapenet_full_clouds_are_unchanged(validation):
    """The first two validation shapes of five categories, full and bare: the skeleton is the one
    made with the completion off (no curve continued either: a lamp's pole, a fuselage's axis in
    pieces, are no holes)."""
    for category in ("airplane", "chair", "table", "mug", "lamp"):
        for i in np.flatnonzero(validation.categories == category)[:2]:
            p = validation.points[i]
            on, warned = _skeleton(p)
            off, _ = _skeleton(p, complete_gaps=False)
            assert not warned, (category, i)
            np.testing.assert_array_equal(on.centers, off.centers)


def _dancer() -> np.ndarray:
    """6000 surface samples of the captured dancer (crane, first frame); skips without it."""
    path = CHARACTERS / "crane" / "mesh_0000.obj"
    if not path.is_file():
        pytest.skip(f"needs the character {path}")
    from point2skeleton_addon.core.surface.prepare import sample_surface

    mesh = trimesh.load(path, force="mesh", process=False)
    assert isinstance(mesh, trimesh.Trimesh)
    return sample_surface(np.asarray(mesh.vertices), np.asarray(mesh.faces), 6000, seed=0)[0]


def test_a_real_character_with_a_side_cut_away_is_completed():
    """The captured dancer as a bare scan with a quarter cut away by a plane (the evaluation's
    cut, seed 0): its rough mirror plane shows the side cut away, and the envelope reaches it
    (ratio under 0.4; measured 0.15, 1.05 without the completion), staying on the full surface
    (envelope to full measured 0.0067, 0.0066 without)."""
    p = _dancer()
    keep = cut_side(p, np.random.default_rng(0))
    on, warned = _skeleton(p[keep])
    off, _ = _skeleton(p[keep], complete_gaps=False)
    assert warned and "mirror image" in warned[0]
    on_s = completion_scores(p, keep, envelope(on, watertight=True), 4000, 0)
    off_s = completion_scores(p, keep, envelope(off, watertight=True), 4000, 0)
    assert on_s["ratio"] < 0.4 < 0.9 < off_s["ratio"]
    assert on_s["env_full"] < off_s["env_full"] + 0.002


def test_a_real_character_with_holes_is_completed():
    """The captured dancer (crane, first frame) as a bare scan with three holes of 20 % in all:
    the completion warns and the envelope comes nearer the removed points (ratio under 0.65;
    measured 0.50, 1.03 without the completion) without moving off the full surface. A posed
    character is mirror symmetric only roughly: the wolf's holes find no plane that scores, and
    are left as they are (docs/quality.md, "Partial scans")."""
    p = _dancer()
    keep = ball_holes(p, np.random.default_rng(0))
    on, warned = _skeleton(p[keep])
    off, _ = _skeleton(p[keep], complete_gaps=False)
    assert warned
    on_s = completion_scores(p, keep, envelope(on), 4000, 0)
    off_s = completion_scores(p, keep, envelope(off), 4000, 0)
    assert on_s["ratio"] < 0.65 < 0.9 < off_s["ratio"]
    assert on_s["env_full"] < off_s["env_full"] + 0.002


def test_the_fill_is_written_as_points_or_as_a_patch(shape, tmp_path):
    """A table holds the points and their normals (read back as given), a mesh file the patch;
    another suffix is refused by name."""
    keep = two_holes(shape)
    skel, _ = _skeleton(shape[keep])
    fill = fill_missing(shape[keep], skel)
    pts, normals = read_geometry(write_fill(fill, tmp_path / "fill.xyz"))
    np.testing.assert_allclose(np.asarray(pts), fill.points, atol=1e-5)
    assert normals is not None
    np.testing.assert_allclose(normals, fill.normals, atol=1e-5)
    patch = trimesh.load(write_fill(fill, tmp_path / "fill.ply"), process=False)
    assert isinstance(patch, trimesh.Trimesh)
    assert len(patch.faces) == len(fill.faces)
    np.testing.assert_array_equal(np.load(write_fill(fill, tmp_path / "fill.npy")).shape, (len(fill.points), 6))
    with pytest.raises(InputError, match="must end in one of"):
        write_fill(fill, tmp_path / "fill.doc")


def test_fill_of_bad_input_is_refused(shape):
    skel, _ = _skeleton(shape)
    with pytest.raises(InputError, match="more than"):
        fill_missing(shape[:5], skel)
    with pytest.raises(InputError, match="empty"):
        fill_missing(shape, SkeletalMesh(np.empty((0, 3)), np.empty(0), np.empty((0, 2), int), np.empty((0, 3), int)))


def test_the_command_line_writes_the_fill(shape, tmp_path):
    """``--fill-missing`` writes the fill beside the skeleton; a folder input is refused."""
    keep = two_holes(shape)
    src = tmp_path / "holes.xyz"
    np.savetxt(src, shape[keep])
    out, fill = tmp_path / "holes.npz", tmp_path / "holes_fill.xyz"
    cmd = [sys.executable, "-m", "point2skeleton_addon", "skeletonize", str(src), "-o", str(out)]
    run = subprocess.run([*cmd, "--fill-missing", str(fill)], capture_output=True, text=True, cwd=ROOT)
    assert run.returncode == 0, run.stderr
    assert "partial" in run.stderr and "filled" in run.stderr
    table = np.loadtxt(fill)
    assert table.shape[1] == 6 and len(table) > 20
    assert cKDTree(shape[~keep]).query(table[:, :3])[0].max() < 0.07  # as the API's fill
    folder = subprocess.run(
        [
            sys.executable,
            "-m",
            "point2skeleton_addon",
            "skeletonize",
            str(tmp_path),
            "-o",
            str(tmp_path / "o"),
            "--fill-missing",
            str(fill),
        ],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert folder.returncode != 0 and "--fill-missing is for one input file" in folder.stderr


def test_a_lesser_planes_probe_sees_a_side_cut_and_not_an_asymmetric_part(validation, monkeypatch):
    """A lesser mirror plane is searched for a cut patch only where its probe (a subsample's
    reflections in gaps beyond the cloud) touches the cloud at boundary points: the second
    validation table with a quarter cut away, as the evaluation seeds it, passes on the plane
    across the cut (and is completed, 0.21 measured); on the first five full bare validation
    clouds of each category, the lesser planes whose probe lands in gaps show their asymmetric
    parts' images, which meet the cloud where its surface goes on: most of them (measured 33 of
    44) are not searched, and no cloud is completed."""
    import point2skeleton_addon.core.completion.complete as module

    seen: list[tuple[bool, bool]] = []
    probe = module._probe_cut

    def spy(x, tree, observed, reach, contact, planes, rim) -> bool:
        far = ~np.isfinite(np.asarray(tree.query(x, distance_upper_bound=reach)[0]))
        found = probe(x, tree, observed, reach, contact, planes, rim)
        seen.append((bool(far.mean() >= module.PROBE * module.CUT_SHARE), found))
        return found

    monkeypatch.setattr(module, "_probe_cut", spy)
    r, _ = _side_scored(validation, "table", 1)
    assert any(found for _, found in seen) and r["ratio"] < 0.35
    seen.clear()
    _assert_none_completed(validation)
    in_gaps = [found for far, found in seen if far]
    assert len(in_gaps) >= 10 and sum(in_gaps) < 0.4 * len(in_gaps), (sum(in_gaps), len(in_gaps))
