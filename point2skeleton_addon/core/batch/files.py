"""The command line's per-file batch work: read a file, skeletonize it, write its outputs."""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass
from pathlib import Path

from ..errors import USER_ERRORS
from ..options import SkeletonizeOptions
from .jobs import Job
from .manifest import Record
from .outputs import write_atomic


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
    return Record(
        job.name,
        "done",
        seconds=round(time.perf_counter() - start, 3),
        spheres=skel.num_vertices,
        edges=len(skel.edges),
        faces=len(skel.faces),
        warnings=[str(w.message) for w in caught],
    )
