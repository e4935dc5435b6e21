"""The network's predictions made ready for the skeleton: spheres for each part, and links."""

from __future__ import annotations

import numpy as np

from ..geometry.measure import sphere_radii
from ..geometry.point_ops import farthest_point_order, nearest_distance, prior_links
from ..skeleton.meshing import MeshingOptions, NetworkLinks
from ..surface.prepare import PreparedInput, prepare_points
from .inference import Network
from .numpy_net import NetworkOutput

MIN_PART_SPHERES = 4


def predict_spheres(network: Network, points: np.ndarray, n: int) -> NetworkOutput:
    """The network's spheres for ``points`` ``(K, 3)`` float32; for ``n`` below the model's N, a
    farthest-point subset of them, with their radii taken over the subset."""
    pred = network.predict(points)
    if n < network.config.skeletal_points:
        keep = farthest_point_order(pred.centers, n)
        pred.combination = pred.combination[:, keep]
        pred.centers = pred.centers[keep]
        closest, _ = nearest_distance(pred.context_xyz, pred.centers)
        pred.radii = sphere_radii(pred.combination, closest.astype(np.float32))
    return pred


def part_spheres(
    network: Network, prep: PreparedInput, surface: PreparedInput, labels: np.ndarray, n: int, seed: int
) -> tuple[np.ndarray, np.ndarray]:
    """The network's sphere centers ``(N', 3)`` float64 and radii ``(N',)``, normalized frame.

    An input of several connected parts (an Array modifier's copies, a scene of objects) has
    each part run through the network on its own, in its own frame, with spheres in proportion
    to its share of the points, so that no part is starved; an input of one part runs through
    the network once, as it is. ``surface``: the prepared points without repeats
    (``PreparedInput.distinct``); ``labels``: their connected part ``(M,)``, specks already
    joined to their nearest part (``surface.samples.part_labels``).
    """
    parts = [np.flatnonzero(labels == i) for i in range(labels.max() + 1)]
    if len(parts) < 2:
        pred = predict_spheres(network, prep.points, n)
        return pred.centers.astype(np.float64), pred.radii
    cfg = network.config
    total = sum(len(c) for c in parts)
    centers, radii = [], []
    for members in parts:
        sub = prepare_points(surface.points[members], cfg.input_points, cfg.levels[0].npoint, seed=seed)
        share = min(cfg.skeletal_points, max(MIN_PART_SPHERES, round(n * len(members) / total)))
        part = predict_spheres(network, sub.points, share)
        centers.append(sub.to_world(part.centers))
        radii.append(part.radii * sub.scale)
    return np.concatenate(centers), np.concatenate(radii)


def network_links(network: Network, pred: NetworkOutput, prep: PreparedInput, meshing: MeshingOptions) -> NetworkLinks:
    """The initial graph (its priors) and the GAE's link probabilities, ready for meshing."""
    existing = prior_links(pred.centers, prep.points)
    logits = network.link_logits(pred.node_features(), existing)
    return NetworkLinks(
        existing=existing,
        link_prob=0.5 + 0.5 * np.tanh(0.5 * logits),  # the sigmoid, without overflow
        points=prep.points.astype(np.float64),
        combination=pred.combination.astype(np.float64),
        context_xyz=pred.context_xyz.astype(np.float64),
        options=meshing,
    )
