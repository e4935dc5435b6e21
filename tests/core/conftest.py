"""Fixtures of the engine tests; the shapes themselves are in ``shapes.py``."""

from __future__ import annotations

import numpy as np
import pytest

from tests.support.shapes import capsule_points


@pytest.fixture(scope="session")
def capsule() -> np.ndarray:
    return capsule_points()
