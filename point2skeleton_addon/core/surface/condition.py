"""Conditioning the surface: which points the network and the refinement read, and their normals.

The policy between reading a file and refining a skeleton: a mesh is surface-sampled with its
face normals; the refinement may read a denser sample of the input than the network's K points,
as far as a scan's noise allows; a bare cloud's normals are estimated and oriented, a scattered
scan is projected onto its surface, and normals given with points that were never oriented are
left out. Every step warns where it changes what the user gave.
"""

from __future__ import annotations

import sys
import warnings
from dataclasses import dataclass, replace

import numpy as np

from ..geometry.neighbours import Neighbours
from ..options import SkeletonizeOptions
from .cloud import OrientedCloud
from .denoise import GIVEN_NOISY, NOISY, SCATTERED, point_noise, project, resurface
from .orient import SCATTERED_SHEET, SignVotes, given_sign_agreement, orient_normals
from .prepare import PreparedInput, prepare_points, sample_surface
from .samples import distance_parts

SURFACE_SAMPLES_PER_INPUT_POINT = 4
LOW_CONFIDENCE = 0.3  # an orientation vote weaker than this is in doubt (orient.Orientation.confidence)
LOW_CONFIDENCE_SHARE = 0.25  # warn when more of the points than this are in doubt
DENSE_NOISE = 0.11  # a scan's noise in a denser surface's spacings up to which it is denoised well (_noise_limited:
# a capsule at 0.2 % noise read at 4000 points, 0.124, stays a curve on its axis; at 8000, 0.176, it gets triangles)
UNORIENTED = 0.08  # given signs agreeing with the estimate at a share this near a half are random
# (random signs agree at 48-51 % of the test characters' points; the validation split's own normals at 63.6 % or more;
# normals all inwards agree nowhere and are kept: the refinement turns them all)


class OrientationWarning(UserWarning):
    """A bare cloud's normals could not be oriented with confidence; the skeleton may be poor."""


@dataclass
class ConditionedSurface:
    """The input made ready for the network and the refinement, in the normalized frame.

    ``network``: the network's K prepared points (repeats included where the input has fewer);
    ``points``: what the refinement reads, each position once (``PreparedInput.distinct``), with
    their normals where given; ``neighbours``: their nearest-neighbour search (None without
    refinement); ``parts``: the connected part ``(M,)`` int64 of each of ``points``
    (``samples.part_labels``; None without refinement); ``sampled``: whether the points were
    sampled from a mesh's faces (then their normals are the faces', trusted)."""

    network: PreparedInput
    points: PreparedInput
    neighbours: Neighbours | None
    parts: np.ndarray | None
    sampled: bool


def condition(
    data, normals: np.ndarray | None, options: SkeletonizeOptions, input_points: int, npoint: int, drop_nonfinite: bool
) -> ConditionedSurface:
    """The ``ConditionedSurface`` of ``data`` (``(M, 3)`` points, a ``trimesh.Trimesh`` or a
    ``trimesh.PointCloud``) for a network of ``input_points`` inputs whose first level samples
    ``npoint``; ``normals`` ``(M, 3)`` given with points, if any.

    Raises:
        InputError: unusable input (``prepare.prepare_points``), with the problem named.
    """
    raw, raw_normals, sampled = _as_points(
        data, normals, max(input_points, options.surface_points), options.seed, options.vertices_only
    )
    prep = prepare_points(
        raw,
        input_points,
        npoint,
        seed=options.seed,
        drop_nonfinite=drop_nonfinite,
        normals=raw_normals if options.refine else None,
        ignore_strays=options.ignore_strays,
    )
    if not options.refine:
        return ConditionedSurface(prep, prep, None, None, sampled)
    surface = _surface(raw, raw_normals, prep, options, drop_nonfinite).distinct()
    near = Neighbours.of(surface.points)
    return ConditionedSurface(prep, surface, near, distance_parts(near), sampled)


def _as_points(data, normals, k: int, seed: int, vertices_only: bool) -> tuple[np.ndarray, np.ndarray | None, bool]:
    """``(M, 3)`` points and their normals (or None) from points or a trimesh geometry
    (surface-sampled, with face normals, when it has faces), and whether they were sampled so
    (then the normals are the faces', not given with the points). Trimesh is not imported for
    this: where it is not loaded yet, ``data`` is none of its types (its import costs 0.7 s)."""
    trimesh = sys.modules.get("trimesh")
    if trimesh is None:
        return data, normals, False
    if isinstance(data, trimesh.Trimesh):
        if len(data.faces) and not vertices_only:
            return *sample_surface(data.vertices, data.faces, SURFACE_SAMPLES_PER_INPUT_POINT * k, seed=seed), True
        return np.asarray(data.vertices), normals, False
    if isinstance(data, trimesh.PointCloud):
        return np.asarray(data.vertices), normals, False
    return data, normals, False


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
            stacklevel=5,
        )
    return min(count, wanted)


def oriented_cloud(prep: PreparedInput, near: Neighbours, trusted: bool = True) -> OrientedCloud:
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
