"""The fill: the completed surface where the input had none, as points and as a mesh patch.

The skeleton of a partial scan closes its gaps (``complete``, ``spans``), so its watertight
envelope is a surface across them. The fill is the part of that envelope near the samples that
``complete`` adds to the input or the balls of the spheres that lie in a gap (a curve continued
across a hole) (within ``COMPLETED_REACH`` spacings: where the skeleton was completed),
farther than ``FILL_GAP`` of the
input's point spacings from every input point and seen past the input's points from outside
(``occlusion``: where the envelope lies under the input's surface, it is the input's inside, not
a gap), and facing open space (the ray along a face's normal passes no input point: where a gap
was not closed, the envelope's side seen through it faces the input's far wall): the faces all
of whose corners lie so, in
connected patches of at least ``MIN_FACES`` faces (a speck of envelope beside a sharp corner is
not a missing region), and points sampled on those patches at the input's own density, each
again that far from the input, with the faces' outward normals. Merged with the scan, the points
make it whole; on a full cloud the fill is empty.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..geometry.neighbours import SPACING_RANK, Neighbours
from ..geometry.point_ops import farthest_point_order
from ..options import SkeletonizeOptions
from ..skeleton.skeletal_mesh import SkeletalMesh
from ..surface.cloud import OrientedCloud
from ..surface.occlusion import Occlusion
from ..surface.orient import orient_normals
from ..surface.prepare import sample_surface, validate_points
from .complete import PartialInputWarning, complete

FILL_GAP = 1.0  # input point spacings (the distance to the 8th nearest point): nearer than this is not missing
RAY_STEPS = 48  # depths along a fill face's normal at which the ray is tested for input points
RAY_HIT = 0.5  # input point spacings: a ray passing an input point this near is stopped
MIN_FACES = 8  # a patch of fewer faces is not filled
COMPLETION_POINTS = 2000  # input points read to find where the completion adds samples (as the refinement reads)
COMPLETED_REACH = 3.0  # input point spacings: a fill face is this near a sample the completion added
GAP_SPHERES = 4  # nearest spheres in gaps read for a fill face
MESH_SAMPLES = 8000  # a mesh input is read as this many surface samples


@dataclass(frozen=True)
class Fill:
    """The completed surface where the input had none, in the input's frame and units: points
    ``(F, 3)`` float64 with outward unit ``normals`` ``(F, 3)``, and the mesh patch ``vertices``
    ``(V, 3)`` float64, ``faces`` ``(T, 3)`` int64 (outward wound). Empty arrays when nothing is
    missing."""

    points: np.ndarray
    normals: np.ndarray
    vertices: np.ndarray
    faces: np.ndarray

    @property
    def empty(self) -> bool:
        """Whether nothing was filled."""
        return not len(self.faces)


def _input_points(data, seed: int) -> tuple[np.ndarray, np.ndarray | None]:
    """``(M, 3)`` float64 points of ``data`` and their normals where known: a point array, a
    ``trimesh.PointCloud``'s vertices or a ``trimesh.Trimesh``'s surface samples with its face
    normals (its vertices when it has no faces)."""
    import trimesh

    if isinstance(data, trimesh.Trimesh) and len(data.faces):
        return sample_surface(np.asarray(data.vertices), np.asarray(data.faces), MESH_SAMPLES, seed=seed)
    if isinstance(data, trimesh.Trimesh | trimesh.PointCloud):
        data = np.asarray(data.vertices)
    return np.asarray(validate_points(np.asarray(data, np.float64)), np.float64), None


def completed_samples(points: np.ndarray, normals: np.ndarray | None) -> np.ndarray:
    """The samples ``(A, 3)`` that ``complete`` adds to the input ``(M, 3)`` (``normals`` ``(M, 3)``
    where known, else estimated and oriented as for the refinement), read on ``COMPLETION_POINTS``
    of its points in farthest-point order; none for a full input."""
    sub = farthest_point_order(points, min(COMPLETION_POINTS, len(points)))
    p = points[sub]
    near = Neighbours.of(p)
    estimated = normals is None
    n = orient_normals(p, near).normals if normals is None else normals[sub]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PartialInputWarning)  # the skeleton's run warned already
        done = complete(OrientedCloud.from_arrays(p, n, near, estimated=estimated))
    return done.added if done is not None else np.empty((0, 3))


def _completed(
    x: np.ndarray, points: np.ndarray, normals: np.ndarray | None, skel: SkeletalMesh, near: Neighbours, spacing: float
) -> np.ndarray:
    """``(X,)`` bool: the places ``x`` ``(X, 3)`` where the skeleton of the input ``points``
    ``(M, 3)`` (``normals`` where known; searched by ``near``, of median ``spacing``) was
    completed: within ``COMPLETED_REACH`` spacings of a sample that ``complete`` adds
    (``completed_samples``), or of the ball of a sphere that lies in a gap (farther than
    ``FILL_GAP`` spacings beyond its radius from every input point: a curve continued across a
    hole, ``spans.span_gaps``; a refined sphere touches the input)."""
    from scipy.spatial import cKDTree  # pyright: ignore[reportAttributeAccessIssue]

    reach = COMPLETED_REACH * spacing
    done = np.zeros(len(x), dtype=bool)
    c, r = skel.centers.astype(np.float64), skel.radii.astype(np.float64)
    gap = np.asarray(near.tree.query(c)[0]) - r > FILL_GAP * spacing
    if gap.any():
        k = min(GAP_SPHERES, int(gap.sum()))
        dist, j = cKDTree(c[gap]).query(x, k=k)
        dist, j = np.asarray(dist).reshape(len(x), k), np.asarray(j).reshape(len(x), k)
        done |= (dist < r[gap][j] + reach).any(1)
    added = completed_samples(points, normals)
    if len(added):
        done |= np.asarray(cKDTree(added).query(x)[0]) < reach
    return done


def _components(faces: np.ndarray, count: int) -> np.ndarray:
    """The connected patch ``(T,)`` of each of ``faces`` ``(T, 3)`` (over shared vertices, of ``count``)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    t = len(faces)
    rows = np.repeat(np.arange(t), 3)
    incidence = coo_matrix((np.ones(3 * t), (rows, faces.ravel())), shape=(t, count)).tocsr()
    _, labels = connected_components(incidence @ incidence.T, directed=False)
    return labels


