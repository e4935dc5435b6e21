"""``segment``: the structural decomposition of a shape by its skeletal mesh (the paper's first
use): parts cut at the skeleton's dimension changes and non-manifold junctions, carried to every
input point, or to every face and vertex of a mesh."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from ..errors import InputError
from ..options import SkeletonizeOptions
from ..skeleton.skeletal_mesh import SkeletalMesh
from ..timing import timed
from .boundaries import grown_labels, merge_open, typical
from .options import SegmentOptions
from .pieces import CURVE, Decomposition, decompose
from .surface import (
    MAX_COST,
    NEIGHBOURS,
    NORMAL_NEIGHBOURS,
    absorb_islands,
    cloud_graph,
    cloud_normals,
    merge_explained,
    mesh_graph,
    nearest,
    power_cells,
    power_sphere,
    vertex_labels,
    vote,
)
from .tubes import THICKER, median_radius


@dataclass(frozen=True)
class Parts:
    """A shape's parts: ``skeleton_labels`` ``(N,)`` int64 per skeletal vertex, ``kinds`` (P,)
    ("curve", "sheet" or "blob") with parts numbered 0..P-1 by the surface they carry, largest
    first; for a point input ``point_labels`` ``(M,)`` int64 (every point); for a mesh
    ``face_labels`` ``(F,)`` and ``vertex_labels`` ``(V,)`` int64. ``skeleton``: the skeletal mesh."""

    skeleton: SkeletalMesh
    skeleton_labels: np.ndarray
    kinds: tuple[str, ...]
    point_labels: np.ndarray | None = None
    face_labels: np.ndarray | None = None
    vertex_labels: np.ndarray | None = None

    @property
    def count(self) -> int:
        return len(self.kinds)

    def arrays(self) -> dict[str, np.ndarray]:
        """The labels by the names of the ``.npz`` file: ``skeleton_labels``, ``part_kinds`` (str),
        and ``point_labels`` or ``face_labels`` and ``vertex_labels``."""
        out = {"skeleton_labels": self.skeleton_labels, "part_kinds": np.array(self.kinds, dtype=str)}
        for name in ("point_labels", "face_labels", "vertex_labels"):
            value = getattr(self, name)
            if value is not None:
                out[name] = value
        return out

    def save(self, path: str | Path) -> Path:
        """Write the labels (``arrays``) as ``.npz``; ``InputError`` for another suffix."""
        path = Path(path)
        if path.suffix.lower() != ".npz":
            raise InputError(f"parts are written as .npz, not '{path.suffix}'")
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez(path, **self.arrays())
        return path


PROBES = 4000  # a mesh's surface samples on which parts are found to explain each other
EXPLAINED = 1.0  # a part whose surface another's spheres reach within this cost (times min_protrusion) joins it


def _costs(sites: np.ndarray, skel: SkeletalMesh, parts: Decomposition) -> tuple[np.ndarray, np.ndarray]:
    """Each part's cost at each site ``(M, P)`` (``power_cells``), and the same from the part's
    spheres of its own thickness only (``reach``: a limb's spheres run on deep into a torso,
    ``THICKER`` times the limb's median radius, do not make the limb reach the torso's surface)."""
    r = np.asarray(skel.radii, np.float64)
    p = len(parts.kinds)
    thick = r > THICKER * median_radius(r, parts.labels, p)[parts.labels]
    split = np.where(thick, p + parts.labels, parts.labels)
    used, column = np.unique(split, return_inverse=True)
    _, both = power_cells(sites, skel.centers, r, column.reshape(-1).astype(np.int64))
    big = np.float32(MAX_COST)
    reach = np.full((len(sites), p), big, np.float32)
    extra = np.full((len(sites), p), big, np.float32)
    low = used < p
    reach[:, used[low]] = both[:, low]
    extra[:, used[~low] - p] = both[:, ~low]
    return np.minimum(reach, extra), reach


def _merged_on(
    samples: np.ndarray,
    sphere: np.ndarray | None,
    skeleton: SkeletalMesh,
    parts: Decomposition,
    mass: np.ndarray,
    options: SegmentOptions,
    creases: bool,
) -> tuple[Decomposition, np.ndarray]:
    """``parts`` merged where, on the surface samples ``samples`` ``(S, 3)``, one part's spheres
    explain another's surface (``merge_explained``) and, when ``creases`` (a bare cloud's) and
    with smoothing, where two parts' boundary crosses no crease (``merge_open``), and the
    samples' labels ``(S,)`` int64.

    ``sphere``: ``(S,)`` each sample's power cell (None: found); ``mass``: ``(N,)`` the surface
    each sphere carries. A mesh's creases are not read so: separately modelled pieces of it (a
    table of five boxes, each leg's top face against the top's) touch back to back and read as
    flat where they meet."""
    cost, reach = _costs(samples, skeleton, parts)
    ones = np.ones(len(samples))
    merged, cost = merge_explained(cost, reach, ones, EXPLAINED * options.min_protrusion())
    if len(cost[0]) < len(parts.kinds):
        parts = _merged(parts, merged, mass)
    if not options.smoothing or not creases:
        return parts, cost.argmin(1).astype(np.int64)
    if sphere is None:
        sphere = power_sphere(samples, skeleton.centers, skeleton.radii)
    near = nearest(samples, max(NORMAL_NEIGHBOURS, NEIGHBOURS + 1))
    graph = cloud_graph(samples, cloud_normals(samples, samples - skeleton.centers[sphere], near), near)
    curve = np.array([k == CURVE for k in parts.kinds])
    label, merged, cost = merge_open(cost, samples, graph, skeleton, parts.labels, sphere, ones, curve)
    if len(cost[0]) < len(parts.kinds):
        parts = _merged(parts, merged, mass)
    return parts, absorb_islands(vote(label, graph[0], options.smoothing), graph[0], ones)


SLAB = 3.0  # a sheet's spheres thicker than this many times its median radius are a body the sheet runs from
SLAB_RATIO = 5.0  # ... when their median radius is this many times the rest's (a thin wing on a thick fuselage)
BODY = 0.1  # ... and they carry at least this share of the surface (a body, not a sheet's thick rim)


def _thick_split(skel: SkeletalMesh, parts: Decomposition, mass: np.ndarray, min_share: float) -> Decomposition:
    """``parts`` with each sheet part's thick spheres (over ``SLAB`` times its median radius, the
    largest connected run of them over the skeleton) a curve part of their own, where both that
    run and the rest carry at least ``min_share`` of the surface: a wing's thin sheet blended into
    a thick fuselage whose skeleton the sheet runs through."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    r = np.asarray(skel.radii, np.float64)
    label = parts.labels.copy()
    kinds = list(parts.kinds)
    pairs = skel.all_edges()
    total = float(mass.sum())
    for part in [i for i, k in enumerate(parts.kinds) if k != CURVE]:  # one per part (a few dozen at most)
        mine = label == part
        thick = mine & (r > SLAB * np.median(r[mine]))
        both = thick[pairs[:, 0]] & thick[pairs[:, 1]]
        n = len(r)
        _, comp = connected_components(
            coo_matrix((np.ones(int(both.sum())), (pairs[both, 0], pairs[both, 1])), shape=(n, n)), directed=False
        )
        if not thick.any():
            continue
        carried = np.bincount(comp[thick], weights=mass[thick])
        run = thick & (comp == int(np.argmax(carried)))
        if mass[run].sum() < BODY * total or mass[mine & ~run].sum() < min_share * total:
            continue
        if np.median(r[run]) < SLAB_RATIO * np.median(r[mine & ~run]):
            continue
        label[run] = len(kinds)
        kinds.append(CURVE)
    return Decomposition(label, tuple(kinds))


