"""``skeletonize``: point cloud or mesh -> skeletal spheres -> skeletal mesh.

Orchestration only: the surface is conditioned (``surface.condition``), the network predicts
spheres (``network.predict``) and the skeleton is refined onto the medial axis
(``skeleton.medial``) or meshed from the network's links (``skeleton.meshing``). The networks run
through ``network.inference`` (numpy on the CPU, torch on other devices or when asked for);
everything around them is numpy, so the whole engine runs without torch.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np

from . import threads
from .envelope.fit import envelope_radii
from .geometry.measure import nearest_points
from .geometry.neighbours import Neighbours
from .network.inference import load_network, model_card
from .network.predict import network_links, part_spheres, predict_spheres
from .options import SkeletonizeOptions
from .skeleton.medial import RefineOptions, refine
from .skeleton.meshing import MeshingOptions
from .skeleton.skeletal_mesh import SkeletalMesh
from .surface.cloud import OrientedCloud
from .surface.condition import OrientationWarning, condition, oriented_cloud
from .surface.orient import orient_normals
from .surface.prepare import prepare_points
from .threads import blas_threads
from .timing import timed

__all__ = ["OrientationWarning", "oriented_normals", "skeletonize"]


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
    progress: Callable[[str, float], None] | None = None,
) -> SkeletalMesh:
    """Predict the skeletal mesh of a point cloud or a mesh.

    Args:
        data: ``(M, 3)`` points, a ``trimesh.Trimesh`` (area-weighted surface samples, or its
            vertices with ``options.vertices_only``) or a ``trimesh.PointCloud``. Any units and frame.
        normals: outward normals ``(M, 3)`` of the points, if known (a mesh's come from its faces).
            With ``options.refine`` the medial refinement runs (``skeleton.medial.refine``); without
            normals, the points' normals are estimated and oriented first (``surface.orient``).
        options: the user's settings (``skeletal_points``, ``seed``, ``vertices_only``, ``ignore_strays``, ``refine``).
        device: device for the networks: the CPU runs the numpy network, another device torch's
            (see ``inference``). ``model_file``: default the bundled model.
        drop_nonfinite: drop NaN/inf rows (with a warning) instead of raising.
        timings: if given, filled with per-stage milliseconds (prepare, network, orient, refine;
            graph and mesh without refinement; envelope radii).
        progress: if given, called as each stage starts with its name and the share of the work
            done before it (0 to 1); an exception it raises stops the run there.

    Returns:
        A ``SkeletalMesh`` in the input's frame and units, with its ``envelope_radii`` fitted to
        the surface samples (``envelope.fit.envelope_radii``), for the envelope to keep the volume
        of parts whose section is not round.

    Raises:
        InputError (a ``ValueError``): unusable input, with the problem named.
        WeightsError: missing or corrupt model file, with the file named.
    """
    report = progress or _no_progress
    config, _ = model_card(model_file)  # the network's input sizes, read without its weights or torch
    report("preparing the surface", 0.0)
    with blas_threads(threads.THREADS), timed(timings, "prepare"):  # bad input is reported before the model loads
        surface = condition(data, normals, options, config.input_points, config.levels[0].npoint, drop_nonfinite)
    prep = surface.network
    network = load_network(model_file, device=device)
    n = options.network_spheres(config.skeletal_points)
    with network.threads(threads.THREADS), blas_threads(threads.THREADS):
        if surface.neighbours is None or surface.parts is None:
            report("predicting the spheres", 0.1)
            with timed(timings, "network"):
                pred = predict_spheres(network, prep.points, n)
            report("linking the spheres", 0.5)
            with timed(timings, "graph"):
                links = network_links(network, pred, prep, meshing)
            with timed(timings, "mesh"):
                skel = links.skeleton(pred.centers.astype(np.float64), pred.radii)
        else:
            report("orienting the normals", 0.07)
            with timed(timings, "orient"):
                cloud = oriented_cloud(surface.points, surface.neighbours, trusted=surface.sampled)
            report("predicting the spheres", 0.28)
            with timed(timings, "network"):
                centers, _ = part_spheres(network, prep, surface.points, surface.parts, n, options.seed)
            report("refining onto the medial axis", 0.58)
            skel = refine(
                centers,
                cloud,
                refinement.for_surface(len(surface.points.points), config.input_points, options),
                timings,
            )
        out = skel.in_frame(prep.offset, prep.scale)
    with timed(timings, "envelope radii"):
        fitted = surface.points.points.astype(np.float64) * surface.points.scale + surface.points.offset
        return replace(out, envelope_radii=envelope_radii(out, fitted))


def _no_progress(stage: str, done: float) -> None:
    """``skeletonize``'s progress when none is asked for."""


def oriented_normals(
    points: np.ndarray, options: SkeletonizeOptions = SkeletonizeOptions(), *, model_file: str | Path | None = None
) -> np.ndarray:
    """Outward unit normals ``(M, 3)`` float32 for a bare cloud ``(M, 3)``, as ``skeletonize``
    estimates them before refining: oriented on the prepared points, each position once
    (``PreparedInput.distinct``, ``surface.orient.orient_normals``),
    each point taking those of its nearest prepared point. The network is loaded for its input
    size only."""
    network = load_network(model_file)
    with network.threads(threads.THREADS), blas_threads(threads.THREADS):
        cfg = network.config
        prep = prepare_points(
            points, cfg.input_points, cfg.levels[0].npoint, seed=options.seed, ignore_strays=options.ignore_strays
        ).distinct()
        near = Neighbours.of(prep.points)
        found = orient_normals(prep.points, near)
        cloud = OrientedCloud.from_arrays(prep.points, found.normals, near)  # flipped outwards as a whole if need be
        normalized = (np.asarray(points, np.float64) - prep.offset) / prep.scale
        return cloud.normals[nearest_points(normalized, prep.points)[1]].astype(np.float32)
