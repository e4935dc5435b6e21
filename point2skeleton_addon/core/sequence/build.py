"""``skeletonize_sequence``: a mesh sequence (or point clouds) in, one skeleton across its poses out.

Orchestration only: the reference pose is skeletonized by the engine (``engine.skeletonize``);
its spheres are carried to the other poses by the shared vertices (``carry``) and refitted to
each pose's surface (``fit``), or registered frame to frame where the poses do not share their
vertices (``register``); a sphere left outside a pose's surface moves onto that pose's medial
axis. The rig, when asked for, is fitted to the poses (``rig``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from ..engine import oriented_normals, skeletonize
from ..errors import InputError
from ..options import SkeletonizeOptions
from ..rig import RigOptions
from ..skeleton.medial import medial_refine
from ..surface.cloud import OrientedCloud
from ..surface.prepare import sample_surface
from .carry import carry
from .fit import fit_spheres
from .measure import mesh_winding
from .options import SequenceOptions
from .register import register
from .result import SkeletalSequence
from .rig import fit_rig

CARRY_ANCHORS = 64  # vertices per sphere in the rigid carry that starts the fit
CLOUD_SAMPLES = 4000  # surface samples of a pose's oriented cloud (medial axis, registration)


def skeletonize_sequence(
    poses: Sequence,
    options: SequenceOptions = SequenceOptions(),
    skeleton: SkeletonizeOptions = SkeletonizeOptions(),
    rig: RigOptions = RigOptions(),
    progress: Callable[[str, float], None] | None = None,
) -> SkeletalSequence:
    """One skeleton across poses: sphere ``k`` is the same part of the body in every pose.

    Args:
        poses: two or more ``trimesh.Trimesh`` or ``(M, 3)`` point arrays, one per pose, in one
            frame and units. With ``options.correspondence`` "vertices" (or "auto" where every
            pose has as many vertices), vertex ``i`` must be the same point of the body in
            every pose.
        options: the reference pose, the correspondence, the rig.
        skeleton: the reference pose's skeletonization (``engine.skeletonize``).
        rig: the rig's bones (``core.rig.build_rig`` on the reference pose).
        progress: if given, called as each stage starts with its name and the share of the work
            done before it (0 to 1); an exception it raises stops the run there.

    Returns:
        ``SkeletalSequence``: centers ``(P, N, 3)``, radii ``(P, N)``, one ``edges`` and
        ``faces``; with ``options.rig`` its ``rig``.

    Raises:
        InputError: fewer than two poses, a pose that is not a mesh or an ``(M, 3)`` array of
            finite points, poses of different vertex counts or triangles where correspondence
            by vertices is asked for (or a rig), a reference out of range.
    """
    clouds_in = [_vertices(p, i) for i, p in enumerate(poses)]
    if len(clouds_in) < 2:
        raise InputError(f"a sequence needs at least two poses, got {len(clouds_in)}")
    counts = {len(v) for v in clouds_in}
    mode = options.correspondence
    if mode == "auto":
        mode = "vertices" if len(counts) == 1 else "registration"
    if mode == "vertices" or options.rig:
        _check_shared(poses, clouds_in)
    reference = options.reference if options.reference >= 0 else _most_open(clouds_in)
    if reference >= len(clouds_in):
        raise InputError(f"reference pose {reference} is out of range: there are {len(clouds_in)} poses")
    report = progress or _no_progress
    ref_share = 0.4 if options.rig else 0.6
    ref = skeletonize(
        poses[reference],
        None,
        skeleton,
        progress=lambda stage, done: report(f"reference pose: {stage}", ref_share * done),
    )
    links = ref.all_edges()
    report("carrying the spheres to the poses" if mode == "vertices" else "registering the poses", ref_share)
    if mode == "vertices":
        stack = np.stack(clouds_in)
        start = carry(stack, reference, ref.centers, ref.radii, links, CARRY_ANCHORS)
        centers, radii = fit_spheres(stack, reference, ref.centers, ref.radii, start)
        centers, radii = _inside(poses, centers, radii)
    else:
        clouds = [_cloud(p, skeleton.seed) for p in poses]
        centers, radii = register(clouds, reference, ref.centers, ref.radii, links)
    fitted = None
    if options.rig:
        report("fitting the rig to the poses", 0.6)
        fitted = fit_rig(np.stack(clouds_in), reference, np.asarray(poses[0].faces), rig, options.rig_iterations)
    return SkeletalSequence(centers, radii, ref.edges, ref.faces, reference, mode, fitted)


def _no_progress(stage: str, done: float) -> None:
    """``skeletonize_sequence``'s progress when none is asked for."""


