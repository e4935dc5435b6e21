"""The ShapeNet training file, its per-category validation split and training augmentation."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

DEFAULT_DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "shapenet8_train.npz"
SPLIT_SEED = 2021
VAL_FRACTION = 1 / 6

# The 24 proper rotations of the cube: signed axis permutations with determinant +1. They keep
# the axis-aligned bounding box, so a rotated shape stays in the normalized frame.
_PERMS = np.array([[0, 1, 2], [1, 2, 0], [2, 0, 1], [0, 2, 1], [2, 1, 0], [1, 0, 2]])
_SIGNS = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
_ALL = (np.eye(3)[_PERMS][:, None] * _SIGNS[None, :, :, None]).reshape(-1, 3, 3)
CUBE_ROTATIONS = _ALL[np.isclose(np.linalg.det(_ALL), 1.0)].astype(np.float32)


@dataclass
class ShapeSet:
    """Shapes ``points`` ``(S, 2000, 3)`` float32 in the normalized frame, with their normals."""

    points: np.ndarray
    normals: np.ndarray
    ids: np.ndarray
    categories: np.ndarray


def normalize(points: np.ndarray) -> np.ndarray:
    """Center ``(..., M, 3)`` shapes on their bounding box and scale the longest side to [-1, 1]."""
    lo, hi = points.min(-2, keepdims=True), points.max(-2, keepdims=True)
    half = (hi - lo).max(-1, keepdims=True) / 2
    return ((points - (lo + hi) / 2) / np.maximum(half, 1e-12)).astype(np.float32)


def split_indices(categories: np.ndarray, seed: int = SPLIT_SEED) -> tuple[np.ndarray, np.ndarray]:
    """Train and validation indices; the first ``VAL_FRACTION`` of each category, shuffled, is validation."""
    rng = np.random.default_rng(seed)
    val = []
    for cat in sorted(set(categories.tolist())):
        idx = np.flatnonzero(categories == cat)
        val.append(rng.permutation(idx)[: round(len(idx) * VAL_FRACTION)])
    val = np.sort(np.concatenate(val))
    train = np.setdiff1d(np.arange(len(categories)), val)
    return train, val


def load(path: Path = DEFAULT_DATA, split: str = "train") -> ShapeSet:
    """Load the ``train`` or ``val`` split, normalized."""
    d = np.load(path)
    cats = d["categories"]
    train, val = split_indices(cats)
    idx = {"train": train, "val": val, "all": np.arange(len(cats))}[split]
    return ShapeSet(
        points=normalize(d["points"][idx].astype(np.float32)),
        normals=d["normals"][idx].astype(np.float32) / 127.0,
        ids=d["ids"][idx],
        categories=cats[idx],
    )


def first_per_category(categories: np.ndarray, count: int | None) -> np.ndarray:
    """Indices of the first ``count`` shapes of each category (sorted by name); all when None."""
    if not count:
        return np.arange(len(categories))
    return np.concatenate([np.flatnonzero(categories == c)[:count] for c in sorted(set(categories.tolist()))])


def augment(
    points: np.ndarray, normals: np.ndarray, rng: np.random.Generator, scale: float = 0.15
) -> tuple[np.ndarray, np.ndarray]:
    """Random cube rotation and anisotropic scaling of ``(B, M, 3)`` shapes, renormalized, and
    their ``(B, M, 3)`` normals transformed to match (zero normals stay zero)."""
    rot = CUBE_ROTATIONS[rng.integers(len(CUBE_ROTATIONS), size=len(points))]
    s = rng.uniform(1 - scale, 1 + scale, size=(len(points), 1, 3)).astype(np.float32)
    n = np.einsum("bmj,bkj->bmk", normals, rot) / s  # normals transform by the inverse transpose
    n /= np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), 1e-12)
    return normalize(np.einsum("bmj,bkj->bmk", points, rot) * s), n.astype(np.float32)
