"""Partial scans through thin parts and about a part that straddles the mirror plane (Fill
Missing): a window through a thin plate bridged on each face, two thin edges across open space
left apart, and ShapeNet validation shapes whose mirror plane a fuselage or a pole straddles."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy.spatial import cKDTree  # pyright: ignore[reportAttributeAccessIssue]

from point2skeleton_addon.core.completion import complete as completion
from point2skeleton_addon.core.completion.bridges import rim_bridges
from point2skeleton_addon.core.geometry.neighbours import Neighbours
from point2skeleton_addon.core.surface.occlusion import Occlusion
from tools import shapenet
from tools.evaluate_completion import evaluate


@pytest.fixture(scope="module")
def validation():
    if not shapenet.DEFAULT_DATA.is_file():
        pytest.skip(f"needs the ShapeNet data file {shapenet.DEFAULT_DATA}")
    return shapenet.load(shapenet.DEFAULT_DATA, "val")


def _scored(validation, kind: str, category: str, which: int) -> tuple[dict, dict]:
    """``evaluate``'s scores of the ``which``-th validation shape of ``category`` with region
    ``kind`` removed, bare, with the completion and without it."""
    i = int(np.flatnonzero(validation.categories == category)[which])
    p = validation.points[i].astype(np.float64)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return evaluate(p, kind, i, 4000), evaluate(p, kind, i, 4000, complete=False)


def _window_plate(n: int = 5000, seed: int = 3, strip: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A thin square plate (2 x 2, 0.02 thick, both faces sampled, normals given) with a round
    window of radius 0.3 through both faces at its middle (with ``strip``, a strip 0.3 wide
    across it instead): the kept points ``(K, 3)``, their normals ``(K, 3)`` and the removed
    points ``(R, 3)``."""
    rng = np.random.default_rng(seed)
    xy = rng.uniform(-1, 1, (n, 2))
    side = np.where(np.arange(n) % 2 == 0, 1.0, -1.0)
    p = np.column_stack([xy, 0.01 * side])
    normals = np.column_stack([np.zeros((n, 2)), side])
    keep = np.abs(xy[:, 0]) > 0.15 if strip else np.linalg.norm(xy, axis=1) > 0.3
    return p[keep], normals[keep], p[~keep]


def test_a_window_through_a_thin_plate_is_bridged_on_both_faces():
    """A round window through a thin plate (both faces removed, the plate thinner than a
    spacing): its rim is a thin part's, the other face a thickness away, yet it opens towards
    the middle from all around, so each face is bridged across it on its own plane (within
    0.005 of it: the bridges of one face keep its normal) and the window is covered (the removed
    points within 0.08 of a sample: most of them)."""
    p, n, removed = _window_plate()
    near = Neighbours.of(p)
    spacing = float(np.median(near.tree.query(p, k=2)[0][:, 1]))
    reach = max(spacing, 0.02 * float(np.linalg.norm(np.ptp(p, axis=0))))
    x, m = rim_bridges(p, n, near, spacing, reach, Occlusion.of(p, spacing))
    assert len(x) > 50
    assert np.abs(np.abs(x[:, 2]) - 0.01).max() < 0.005  # on the faces, not across the plate's thickness
    assert (np.sign(x[:, 2]) == np.sign(m[:, 2])).all()  # each face's bridges face as that face does
    assert np.linalg.norm(x[:, :2], axis=1).max() < 0.35  # in the window
    assert (cKDTree(x).query(removed)[0] < 0.08).mean() > 0.6


def test_two_thin_edges_facing_across_open_space_are_not_bridged():
    """Two thin plates side by side, their edges facing each other across a gap of 0.3 (a wing's
    trailing edge and the tail's leading edge, a chair's slats): the rims open along one line,
    not from all around, so nothing is bridged."""
    p, n, _ = _window_plate(strip=True)
    near = Neighbours.of(p)
    spacing = float(np.median(near.tree.query(p, k=2)[0][:, 1]))
    reach = max(spacing, 0.02 * float(np.linalg.norm(np.ptp(p, axis=0))))
    x, _ = rim_bridges(p, n, near, spacing, reach, Occlusion.of(p, spacing))
    assert not len(x)


def test_a_mirror_plane_through_a_fuselage_is_found(validation):
    """The second validation airplane with three ball holes, bare, as the evaluation seeds it:
    its fuselage straddles the mirror plane, facing along it, and is no sheet in that plane, so
    the plane is found and the holes are completed from the mirror image (the ratio measured
    0.27, from 1.18), the envelope staying within 0.012 of the diagonal of the full shape."""
    r, off = _scored(validation, "holes", "airplane", 1)
    assert r["ratio"] < 0.45 < 1.0 < off["ratio"]
    assert r["env_full"] < 0.012


def test_a_lamps_side_cut_is_completed_across_its_pole(validation):
    """A quarter of the second validation lamp cut away, bare, as the evaluation seeds it: the
    pole straddles its mirror planes without hiding them, and the cut side is completed from
    them (the ratio measured 0.19, from 1.08), the envelope within 0.01 of the full shape."""
    r, off = _scored(validation, "side", "lamp", 1)
    assert r["ratio"] < 0.4 < 1.0 < off["ratio"]
    assert r["env_full"] < 0.01


def test_holes_through_a_seat_on_its_mirror_plane_are_bridged(validation):
    """The second validation chair with three ball holes, bare, as the evaluation seeds it: two
    of them cut through the seat where the mirror plane crosses it, so no mirror image shows
    them; their rims are a thin plate's, their few bridges linked along the rim open all round,
    and both are bridged (the holes' own ratios measured 0.75 and 0.54, from 1.10 and 1.02), the
    envelope within 0.02 of the diagonal of the full shape."""
    r, _ = _scored(validation, "holes", "chair", 1)
    assert len(r["holes"]) == 2
    assert max(r["holes"]) < 0.85
    assert r["env_full"] < 0.02


def test_a_barrels_axial_plane_is_not_the_rifles_mirror_plane(validation, monkeypatch):
    """The first validation rifle with three ball holes, bare, as the evaluation seeds it: a
    horizontal plane through its barrel and stock maps them onto themselves (a quarter of the
    points lie within a spacing of it, facing along it), but those points land on themselves
    and are not scored, so the rifle's true mirror plane, across its width (z), comes first
    (measured 0.61 against the barrel's plane 0.58; 0.625 against 0.633 when they were scored)."""
    found: list[list[tuple[np.ndarray, float, float]]] = []
    planes = completion.mirror_planes

    def recorded(*args, **kwargs):
        found.append(planes(*args, **kwargs))
        return found[-1]

    monkeypatch.setattr(completion, "mirror_planes", recorded)
    i = int(np.flatnonzero(validation.categories == "rifle")[0])
    p = validation.points[i].astype(np.float64)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        evaluate(p, "holes", i, 4000)
    best = found[0]  # the partial cloud's planes, best first
    assert len(best) >= 2
    assert abs(best[0][0][2]) > 0.95  # across the rifle's width
    assert all(abs(d[1]) < 0.95 or score < best[0][2] for d, _, score in best)