def _vertices(pose, index: int) -> np.ndarray:
    """The vertices ``(M, 3)`` float64 of a mesh or the points of an array; ``InputError`` else."""
    v = np.asarray(pose.vertices if hasattr(pose, "vertices") else pose, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 3 or len(v) < 4:
        raise InputError(f"pose {index} must be a mesh or an (M, 3) array of at least 4 points, got shape {v.shape}")
    if not np.isfinite(v).all():
        raise InputError(f"pose {index} has NaN or infinite coordinates")
    return v


def _check_shared(poses: Sequence, vertices: list[np.ndarray]) -> None:
    """``InputError`` unless every pose has the first pose's vertex count and triangles."""
    for i, v in enumerate(vertices[1:], 1):
        if len(v) != len(vertices[0]):
            raise InputError(
                f"pose {i} has {len(v)} vertices but pose 0 has {len(vertices[0])}: correspondence by vertices "
                "(and the rig) needs the same vertices in every pose"
            )
    has_faces = [hasattr(p, "faces") for p in poses]
    if any(has_faces) and not all(has_faces):
        raise InputError("the poses mix meshes and point clouds: give meshes of one topology, or use registration")
    if all(has_faces):
        f0 = np.asarray(poses[0].faces)
        for i, p in enumerate(poses[1:], 1):
            if np.asarray(p.faces).shape != f0.shape or not np.array_equal(np.asarray(p.faces), f0):
                raise InputError(f"pose {i}'s triangles differ from pose 0's: the poses must share one mesh topology")


def _most_open(vertices: list[np.ndarray]) -> int:
    """The pose whose points spread farthest from their mean (RMS): limbs held apart."""
    return int(np.argmax([np.sqrt(((v - v.mean(0)) ** 2).sum(1).mean()) for v in vertices]))


def _cloud(pose, seed: int) -> OrientedCloud:
    """The pose's oriented surface sample: ``CLOUD_SAMPLES`` area-weighted samples of a mesh
    with its face normals, or a cloud's points with estimated normals."""
    if hasattr(pose, "faces"):
        points, normals = sample_surface(np.asarray(pose.vertices), np.asarray(pose.faces), CLOUD_SAMPLES, seed=seed)
    else:
        points = np.asarray(pose, np.float64)
        normals = oriented_normals(points)
    return OrientedCloud.from_arrays(points, normals)


def _inside(poses: Sequence, centers: np.ndarray, radii: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The fitted spheres, those outside their pose's surface (a mesh's winding number, a
    cloud's inside test) moved onto the pose's medial axis with its inscribed radius."""
    centers, radii = centers.copy(), radii.copy()
    for p, pose in enumerate(poses):  # a few poses; the spheres are vectorized
        if hasattr(pose, "faces"):
            out = mesh_winding(pose.vertices, pose.faces, centers[p]) <= 0.5
            if not out.any():
                continue
            cloud = _cloud(pose, 0)
        else:
            cloud = _cloud(pose, 0)
            out = ~cloud.inside(centers[p])
        if out.any():
            ball = medial_refine(centers[p][out], cloud)
            centers[p][out] = ball.centers
            radii[p][out] = cloud.radius(ball.centers)
    return centers, radii
