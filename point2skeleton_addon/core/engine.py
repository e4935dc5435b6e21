"""``skeletonize``: point cloud or mesh -> skeletal spheres -> skeletal mesh.

The networks run through ``inference`` (torch where it imports, numpy otherwise); everything
around them is numpy, so the whole engine, refinement included, runs without torch.
"""

from __future__ import annotations

import os
import warnings
from contextlib import AbstractContextManager
from dataclasses import replace
from functools import cache
from pathlib import Path

import numpy as np

from .denoise import GIVEN_NOISY, NOISY, SCATTERED, point_noise, project, resurface
from .geometry import nearest_points, sphere_radii
from .inference import Network, load_network
from .medial import OrientedCloud, RefineOptions, refine
from .meshing import MeshingOptions, NetworkLinks
from .neighbours import Neighbours
from .numpy_net import NetworkOutput
from .numpy_ops import farthest_point_order, nearest_distance, prior_links
from .options import SkeletonizeOptions
from .orient import SCATTERED_SHEET, SignVotes, given_sign_agreement, orient_normals
from .power_links import part_labels, sample_graph
from .prepare import PreparedInput, prepare_points, sample_surface, validate_points
from .skeletal_mesh import SkeletalMesh
from .timing import timed

SURFACE_SAMPLES_PER_INPUT_POINT = 4
MIN_PART_SPHERES = 4
LOW_CONFIDENCE = 0.3  # an orientation vote weaker than this is in doubt (orient.Orientation.confidence)
LOW_CONFIDENCE_SHARE = 0.25  # warn when more of the points than this are in doubt
DENSE_NOISE = 0.11  # a scan's noise in a denser surface's spacings up to which it is denoised well (_noise_limited:
# a capsule at 0.2 % noise read at 4000 points, 0.124, stays a curve on its axis; at 8000, 0.176, it gets triangles)
UNORIENTED = 0.08  # given signs agreeing with the estimate at a share this near a half are random
# (random signs agree at 48-51 % of the test characters' points; the validation split's own normals at 63.6 % or more;
# normals all inwards agree nowhere and are kept: the refinement turns them all)


THREADS = int(os.environ.get("POINT2SKELETON_THREADS", "1"))  # torch threads during a call (tools/bench.py --busy)


@cache
def _blas():
    """threadpoolctl's view of the BLAS libraries loaded (numpy's, scipy's), found once."""
    from threadpoolctl import ThreadpoolController

    return ThreadpoolController()


def _blas_threads(n: int) -> AbstractContextManager:
    """numpy's BLAS limited to ``n`` threads during a call, as torch is (``THREADS``): its
    threads spin while they wait, so two threads beside a busy process oversubscribe the cores."""
    return _blas().limit(limits=n, user_api="blas")


class OrientationWarning(UserWarning):
    """A bare cloud's normals could not be oriented with confidence; the skeleton may be poor."""


def _as_points(data, normals, k: int, seed: int, vertices_only: bool) -> tuple[np.ndarray, np.ndarray | None, bool]:
    """``(M, 3)`` points and their normals (or None) from points or a trimesh geometry
    (surface-sampled, with face normals, when it has faces), and whether they were sampled so
    (then the normals are the faces', not given with the points)."""
    import trimesh

    if isinstance(data, trimesh.Trimesh):
        if len(data.faces) and not vertices_only:
            return *sample_surface(data.vertices, data.faces, SURFACE_SAMPLES_PER_INPUT_POINT * k, seed=seed), True
        return np.asarray(data.vertices), normals, False
    if isinstance(data, trimesh.PointCloud):
        return np.asarray(data.vertices), normals, False
    return data, normals, False


def _predict(network: Network, points: np.ndarray, n: int) -> NetworkOutput:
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


