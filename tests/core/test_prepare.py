import warnings

import numpy as np
import pytest
import trimesh

from point2skeleton_addon.core.surface.prepare import (
    InputError,
    first_rows,
    prepare_points,
    sample_surface,
    stray_points,
    validate_points,
)
from tests.support.shapes import capsule_mesh, capsule_points, mesh_samples


@pytest.mark.parametrize(
    ("points", "message"),
    [
        (np.empty((0, 3)), "no points"),
        (np.zeros((3, 3)) + np.arange(3)[:, None], "at least 4"),
        (np.ones((10, 3)), "identical"),
        (np.full((10, 3), np.nan), "NaN or inf"),
        (np.zeros((10, 2)), "(M, 3)"),
        (np.zeros((2, 5, 3)), "(M, 3)"),
        ([["a", "b", "c"]], "not numeric"),
    ],
)
def test_bad_input_names_the_problem(points, message):
    with pytest.raises(InputError, match=message.replace("(", r"\(").replace(")", r"\)")):
        validate_points(points)


def test_nonfinite_rows_dropped_with_warning_or_refused():
    pts = np.random.default_rng(0).random((20, 3))
    pts[3] = np.inf
    with pytest.warns(UserWarning, match="dropped 1 of 20"):
        assert len(validate_points(pts)) == 19
    with pytest.raises(InputError, match="1 of 20 points have NaN"):
        validate_points(pts, drop_nonfinite=False)


@pytest.mark.parametrize("m", [7, 2000, 5000, 100_000])
def test_prepare_gives_k_points_in_the_normalized_frame(m):
    rng = np.random.default_rng(1)
    pts = rng.normal(size=(m, 3)) * [3, 1, 0.5] + [10, -4, 2]
    prep = prepare_points(pts, 2000, 512, seed=0)
    assert prep.points.shape == (2000, 3) and prep.points.dtype == np.float32
    assert np.abs(prep.points).max() <= 1 + 1e-6
    assert np.isclose(np.abs(prep.points).max(0).max(), 1, atol=0.05 if m > 2000 else 1e-6)
    world = prep.to_world(prep.points)
    lo, hi = pts.min(0), pts.max(0)
    assert (world >= lo - 1e-3).all() and (world <= hi + 1e-3).all()
    # Every prepared point is one of the inputs.
    if m <= 5000:
        d = np.linalg.norm(world[:50, None] - pts[None], axis=-1).min(1)
        assert d.max() < 1e-4 * np.abs(pts).max()


def test_prepare_is_deterministic_per_seed():
    pts = np.random.default_rng(2).random((30_000, 3))
    a = prepare_points(pts, 2000, 512, seed=3).points
    b = prepare_points(pts, 2000, 512, seed=3).points
    c = prepare_points(pts, 2000, 512, seed=4).points
    assert np.array_equal(a, b) and not np.array_equal(a, c)


def test_surface_sampling_is_area_weighted():
    box = trimesh.creation.box(extents=[4, 1, 1])
    pts, normals = sample_surface(box.vertices, box.faces, 20_000, seed=0)
    on_big_faces = (np.abs(np.abs(pts[:, 1]) - 0.5) < 1e-9) | (np.abs(np.abs(pts[:, 2]) - 0.5) < 1e-9)
    assert abs(on_big_faces.mean() - 16 / 18) < 0.02
    # each sample's normal is its face's outward normal: +-x on the ends, +-y/z on the sides
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-9)
    assert ((pts * normals).sum(1) > 0).all()
    on_end = np.abs(np.abs(pts[:, 0]) - 2) < 1e-9
    np.testing.assert_allclose(np.abs(normals[on_end, 0]), 1.0, atol=1e-9)


def test_normals_follow_their_points_through_preparation():
    rng = np.random.default_rng(0)
    pts = rng.normal(size=(5000, 3))
    pts /= np.linalg.norm(pts, axis=1, keepdims=True)
    normals = pts.copy()
    pts[7] = np.nan  # dropped with its normal
    normals[11] = np.nan  # unknown: the point stays, with a zero normal
    normals[12] *= 5
    with pytest.warns(UserWarning, match="dropped 1 of 5000"):
        prep = prepare_points(pts * 3 + 1, 5000, 512, normals=normals)
    assert len(prep.points) == 5000 and len(prep.normals) == 5000
    known = np.linalg.norm(prep.normals, axis=1) > 0
    assert (~known).sum() == 1  # point 11 (point 7 is replaced by a resampled copy of another)
    world = prep.to_world(prep.points) - 1
    unit = world / np.linalg.norm(world, axis=1, keepdims=True)
    np.testing.assert_allclose(prep.normals[known], unit[known], atol=1e-6)
    with pytest.raises(InputError, match="normals of shape"):
        prepare_points(pts, 2000, 512, normals=normals[:10])


