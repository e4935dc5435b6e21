"""``skeletonize``: point cloud or mesh -> skeletal spheres -> skeletal mesh."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from .medial import OrientedCloud, RefineOptions, refine
from .meshing import MeshingOptions, NetworkLinks
from .net.graph import initial_graph
from .net.model import Point2Skeleton, SkeletalPrediction, node_features
from .net.ops import farthest_point_order, nearest_distance, sphere_radii
from .net.weights import load_model
from .options import SkeletonizeOptions
from .prepare import PreparedInput, prepare_points, sample_surface
from .skeletal_mesh import SkeletalMesh
from .timing import timed

SURFACE_SAMPLES_PER_INPUT_POINT = 4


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


def _predict(model: Point2Skeleton, points: torch.Tensor, n: int) -> SkeletalPrediction:
    """The network's spheres for ``points`` ``(1, K, 3)``; for ``n`` below the model's N, a
    farthest-point subset of them, with their radii taken over the subset."""
    pred = model.points(points)
    if n < model.config.skeletal_points:
        keep = farthest_point_order(pred.centers, n)[0]
        pred.combination = pred.combination[:, :, keep]
        pred.centers = pred.centers[:, keep]
        closest, _ = nearest_distance(pred.context_xyz, pred.centers)
        pred.radii = sphere_radii(pred.combination, closest)
    return pred


def _links(
    model: Point2Skeleton, pred: SkeletalPrediction, prep: PreparedInput, points: torch.Tensor, meshing: MeshingOptions
) -> NetworkLinks:
    """The initial graph and the GAE's link probabilities, as numpy, ready for meshing."""
    graph = initial_graph(pred.centers, points)
    prob = torch.sigmoid(model.gae(node_features(pred), graph.existing.float()))
    return NetworkLinks(
        existing=graph.existing[0].cpu().numpy(),
        link_prob=prob[0].cpu().numpy(),
        points=prep.points.astype(np.float64),
        combination=pred.combination[0].cpu().numpy().astype(np.float64),
        context_xyz=pred.context_xyz[0].cpu().numpy().astype(np.float64),
        options=meshing,
    )


def skeletonize(
    data,
    normals: np.ndarray | None = None,
    options: SkeletonizeOptions = SkeletonizeOptions(),
    *,
    device: str = "cpu",
    model_file: str | Path | None = None,
    drop_nonfinite: bool = True,
    meshing: MeshingOptions = MeshingOptions(),
    refinement: RefineOptions = RefineOptions(),
    timings: dict[str, float] | None = None,
) -> SkeletalMesh:
    """Predict the skeletal mesh of a point cloud or a mesh.

    Args:
        data: ``(M, 3)`` points, a ``trimesh.Trimesh`` (area-weighted surface samples, or its
            vertices with ``options.vertices_only``) or a ``trimesh.PointCloud``. Any units and frame.
        normals: outward normals ``(M, 3)`` of the points, if known (a mesh's come from its faces).
            With normals and ``options.refine``, the medial refinement runs (``medial.refine``).
        options: the user's settings (``skeletal_points``, ``seed``, ``vertices_only``, ``refine``).
        device: torch device for the networks. ``model_file``: default the bundled model.
        drop_nonfinite: drop NaN/inf rows (with a warning) instead of raising.
        timings: if given, filled with per-stage milliseconds (prepare, network, graph, refine, mesh).

    Returns:
        A ``SkeletalMesh`` in the input's frame and units.

    Raises:
        InputError (a ``ValueError``): unusable input, with the problem named.
        WeightsError: missing or corrupt model file, with the file named.
    """
    model = load_model(model_file)
    cfg = model.config
    n = options.network_spheres(cfg.skeletal_points)
    with timed(timings, "prepare"):
        raw, raw_normals = _as_points(data, normals, cfg.input_points, options.seed, options.vertices_only)
        prep = prepare_points(
            raw,
            cfg.input_points,
            cfg.levels[0].npoint,
            seed=options.seed,
            drop_nonfinite=drop_nonfinite,
            normals=raw_normals if options.refine else None,
        )
        points = torch.from_numpy(prep.points)[None].to(device)
    with timed(timings, "network"), torch.inference_mode():
        pred = _predict(model.to(device), points, n)
    with timed(timings, "graph"), torch.inference_mode():
        links = _links(model, pred, prep, points, meshing)
    centers = pred.centers[0].cpu().numpy().astype(np.float64)
    radii = pred.radii[0].cpu().numpy()
    if prep.normals is None:
        with timed(timings, "mesh"):
            skel = links.skeleton(centers, radii)
    else:
        with timed(timings, "refine"):
            cloud = OrientedCloud.from_arrays(prep.points, prep.normals)
        skel = refine(centers, radii, links, cloud, refinement, timings)
    return SkeletalMesh(
        centers=prep.to_world(skel.centers),
        radii=(skel.radii * prep.scale).astype(np.float32),
        edges=skel.edges,
        faces=skel.faces,
    )


def model_info(model_file: str | Path | None = None) -> dict:
    """Name, training data and size of the model, for display and provenance."""
    model = load_model(model_file)
    return {
        "name": model.meta.get("name", model.config.name),
        "data": model.meta.get("data", "unknown"),
        "skeletal_points": model.config.skeletal_points,
        "input_points": model.config.input_points,
    }