def _part_spheres(
    network: Network, prep: PreparedInput, surface: PreparedInput, n: int, seed: int, near: Neighbours
) -> tuple[np.ndarray, np.ndarray]:
    """The network's sphere centers ``(N', 3)`` float64 and radii ``(N',)``, normalized frame.

    An input of several connected parts (an Array modifier's copies, a scene of objects) has
    each part of at least ``MIN_PART_SHARE`` of the points run through the network on its own,
    in its own frame, with spheres in proportion to its share of the points, so that no part is
    starved; a smaller part is a speck of its nearest part (``power_links.part_labels``). An
    input of one part runs through the network once, as it is.
    ``surface``: the prepared points without repeats (``PreparedInput.distinct``), which the
    parts are found on; ``near``: their nearest-neighbour search.
    """
    pairs, _ = sample_graph(surface.points, neighbours=near)
    labels = part_labels(surface.points, pairs)
    parts = [np.flatnonzero(labels == i) for i in range(labels.max() + 1)]
    if len(parts) < 2:
        pred = _predict(network, prep.points, n)
        return pred.centers.astype(np.float64), pred.radii
    cfg = network.config
    total = sum(len(c) for c in parts)
    centers, radii = [], []
    for members in parts:
        sub = prepare_points(surface.points[members], cfg.input_points, cfg.levels[0].npoint, seed=seed)
        share = min(cfg.skeletal_points, max(MIN_PART_SPHERES, round(n * len(members) / total)))
        part = _predict(network, sub.points, share)
        centers.append(sub.to_world(part.centers))
        radii.append(part.radii * sub.scale)
    return np.concatenate(centers), np.concatenate(radii)


def _surface(
    raw: np.ndarray,
    raw_normals: np.ndarray | None,
    prep: PreparedInput,
    options: SkeletonizeOptions,
    drop_nonfinite: bool,
) -> PreparedInput:
    """The points the refinement reads: ``prep`` itself (the network's K) or, for
    ``options.surface_points`` other than K, that many of the input ``raw`` ``(M, 3)`` with
    their ``raw_normals`` (all of them where it has fewer; fewer where a scan's noise needs it,
    ``_noise_limited``), farthest-point sampled the same way and in ``prep``'s normalized frame."""
    count = options.surface_points
    if count > len(prep.points):
        count = _noise_limited(prep, count)
    if count == len(prep.points):
        return prep
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # dropped points and strays were reported for prep
        dense = prepare_points(
            raw,
            count,
            prep.ordered,
            seed=options.seed,
            drop_nonfinite=drop_nonfinite,
            normals=raw_normals,
            ignore_strays=options.ignore_strays,
        )
    points = ((dense.to_world(dense.points) - prep.offset) / prep.scale).astype(np.float32)
    return replace(dense, points=points, offset=prep.offset, scale=prep.scale)


def _noise_limited(prep: PreparedInput, wanted: int) -> int:
    """How many of ``wanted`` surface points a scan's noise allows: the scatter read on the
    network's K prepared points (``denoise.point_noise``, signed by the given normals or the
    estimated ones) grows as sqrt(count / K) in the denser surface's spacings, and above
    ``DENSE_NOISE`` of them the denoising no longer finds the surface (a capsule scanned at 0.5 %
    noise, 8000 surface points: 199 spheres and 378 triangles on its skin, against a curve on its
    axis at 2000). Warns when it lowers the count."""
    surface = prep.distinct()
    near = Neighbours.of(surface.points)
    normals = surface.normals
    if normals is None:
        normals = SignVotes.of(surface.points, near).orientation().normals
    noise, spacing = point_noise(surface.points, near, normals)
    k = len(prep.points)
    if noise <= 0 or noise <= DENSE_NOISE * spacing * np.sqrt(k / wanted):
        return wanted
    count = max(k, int(k * (DENSE_NOISE * spacing / noise) ** 2))
    if count < wanted:
        warnings.warn(
            f"the scan scatters by {noise / spacing:.2f} point spacings at {k} points: read at {count} surface "
            f"points instead of {wanted}, as its noise allows",
            stacklevel=4,
        )
    return min(count, wanted)