def _merged(parts: Decomposition, merged: np.ndarray, mass: np.ndarray) -> Decomposition:
    """``parts`` with part ``i`` renumbered ``merged[i]``; a merged part's kind is that of the
    part in it carrying most of the surface."""
    label = merged[parts.labels]
    q = int(merged.max()) + 1
    carried = np.bincount(parts.labels, weights=mass, minlength=len(parts.kinds))
    kinds = []
    for i in range(q):  # one per part (a few dozen at most)
        members = np.flatnonzero(merged == i)
        kinds.append(parts.kinds[int(members[np.argmax(carried[members])])])
    return Decomposition(label, tuple(kinds))


def _surface(data) -> tuple[np.ndarray, trimesh.Trimesh | None]:
    """The input's points ``(M, 3)`` float64 and its mesh (None for points); ``InputError`` for
    anything else or non-finite coordinates."""
    if isinstance(data, trimesh.Trimesh) and len(data.faces):
        points, mesh = np.asarray(data.vertices, np.float64), data
    elif isinstance(data, trimesh.Trimesh | trimesh.PointCloud):
        points, mesh = np.asarray(data.vertices, np.float64), None
    else:
        try:
            points, mesh = np.asarray(data, np.float64), None
        except (TypeError, ValueError):
            raise InputError(f"cannot segment a {type(data).__name__}: give (M, 3) points or a mesh") from None
    if points.ndim != 2 or points.shape[1] != 3 or not len(points):
        raise InputError(f"points must be an (M, 3) array with M > 0, got shape {points.shape}")
    bad = int((~np.isfinite(points).all(1)).sum())
    if bad:
        raise InputError(f"{bad} of the {len(points)} points have NaN or infinite coordinates")
    return points, mesh


