"""The real characters of ``../shared/data/characters`` (see its README), for the tests that read them."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh

CHARACTERS = Path(__file__).resolve().parents[3] / "shared" / "data" / "characters"


def real(path: str) -> tuple[np.ndarray, np.ndarray]:
    """The vertices ``(V, 3)`` float64 and faces ``(F, 3)`` int64 of the character mesh at
    ``path`` (relative to ``CHARACTERS``), as stored (trimesh, no processing); the test is
    skipped where the data is absent."""
    if not (CHARACTERS / path).exists():
        pytest.skip(f"the real characters are not here ({CHARACTERS / path} is absent)")
    m = trimesh.load_mesh(CHARACTERS / path, process=False)
    return np.asarray(m.vertices, dtype=np.float64), np.asarray(m.faces, dtype=np.int64)
