"""Atomic writes of a batch's outputs, to a local folder or an fsspec URL (a shared file system,
an object store): an output exists whole or not at all, so a killed run leaves no half file."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path


def is_url(target: str) -> bool:
    """Whether ``target`` is an fsspec URL (``s3://bucket/x``, ``file:///data``) rather than a path."""
    return "://" in target


def join(root: str, relative: str) -> str:
    """``root/relative`` for a folder or a URL."""
    return f"{root.rstrip('/')}/{relative}" if is_url(root) else str(Path(root) / relative)


def _filesystem(url: str):
    import fsspec  # the [cluster] extra: only URLs need it

    fs, path = fsspec.core.url_to_fs(url)
    return fs, path


def exists(target: str) -> bool:
    """Whether the output ``target`` (a path or a URL) has been written."""
    if is_url(target):
        fs, path = _filesystem(target)
        return bool(fs.exists(path))
    return Path(target).is_file()


def write_atomic(target: str, write: Callable[[Path], object]) -> None:
    """Write ``target`` by ``write(path)``, which writes a local file at ``path`` (same suffix),
    then move it into place in one step: a local rename, or an upload to ``target.part`` then a
    move on the remote file system. Nothing is left at ``target`` if ``write`` fails.

    Raises:
        OSError: the disk is full or not writable (the partial file is removed).
    """
    if is_url(target):
        suffix = Path(target.rsplit("/", 1)[-1]).suffix
        with tempfile.TemporaryDirectory() as tmp:
            local = Path(tmp) / f"output{suffix}"
            write(local)
            fs, path = _filesystem(target)
            fs.makedirs(path.rsplit("/", 1)[0], exist_ok=True)
            fs.put_file(str(local), path + ".part")
            fs.mv(path + ".part", path)
        return
    final = Path(target)
    final.parent.mkdir(parents=True, exist_ok=True)
    part = final.with_name(f".{final.stem}.part{final.suffix}")
    try:
        write(part)
        os.replace(part, final)
    except BaseException:
        part.unlink(missing_ok=True)
        raise