def _escapes(x: np.ndarray, direction: np.ndarray, near: Neighbours, spacing: float) -> np.ndarray:
    """``(X,)`` bool: the rays from ``x`` ``(X, 3)`` along ``direction`` ``(X, 3)`` that pass no input
    point (``near``'s) within ``RAY_HIT`` spacings, sampled at ``RAY_STEPS`` depths from one
    spacing to the points' diagonal."""
    d = direction / np.maximum(np.linalg.norm(direction, axis=1, keepdims=True), 1e-30)
    depth = np.geomspace(spacing, max(float(np.linalg.norm(np.ptp(near.points, axis=0))), 2 * spacing), RAY_STEPS)
    probe = x[:, None] + depth[None, :, None] * d[:, None]
    hit = np.asarray(near.tree.query(probe.reshape(-1, 3), distance_upper_bound=RAY_HIT * spacing)[0])
    return ~np.isfinite(hit).reshape(len(x), -1).any(1)


def fill_missing(data, skel: SkeletalMesh, options: SkeletonizeOptions = SkeletonizeOptions()) -> Fill:
    """The ``Fill`` of an input where its skeleton's envelope covers what the input lacks.

    Args:
        data: the input the skeleton was made from: ``(M, 3)`` points, a ``trimesh.Trimesh`` or a
            ``trimesh.PointCloud``, in the skeleton's frame and units.
        skel: its skeletal mesh (``skeletonize``).
        options: the envelope's resolution and edge fraction are read (the fill is always cut from
            the watertight envelope); ``seed`` seeds the samples.

    Raises:
        InputError: the input has fewer than ``SPACING_RANK + 1`` finite points or the skeleton
            is empty (``envelope.envelope``).
    """
    from ..envelope.build import envelope

    points, given = _input_points(data, options.seed)
    if len(points) <= SPACING_RANK:
        raise InputError(f"the input needs more than {SPACING_RANK} points to find where it is missing")
    near = Neighbours.of(points, SPACING_RANK + 1)
    spacing = float(np.median(near.distance[:, -1]))
    env = envelope(skel, **{**options.envelope_arguments(), "watertight": True})
    v, f = np.asarray(env.vertices, np.float64), np.asarray(env.faces, np.int64)
    reach = FILL_GAP * spacing
    far = np.asarray(near.tree.query(v)[0]) > reach
    far[far] = Occlusion.of(points, spacing).seen(v[far]) > 0  # hidden: under the input's surface, not in a gap
    faces = f[far[f].all(1)]
    if len(faces):  # where the skeleton was completed: elsewhere an envelope far from the input is its own error
        faces = faces[_completed(v[faces].mean(1), points, given, skel, near, spacing)]
    if len(faces):  # facing open space: the inner side of a wrapped gap faces the input's far wall
        tri = v[faces]
        normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        faces = faces[_escapes(tri.mean(1), normal, near, spacing)]
    if len(faces):
        labels = _components(faces, len(v))
        sizes = np.bincount(labels)
        faces = faces[sizes[labels] >= MIN_FACES]
    if not len(faces):
        none = np.empty((0, 3))
        return Fill(none, none, none, np.empty((0, 3), np.int64))
    used, faces = np.unique(faces, return_inverse=True)
    vertices, faces = v[used], faces.reshape(-1, 3)
    tri = vertices[faces]
    area = float((np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1) / 2).sum())
    count = max(1, round(area / (np.pi * spacing**2 / SPACING_RANK)))  # the input's area per point
    samples, normals = sample_surface(vertices, faces, count, seed=options.seed)
    keep = np.asarray(near.tree.query(samples)[0]) > reach
    return Fill(samples[keep], normals[keep], vertices, faces)


POINT_FORMATS = (".xyz", ".txt", ".csv", ".npy")  # the fill's points with their normals (x y z nx ny nz)
MESH_FORMATS = (".ply", ".obj", ".stl")  # the fill's mesh patch


def write_fill(fill: Fill, path: str | Path) -> Path:
    """Write ``fill`` to ``path``: its points and normals, six columns, for a point table
    (``POINT_FORMATS``; ``.npy``: an ``(F, 6)`` array), its mesh patch for a mesh file
    (``MESH_FORMATS``); an empty fill writes an empty file of that kind. Raises ``InputError``
    for another suffix."""
    import trimesh

    path = Path(path)
    suffix = path.suffix.lower()
    table = np.hstack([fill.points, fill.normals]).reshape(-1, 6)
    if suffix == ".npy":
        np.save(path, table)
    elif suffix in POINT_FORMATS:
        np.savetxt(path, table, fmt="%.7g", delimiter="," if suffix == ".csv" else " ")
    elif suffix in MESH_FORMATS:
        trimesh.Trimesh(fill.vertices, fill.faces, process=False).export(path)
    else:
        kinds = ", ".join(POINT_FORMATS + MESH_FORMATS)
        raise InputError(f"the fill '{path}' must end in one of {kinds} (points: a table; the patch: a mesh)")
    return path
