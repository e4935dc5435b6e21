"""``skeletonize``: point cloud or mesh -> skeletal spheres -> skeletal mesh."""

from __future__ import annotations

import time
import warnings
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from .inference import load_network, model_card
from .medial import OrientedCloud, cover_gaps, inside_links, link_new_spheres, medial_refine
from .meshing import MeshingOptions, MeshTopology, build_mesh, face_edges, reestimate_radii
from .numpy_ops import farthest_point_order, nearest_distance, prior_links
from .prepare import InputError, prepare_points, sample_surface, validate_points
from .skeletal_mesh import SkeletalMesh

MIN_RADIUS = 1e-4  # in the normalized frame (longest side 2)
SURFACE_SAMPLES_PER_INPUT_POINT = 4
COVER_GAP = 0.03  # refinement adds spheres where the surface is this far (x diagonal) from every sphere
COVER_MAX_NEW = 0.25  # ... at most this fraction of the network's spheres


@contextmanager
def _timed(timings: dict | None, stage: str):
    start = time.perf_counter()
    yield
    if timings is not None:
        timings[stage] = timings.get(stage, 0.0) + 1000 * (time.perf_counter() - start)


def _as_points(data, normals, k: int, seed: int, vertices_only: bool) -> tuple[np.ndarray, np.ndarray | None]:
    """``(M, 3)`` points and their normals (or None) from points or a trimesh geometry
    (surface-sampled, with face normals, when it has faces)."""
    import trimesh

    if isinstance(data, trimesh.Trimesh):
        if len(data.faces) and not vertices_only:
            return sample_surface(data.vertices, data.faces, SURFACE_SAMPLES_PER_INPUT_POINT * k, seed=seed)
        return np.asarray(data.vertices), normals
    if isinstance(data, trimesh.PointCloud):
        return np.asarray(data.vertices), normals
    return data, normals


def skeletonize(
    data,
    *,
    normals: np.ndarray | None = None,
    refine: bool = True,
    skeletal_points: int | None = None,
    seed: int = 0,
    device: str = "cpu",
    weights: str | Path | None = None,
    vertices_only: bool = False,
    drop_nonfinite: bool = True,
    options: MeshingOptions = MeshingOptions(),
    timings: dict | None = None,
) -> SkeletalMesh:
    """Predict the skeletal mesh of a point cloud or a mesh.

    Args:
        data: ``(M, 3)`` points, a ``trimesh.Trimesh`` (area-weighted surface samples, or its
            vertices with ``vertices_only``) or a ``trimesh.PointCloud``. Any units and frame.
        normals: outward normals ``(M, 3)`` of the points, if known (a mesh's come from its faces).
        refine: with normals (``medial``): move each sphere onto the maximal inscribed ball at
            its nearest surface point, with that ball's radius (centers inside the shape, on its
            medial axis); drop the links that leave the surface; and add up to a quarter more
            spheres, linked to their neighbours, where the surface is uncovered. Without
            normals nothing is refined.
        skeletal_points: number of network spheres N' <= the model's N (default N); fewer are
            a farthest-point subset of the predicted spheres. Refinement may add up to N'/4.
        seed: seeds the subsampling; the same input and seed give the same output.
        device: torch device for the networks (the numpy backend, used where torch is absent,
            runs on the CPU; see ``inference``).
        weights: model file (default: the bundled model).
        drop_nonfinite: drop NaN/inf rows (with a warning) instead of raising.
        timings: if given, filled with per-stage milliseconds (prepare, network, graph, mesh).

    Returns:
        A ``SkeletalMesh`` in the input's frame and units.

    Raises:
        InputError (a ``ValueError``): unusable input, with the problem named.
        WeightsError: missing or corrupt model file, with the file named.
    """
    if not hasattr(data, "vertices"):  # bad points are reported before the model (and torch) loads
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # prepare_points warns about dropped points below
            validate_points(data, drop_nonfinite=drop_nonfinite)
    model = load_network(weights, device=device)
    cfg = model.config
    n_model = cfg.skeletal_points
    n = n_model if skeletal_points is None else int(skeletal_points)
    if not 1 <= n <= n_model:
        raise InputError(f"skeletal_points must be between 1 and {n_model} for this model, got {n}")

    with _timed(timings, "prepare"):
        raw, raw_normals = _as_points(data, normals, cfg.input_points, seed, vertices_only)
        prep = prepare_points(raw, cfg.input_points, cfg.levels[0].npoint, seed=seed, drop_nonfinite=drop_nonfinite,
                              normals=raw_normals if refine else None)

    with _timed(timings, "network"):
        pred = model.predict(prep.points)
        if n < n_model:
            keep = farthest_point_order(pred.centers, n)
            pred.weights = pred.weights[:, keep]
            pred.centers = pred.centers[keep]
            closest, _ = nearest_distance(pred.context_xyz, pred.centers)
            pred.radii = pred.weights.T @ closest.astype(np.float32)

    with _timed(timings, "graph"):
        existing = prior_links(pred.centers, prep.points)
        features = np.concatenate([pred.centers, pred.radii[:, None], pred.weights.T @ pred.context_features], 1)
        prob = 0.5 + 0.5 * np.tanh(0.5 * model.link_logits(features, existing))  # sigmoid, without overflow

    centers = pred.centers.astype(np.float64)
    refined = prep.normals is not None
    if refined:
        with _timed(timings, "refine"):
            cloud = OrientedCloud.from_arrays(prep.points, prep.normals)
            medial = medial_refine(centers, cloud)
            centers = medial.centers

    with _timed(timings, "mesh"):
        weights_np = pred.weights.astype(np.float64)
        context = pred.context_xyz.astype(np.float64)
        topo = build_mesh(existing, prob, centers, pred.radii, prep.points.astype(np.float64), options)
    if refined:
        with _timed(timings, "refine"):
            edges, faces = inside_links(centers, topo.edges, topo.faces, cloud)
            topo = MeshTopology(faces=faces, edges=edges)
    with _timed(timings, "mesh"):
        radii = reestimate_radii(weights_np, context, centers, topo.edges, topo.faces)
        if refined:  # a moved sphere is its inscribed ball
            radii = np.where(medial.moved, medial.depth, radii)
        radii = np.maximum(radii, MIN_RADIUS)
    if refined:
        with _timed(timings, "refine"):
            most = max(1, int(COVER_MAX_NEW * len(centers)))
            add_c, add_r = cover_gaps(centers, radii, cloud, COVER_GAP * cloud.diag, most)
            if len(add_c):
                first = len(centers)
                centers, radii = np.vstack([centers, add_c]), np.concatenate([radii, np.maximum(add_r, MIN_RADIUS)])
                links = np.vstack([topo.edges.reshape(-1, 2), face_edges(topo.faces)])
                added = link_new_spheres(centers, radii, first, cloud, links)
                topo = MeshTopology(faces=topo.faces, edges=np.vstack([topo.edges.reshape(-1, 2), added]))

    return SkeletalMesh(
        centers=prep.to_world(centers),
        radii=(radii * prep.scale).astype(np.float32),
        edges=topo.edges,
        faces=topo.faces,
    )


def model_info(weights: str | Path | None = None) -> dict:
    """Name, training data and size of the model, for display and provenance (read from the
    file without building the networks or importing torch)."""
    config, meta = model_card(weights)
    return {
        "name": meta.get("name", config.name),
        "data": meta.get("data", "unknown"),
        "skeletal_points": config.skeletal_points,
        "input_points": config.input_points,
    }