def test_surface_samples_do_not_depend_on_face_order():
    """Blender triangulates n-gons in a different order from run to run; the samples (and so
    the skeleton) must not change."""
    mesh = trimesh.creation.capsule(height=1.0, radius=0.3)
    f = np.asarray(mesh.faces)
    rng = np.random.default_rng(0)
    shuffled = np.roll(f[rng.permutation(len(f))], 1, axis=1)  # other order, other first corner
    a, _ = sample_surface(mesh.vertices, f, 500, seed=3)
    b, _ = sample_surface(mesh.vertices, shuffled, 500, seed=3)
    np.testing.assert_array_equal(a, b)


def _with_floaters(points: np.ndarray, count: int, seed: int = 0) -> np.ndarray:
    """``points`` and ``count`` floaters scattered in a shell 1.5-3 diagonals from their center."""
    rng = np.random.default_rng(seed)
    center, diag = points.mean(0), np.linalg.norm(np.ptp(points, axis=0))
    d = rng.normal(size=(count, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return np.vstack([points, center + d * rng.uniform(1.5, 3.0, (count, 1)) * diag])


@pytest.mark.parametrize("m", [2000, 100_000])
def test_far_floaters_are_strays_and_are_left_out_with_a_warning(m):
    """A scan's floaters are strays; left out, the normalized frame is the clean cloud's (with
    them the capsule shrank to a fifth of it). Above the searched pool (100k points) a floater
    the stride does not reach is found outside the pool's box."""
    pts = capsule_points(m)
    noisy = _with_floaters(pts, 5)
    assert stray_points(noisy)[m:].all() and not stray_points(noisy)[:m].any()
    with pytest.warns(UserWarning, match=f"ignored 5 of {m + 5} points as strays"):
        prep = prepare_points(noisy, 2000, 512, seed=0, ignore_strays=True)
    clean = prepare_points(pts, 2000, 512, seed=0)
    assert prep.scale == pytest.approx(clean.scale) and np.allclose(prep.offset, clean.offset)
    kept = prepare_points(noisy, 2000, 512, seed=0)  # not asked to: every point stays
    assert kept.scale > 3 * clean.scale


def test_a_thin_wire_a_small_part_and_a_clean_cloud_have_no_strays():
    """What is not a floater: a wire sampled a point or two per spacing (a neighbour on each
    side), a small part of 10 points 3 diagonals away (neighbours of its own), a clean cloud
    (its preparation unchanged, without a warning)."""
    pts = capsule_points(2000)
    wire = np.column_stack([np.linspace(0.8, 3.0, 17), np.zeros(17), np.zeros(17)])  # 2 spacings apart
    part = np.array([0.0, 0.0, 5.0]) + np.random.default_rng(1).normal(size=(10, 3)) * 0.02
    assert not stray_points(np.vstack([pts, wire, part])).any()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        a = prepare_points(pts, 2000, 512, seed=0, ignore_strays=True)
    b = prepare_points(pts, 2000, 512, seed=0)
    assert np.array_equal(a.points, b.points) and a.scale == b.scale


def test_an_uneven_cloud_keeps_its_sparse_points():
    """More than 2 % lone points is an uneven cloud (a mesh's vertices where large faces meet
    small ones), not a noisy one: none is a stray."""
    pts = capsule_points(2000)
    sparse = np.column_stack([np.linspace(2, 40, 60), np.zeros(60), np.zeros(60)])  # 60 lone points, 3 %
    assert not stray_points(np.vstack([pts, sparse])).any()
    assert stray_points(np.vstack([pts, sparse[::3]])).sum() == 20  # 1 %: strays


def test_stray_normals_are_left_out_with_their_points():
    pts, normals = mesh_samples(capsule_mesh(), 2000)
    noisy = _with_floaters(pts, 3)
    with pytest.warns(UserWarning, match="ignored 3"):
        prep = prepare_points(noisy, 2000, 512, normals=np.vstack([normals, np.ones((3, 3))]), ignore_strays=True)
    assert prep.normals is not None and np.allclose(np.abs(prep.points[:, 1:]).max(), 0.25 / prep.scale, atol=0.02)
    # the normals still belong to their points: radial, outward, on the capsule's side
    side = np.abs(prep.points[:, 0]) < 0.8 / prep.scale
    radial = prep.points[side, 1:] / np.linalg.norm(prep.points[side, 1:], axis=1, keepdims=True)
    assert ((prep.normals[side, 1:] * radial).sum(1) > 0.9).all()


def test_first_rows_keeps_the_first_of_each_distinct_row():
    rng = np.random.default_rng(3)
    rows = rng.normal(size=(300, 3)).astype(np.float32)
    rows[[40, 120, 299]] = rows[7]  # three repeats of row 7
    rows[200] = rows[150]
    rows[60, 0], rows[61] = 0.0, rows[60]
    rows[61, 0] = -0.0  # -0.0 equals 0.0, as np.unique compares rows
    keep = first_rows(rows)
    assert np.array_equal(keep, np.sort(np.unique(rows, axis=0, return_index=True)[1]))
    assert len(keep) == 300 - 5 and not {40, 120, 299, 200, 61} & set(keep.tolist())
    assert np.array_equal(first_rows(rows[:0]), np.zeros(0, np.int64))
