"""The package's errors: the user's (bad input, a bad model file) and the engine's own
(``InternalError``, a bug). Every other exception is a bug too."""

from __future__ import annotations

from pathlib import Path


class InputError(ValueError):
    """The input (geometry, a file, a setting) cannot be used; the message names the problem."""


class WeightsError(RuntimeError):
    """The model file is missing, unreadable or does not match the code."""


class DependencyError(RuntimeError):
    """A package the engine needs (trimesh, manifold3d) cannot be imported: the installation is
    broken, not the input; the message names the package and what to do."""


class InternalError(Exception):
    """An invariant of the engine does not hold: a bug to report, never the user's input (that is
    an ``InputError``), so it is not among ``USER_ERRORS`` and keeps its traceback."""


USER_ERRORS = (InputError, WeightsError, DependencyError, FileNotFoundError)
"""What the CLI, the batch script and the operators report in one line; anything else is a bug
and keeps its traceback."""


def readable_file(path: str | Path, formats: tuple[str, ...], what: str) -> tuple[Path, str]:
    """``path`` as a ``Path`` and its lower-case suffix, once it is one of ``formats`` and an
    existing file; else ``InputError`` naming the file and ``what`` it should hold."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in formats:
        raise InputError(f"{path.name}: cannot read {what} from '{suffix}' files (use {', '.join(formats)})")
    if not path.is_file():
        raise InputError(f"{path}: file not found")
    return path, suffix
