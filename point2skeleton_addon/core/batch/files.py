"""The command line's per-file batch work: read a file, skeletonize (or segment) it, write its outputs."""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..errors import USER_ERRORS
from ..options import SkeletonizeOptions
from .jobs import Job
from .manifest import Record
from .outputs import write_atomic

if TYPE_CHECKING:
    from ..skeleton.skeletal_mesh import SkeletalMesh


@dataclass(frozen=True)
class SkeletonizeSettings:
    """What every file of a batch is skeletonized with (picklable, for worker processes)."""

    options: SkeletonizeOptions
    device: str = "cpu"
    model_file: Path | None = None


def skeletonize_job(job: Job, settings: SkeletonizeSettings) -> Record:
    """Skeletonize ``job.source`` and write its "envelope" output (when asked) and then its
    "skeleton" output, each atomically. A user error (a bad file, bad geometry) or a failed
    write (a full disk) is the record's error, with nothing written for the job; a bug raises."""
    from ..engine import skeletonize
    from ..envelope import envelope
    from ..surface.io import read_geometry, write_envelope

    start = time.perf_counter()
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            data, normals = read_geometry(job.source)
            skel = skeletonize(data, normals, settings.options, device=settings.device, model_file=settings.model_file)
            if "envelope" in job.outputs:
                mesh = envelope(skel, **settings.options.envelope_arguments())
                write_atomic(job.outputs["envelope"], lambda path: write_envelope(mesh, path))
            write_atomic(job.outputs["skeleton"], skel.save)
    except (*USER_ERRORS, OSError) as e:
        return Record(job.name, "failed", seconds=round(time.perf_counter() - start, 3), error=str(e))
    return _done(job, start, skel, caught)


@dataclass(frozen=True)
class SegmentSettings:
    """What every file of a ``segment`` batch is segmented with (picklable, for worker processes):
    the skeleton's settings, the parts' (a ``core.parts.SegmentOptions``), the model file and
    ``skeletons``, a folder of the inputs' skeletal meshes by name (None: each input is
    skeletonized)."""

    options: SkeletonizeOptions
    parts: Any
    model_file: Path | None = None
    skeletons: Path | None = None


def given_skeleton(job: Job, skeletons: Path) -> SkeletalMesh:
    """The skeletal mesh of ``job``'s input in the folder ``skeletons``, by name, as the
    ``skeletonize`` batch writes it: input ``a/b.obj``'s is ``a/b.npz`` (or ``.obj``, ``.ply``).

    Raises:
        InputError: none of those files is there (the message names the first), or it is unreadable.
    """
    from ..errors import InputError
    from ..skeleton.skeletal_mesh import SKELETON_FORMATS, SkeletalMesh

    suffix = job.source.suffix
    stem = job.name[: -len(suffix)] if suffix else job.name  # as core.batch.plan names the outputs
    for kind in SKELETON_FORMATS:
        path = skeletons / (stem + kind)
        if path.is_file():
            return SkeletalMesh.load(path)
    raise InputError(f"no skeleton for {job.name}: {skeletons / (stem + SKELETON_FORMATS[0])} is absent")


def segment_job(job: Job, settings: SegmentSettings) -> Record:
    """Segment ``job.source`` (by its skeleton in ``settings.skeletons``, ``given_skeleton``, or
    skeletonizing it first) and write its "colored" ``.ply`` (when asked) and then its "parts"
    ``.npz`` (``Parts.arrays``), each atomically. A user error (a missing skeleton included) or a
    failed write is the record's error, with nothing written for the job; a bug raises."""
    from ..parts import segment, write_colored
    from ..surface.io import read_geometry

    start = time.perf_counter()
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            data, normals = read_geometry(job.source)
            skel = given_skeleton(job, settings.skeletons) if settings.skeletons is not None else None
            parts = segment(
                data, skel, settings.parts, settings.options, normals=normals, model_file=settings.model_file
            )
            if "colored" in job.outputs:
                write_atomic(job.outputs["colored"], lambda path: write_colored(data, parts, path))
            write_atomic(job.outputs["parts"], parts.save)
    except (*USER_ERRORS, OSError) as e:
        return Record(job.name, "failed", seconds=round(time.perf_counter() - start, 3), error=str(e))
    return _done(job, start, parts.skeleton, caught)


def _done(job: Job, start: float, skel: SkeletalMesh, caught: list[warnings.WarningMessage]) -> Record:
    """The record of a job done: its seconds since ``start``, its skeleton's counts and the
    warnings it raised."""
    return Record(
        job.name,
        "done",
        seconds=round(time.perf_counter() - start, 3),
        spheres=skel.num_vertices,
        edges=len(skel.edges),
        faces=len(skel.faces),
        warnings=[str(w.message) for w in caught],
    )
