"""Which inputs a batch runs: the folder's files, this shard's share, and what is already done."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import InputError
from .manifest import latest_records
from .options import BatchOptions
from .outputs import exists, join


@dataclass(frozen=True)
class Job:
    """One input: its file, its path relative to the input folder (with ``/``; the manifest's
    key and the shard's hash) and the outputs it writes, by kind ("skeleton", "envelope", ...),
    as local paths or fsspec URLs. The skeleton is written last, so it marks the job done."""

    source: Path
    name: str
    outputs: dict[str, str] = field(default_factory=dict)


@dataclass
class Plan:
    """A batch's inputs: ``todo`` to run, ``done`` (every output there: skipped) and
    ``failed_before`` (recorded as failed and not retried), and the ``manifest`` file."""

    todo: list[Job]
    done: list[Job]
    failed_before: list[Job]
    manifest: Path
    total: int


def shard_of(name: str, shards: int) -> int:
    """The shard of ``name`` (a relative path), stable across runs, machines and Python versions."""
    return int.from_bytes(hashlib.sha256(name.encode()).digest()[:8], "big") % shards


def inputs(folder: Path, formats: tuple[str, ...]) -> list[Path]:
    """The files of ``folder`` and its subfolders with one of ``formats`` (lower-case suffixes),
    sorted; hidden files and folders (a ``.part`` file, ``.git``) are left out.

    Raises:
        InputError: no such file there.
    """
    files = sorted(
        f
        for f in folder.rglob("*")
        if f.is_file()
        and f.suffix.lower() in formats
        and not any(p.startswith(".") for p in f.relative_to(folder).parts)
    )
    if not files:
        raise InputError(f"{folder}: no {', '.join(formats)} files in this folder or below")
    return files


def plan(
    folder: Path,
    formats: tuple[str, ...],
    outputs: dict[str, tuple[str, str]],
    options: BatchOptions,
    manifest_dir: Path,
) -> Plan:
    """The ``Plan`` of a batch over ``folder``.

    Args:
        folder: the input folder (read with its subfolders), or one input file.
        formats: the input suffixes read.
        outputs: for each output kind, ``(root, suffix)``: the output of input ``a/b.obj`` is
            ``root/a/b<suffix>`` (the skeleton's kind is "skeleton" and is written last).
        options: the shard and whether failed inputs run again.
        manifest_dir: where this shard's manifest is (``options.manifest_name``).

    Raises:
        InputError: no input, or two inputs that would write the same output (``a.obj`` and
            ``a.ply`` in one folder).
    """
    jobs = []
    files = [folder] if folder.is_file() else inputs(folder, formats)
    base = folder.parent if folder.is_file() else folder
    for f in files:
        name = f.relative_to(base).as_posix()
        if shard_of(name, options.shards) != options.shard:
            continue
        stem = name[: -len(f.suffix)] if f.suffix else name
        jobs.append(Job(f, name, {kind: join(root, stem + suffix) for kind, (root, suffix) in outputs.items()}))
    seen: dict[str, str] = {}
    for job in jobs:
        for out in job.outputs.values():
            if out in seen:
                raise InputError(f"{seen[out]} and {job.name} would both write {out}: rename one of them")
            seen[out] = job.name
    manifest = manifest_dir / options.manifest_name
    before = latest_records(manifest)
    todo, done, failed = [], [], []
    for job in jobs:
        if all(exists(out) for out in job.outputs.values()):
            done.append(job)
        elif before.get(job.name, {}).get("status") == "failed" and not options.retry_failed:
            failed.append(job)
        else:
            todo.append(job)
    return Plan(todo, done, failed, manifest, len(jobs))