def _denser(refinement: RefineOptions, surface: int, k: int) -> RefineOptions:
    """The refinement's options for a surface of ``surface`` points read beside the network's
    ``k``: a denser surface resolves finer parts, which take more of the added spheres, so the
    cap on them grows with the spacing's ratio, sqrt(surface / k) (at 8000 points for 2000, the
    thin-part shapes' HD-MAT 0.108 with the cap as for 2000, 0.089 with it doubled: README,
    "Dense scans")."""
    if surface <= k:
        return refinement
    return replace(refinement, cover_max_new=refinement.cover_max_new * float(np.sqrt(surface / k)))


def _links(network: Network, pred: NetworkOutput, prep: PreparedInput, meshing: MeshingOptions) -> NetworkLinks:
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


def _oriented_cloud(prep: PreparedInput, near: Neighbours, trusted: bool = True) -> OrientedCloud:
    """The prepared points with their normals, or, for a bare cloud, with normals oriented by
    ``orient.orient_normals``; warns (``OrientationWarning``) when the orientation of more than
    ``LOW_CONFIDENCE_SHARE`` of the points is in doubt. A bare cloud that scatters off its surface
    by more than ``denoise.SCATTERED`` spacings (read with the sign solve's narrow sheet width) is
    signed with the width of a scan's points, ``orient.SCATTERED_SHEET``; one that scatters by
    more than ``denoise.NOISY`` spacings at that width (a scan) is then projected onto its local
    quadrics along those normals and oriented again at that width, and the cloud carries its
    noise (``denoise``). Given normals (a mesh's) are kept unless the points scatter by more than
    ``denoise.GIVEN_NOISY`` spacings (a scanned mesh): then the points are projected and take
    their own axes, signed by the given normals (``denoise.resurface``). Normals given with a
    point cloud (not ``trusted``, as a mesh's faces are) whose signs agree with the estimated
    orientation at a share of the points within ``UNORIENTED`` of a half were never oriented:
    they are left out, with a warning, and the cloud is oriented as a bare one
    (``orient.given_sign_agreement``). ``near``: the prepared points' nearest-neighbour search."""
    votes = None
    if prep.normals is not None and not trusted:
        agreement, votes = given_sign_agreement(prep.points, prep.normals, near)
        if abs(agreement - 0.5) < UNORIENTED:
            warnings.warn(
                f"the normals given with the points are not oriented: their signs agree with the surface's "
                f"estimated orientation at only {agreement:.0%} of the points, as random signs do; they were "
                "left out and the normals estimated",
                OrientationWarning,
                stacklevel=3,
            )
            prep = replace(prep, normals=None)
    if prep.normals is not None:
        noise, spacing = point_noise(prep.points, near, prep.normals)
        if noise <= GIVEN_NOISY * spacing:
            return OrientedCloud.from_arrays(prep.points, prep.normals, near)
        points, near, normals = resurface(prep.points, near, prep.normals)  # a scanned mesh: bumpy facets
        return OrientedCloud.from_arrays(points, normals, near, noise=noise)
    points = prep.points
    votes = votes if votes is not None else SignVotes.of(points, near)
    found = votes.orientation()
    noise, spacing = point_noise(points, near, found.normals)
    if noise > SCATTERED * spacing:  # signed, and read again, with the sheet width of a scan's points
        found = votes.orientation(SCATTERED_SHEET)
        noise, spacing = point_noise(points, near, found.normals)
    if noise > NOISY * spacing:  # a scan's scatter: the refinement runs on the points projected onto their surface
        points, near = project(points, near, found.normals)
        found = orient_normals(points, near, same_sheet=SCATTERED_SHEET)
    else:
        noise = 0.0
    doubtful = float((found.confidence < LOW_CONFIDENCE).mean())
    if doubtful > LOW_CONFIDENCE_SHARE:
        warnings.warn(
            f"the orientation of {doubtful:.0%} of the points is in doubt (a thin or open surface without "
            "normals): the skeleton may miss thin parts; give the points normals for a better result",
            OrientationWarning,
            stacklevel=3,
        )
    return OrientedCloud.from_arrays(points, found.normals, near, estimated=True, noise=noise)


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
            With ``options.refine`` the medial refinement runs (``medial.refine``); without
            normals, the points' normals are estimated and oriented first (``orient``).
        options: the user's settings (``skeletal_points``, ``seed``, ``vertices_only``, ``ignore_strays``, ``refine``).
        device: torch device for the networks (the numpy backend, used where torch is absent,
            runs on the CPU; see ``inference``). ``model_file``: default the bundled model.
        drop_nonfinite: drop NaN/inf rows (with a warning) instead of raising.
        timings: if given, filled with per-stage milliseconds (prepare, network, orient, refine;
            graph and mesh without refinement).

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
    network = load_network(model_file, device=device)
    with network.threads(THREADS), _blas_threads(THREADS):
        cfg = network.config
        n = options.network_spheres(cfg.skeletal_points)
        with timed(timings, "prepare"):
            raw, raw_normals, sampled = _as_points(
                data, normals, max(cfg.input_points, options.surface_points), options.seed, options.vertices_only
            )
            prep = prepare_points(
                raw,
                cfg.input_points,
                cfg.levels[0].npoint,
                seed=options.seed,
                drop_nonfinite=drop_nonfinite,
                normals=raw_normals if options.refine else None,
                ignore_strays=options.ignore_strays,
            )
            # the network takes K points, the refinement each position once (PreparedInput.distinct)
            surface = _surface(raw, raw_normals, prep, options, drop_nonfinite).distinct() if options.refine else prep
            near = Neighbours.of(surface.points) if options.refine else None  # shared by every stage below
        if near is None:
            with timed(timings, "network"):
                pred = _predict(network, prep.points, n)
            centers, radii = pred.centers.astype(np.float64), pred.radii
            with timed(timings, "graph"):
                links = _links(network, pred, prep, meshing)
            with timed(timings, "mesh"):
                skel = links.skeleton(centers, radii)
        else:
            with timed(timings, "network"):
                centers, radii = _part_spheres(network, prep, surface, n, options.seed, near)
            with timed(timings, "orient"):
                cloud = _oriented_cloud(surface, near, trusted=sampled)
            skel = refine(centers, cloud, _denser(refinement, len(surface.points), cfg.input_points), timings)
        return SkeletalMesh(
            centers=prep.to_world(skel.centers),
            radii=(skel.radii * prep.scale).astype(np.float32),
            edges=skel.edges,
            faces=skel.faces,
        )


def oriented_normals(
    points: np.ndarray, options: SkeletonizeOptions = SkeletonizeOptions(), *, model_file: str | Path | None = None
) -> np.ndarray:
    """Outward unit normals ``(M, 3)`` float32 for a bare cloud ``(M, 3)``, as ``skeletonize``
    estimates them before refining: oriented on the prepared points, each position once
    (``PreparedInput.distinct``, ``orient.orient_normals``),
    each point taking those of its nearest prepared point. The network is loaded for its input
    size only."""
    network = load_network(model_file)
    with network.threads(THREADS), _blas_threads(THREADS):
        cfg = network.config
        prep = prepare_points(
            points, cfg.input_points, cfg.levels[0].npoint, seed=options.seed, ignore_strays=options.ignore_strays
        ).distinct()
        near = Neighbours.of(prep.points)
        found = orient_normals(prep.points, near)
        cloud = OrientedCloud.from_arrays(prep.points, found.normals, near)  # flipped outwards as a whole if need be
        normalized = (np.asarray(points, np.float64) - prep.offset) / prep.scale
        return cloud.normals[nearest_points(normalized, prep.points)[1]].astype(np.float32)