def segment(
    data,
    skeleton: SkeletalMesh | None = None,
    options: SegmentOptions = SegmentOptions(),
    skeleton_options: SkeletonizeOptions = SkeletonizeOptions(),
    *,
    normals: np.ndarray | None = None,
    model_file: str | Path | None = None,
    timings: dict[str, float] | None = None,
) -> Parts:
    """The parts of a point cloud or a mesh.

    Args:
        data: ``(M, 3)`` points, a ``trimesh.PointCloud`` or a ``trimesh.Trimesh`` (its faces and
            vertices are labelled), in any units and frame.
        skeleton: its skeletal mesh, in the same frame; None: ``skeletonize`` with
            ``skeleton_options`` (and ``normals``, ``model_file``) first.
        options: granularity, smoothing rounds and the skeleton's crease angle.
        timings: if given, filled with milliseconds (skeletonize, parts, surface).

    Returns:
        ``Parts``: every input point (strays included), or every face and vertex, labelled.

    Raises:
        InputError: unusable input (no points, non-finite coordinates, an empty skeleton).
    """
    points, mesh = _surface(data)
    if skeleton is None:
        from ..engine import skeletonize

        with timed(timings, "skeletonize"):
            skeleton = skeletonize(data, normals, skeleton_options, model_file=model_file)
    if skeleton.num_vertices == 0:
        raise InputError("the skeletal mesh has no spheres to segment by")
    with timed(timings, "surface"):
        if mesh is not None:
            faces = np.asarray(mesh.faces, np.int64)
            sites, weight = np.asarray(mesh.triangles_center, np.float64), np.asarray(mesh.area_faces, np.float64)
        else:
            sites, weight = points, np.ones(len(points))
        sphere = power_sphere(sites, skeleton.centers, skeleton.radii)
        mass = np.bincount(sphere, weights=weight, minlength=skeleton.num_vertices)
    with timed(timings, "parts"):
        parts = decompose(skeleton, mass, options.min_share(), options.crease_angle, options.min_protrusion())
        parts = _thick_split(skeleton, parts, mass, options.min_share())
    with timed(timings, "surface"):
        if mesh is None:
            parts, label = _merged_on(points, sphere, skeleton, parts, mass, options, creases=True)
            return Parts(skeleton, parts.labels, parts.kinds, point_labels=label)
        # which parts explain each other is judged on the surface's samples: a mesh's face centers are not
        # samples (a coarse cylinder's side is a few long faces that every part's spheres reach)
        probes = np.asarray(trimesh.sample.sample_surface(mesh, PROBES, seed=0)[0], np.float64)
        parts = _merged_on(probes, None, skeleton, parts, mass, options, creases=False)[0]
        cost = _costs(sites, skeleton, parts)[0]
        if options.smoothing:
            graph = mesh_graph(mesh)
            fit = typical(skeleton, parts.labels, sphere, len(parts.kinds))
            label = vote(grown_labels(cost, fit, sites, graph[1], weight, keep_stray=True), graph[0], options.smoothing)
            label = absorb_islands(label, graph[0], weight)
        else:
            label = cost.argmin(1).astype(np.int64)
    verts = vertex_labels(faces, label, weight, len(points), len(parts.kinds))
    return Parts(skeleton, parts.labels, parts.kinds, face_labels=label, vertex_labels=verts)


def part_colors(count: int) -> np.ndarray:
    """``(count, 4)`` uint8 RGBA colours, distinct for neighbouring labels (golden-ratio hues)."""
    import colorsys

    hues = (np.arange(count) * 0.61803398875) % 1.0
    rgb = np.array([colorsys.hsv_to_rgb(h, 0.65, 0.95) for h in hues.tolist()]).reshape(-1, 3)
    return np.column_stack([np.round(rgb * 255), np.full(count, 255)]).astype(np.uint8)


def write_colored(data, parts: Parts, path: str | Path) -> Path:
    """Write the input coloured by part as ``.ply``: a mesh with face colours, or points with
    vertex colours. ``InputError`` for another suffix."""
    path = Path(path)
    if path.suffix.lower() != ".ply":
        raise InputError(f"the coloured parts are written as .ply, not '{path.suffix}'")
    colors = part_colors(parts.count)
    points, mesh = _surface(data)
    if mesh is not None and parts.face_labels is not None:
        out = trimesh.Trimesh(points, np.asarray(mesh.faces), process=False)
        out.visual.face_colors = colors[parts.face_labels]  # pyright: ignore[reportOptionalMemberAccess, reportAttributeAccessIssue]  # pyright: ignore[reportAttributeAccessIssue]
        out.export(path)
    else:
        labels = parts.point_labels if parts.point_labels is not None else np.zeros(len(points), np.int64)
        trimesh.PointCloud(points, colors=colors[labels]).export(path)
    return path
