"""The learned orientation vote: a small network that reads a point's neighbourhood and its two
hand-made votes (``orient``) and says which side of its axis is outside.

Inputs, per point ``i`` of ``P`` (``orient.head_inputs``): for each of its ``K`` nearest
neighbours ``j``, the distance from ``i``'s axis and the offset along it (in local spacings),
and ``j``'s visibility and curvature votes signed to ``i``'s axis, ``(P, K, 4)``; and ``i``'s own
two votes and the ratios of its neighbourhood's principal spreads, ``(P, 4)``. The network is
a PointNet-style shared MLP over the neighbours (4 -> H -> H, ReLU), max- and mean-pooled, with
the point's scalars, then an MLP (2H + 4 -> H -> 1). It is antisymmetric by construction: the
logit is ``g(x) - g(x')`` where ``x'`` is the same neighbourhood seen with the axis reversed
(offsets and votes negated), so reversing the axis reverses the vote exactly, as it must.

Trained on the training split of the ShapeNet data (``tools/train_orient.py``; the data's
normals give each point's side) and run here in numpy (no torch). The weights are
``weights/orient_head.npz``; the model card says how they were made.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import WeightsError
from ..geometry.measure import group_max, group_mean

DEFAULT_HEAD = Path(__file__).resolve().parents[2] / "weights" / "orient_head.npz"
NEIGHBOUR_FLIP = np.array([1.0, -1.0, -1.0, -1.0], np.float32)  # distance from the axis, offset, two votes
POINT_FLIP = np.array([-1.0, -1.0, 1.0, 1.0], np.float32)  # two votes, two spread ratios
LAYERS = ("a1", "a2", "b1", "b2")  # neighbour MLP, then point MLP; each a weight (in, out) and a bias (out,)


@dataclass(frozen=True)
class OrientHead:
    """The head's weights: ``layers`` maps each of ``LAYERS`` to its weight ``(in, out)`` and
    bias ``(out,)`` float32 arrays."""

    layers: dict[str, tuple[np.ndarray, np.ndarray]]

    @classmethod
    def load(cls, path: Path | str = DEFAULT_HEAD) -> OrientHead:
        """Read ``path`` (an ``.npz`` with ``<layer>.weight`` and ``<layer>.bias``).

        Raises:
            WeightsError: naming the file, when it is missing or does not hold the head.
        """
        try:
            with np.load(path) as blob:
                weights = {k: np.ascontiguousarray(blob[f"{k}.weight"], np.float32) for k in LAYERS}
                layers = {k: (weights[k], np.asarray(blob[f"{k}.bias"], np.float32)) for k in LAYERS}
        except FileNotFoundError as e:
            raise WeightsError(f"orientation head file not found: {path}") from e
        except (KeyError, ValueError, OSError) as e:
            raise WeightsError(f"orientation head file is corrupt or unreadable: {path} ({e})") from e
        return cls(layers)

    def _half(self, neighbours: np.ndarray, point: np.ndarray) -> np.ndarray:
        (w1, b1), (w2, b2), (w3, b3), (w4, b4) = (self.layers[k] for k in LAYERS)
        p, k, c = neighbours.shape
        f = neighbours.reshape(p * k, c) @ w1  # one 2D product (BLAS), not P small ones
        f += b1
        np.maximum(f, 0, out=f)  # in place: the (P K, H) temporaries are the cost here
        f = f @ w2
        f += b2
        np.maximum(f, 0, out=f)
        f = f.reshape(p, k, -1)  # (P, K, H)
        g = np.concatenate([group_max(f), group_mean(f), point], 1) @ w3
        g += b3
        return (np.maximum(g, 0, out=g) @ w4 + b4)[:, 0]

    def logit(self, neighbours: np.ndarray, point: np.ndarray) -> np.ndarray:
        """``(P,)`` log-odds that the outside is along ``+axis``, from the inputs
        ``(P, K, 4)`` and ``(P, 4)`` float32 (module docstring)."""
        neighbours = np.asarray(neighbours, np.float32)
        point = np.asarray(point, np.float32)
        return self._half(neighbours, point) - self._half(neighbours * NEIGHBOUR_FLIP, point * POINT_FLIP)

    def vote(self, neighbours: np.ndarray, point: np.ndarray) -> np.ndarray:
        """``(P,)`` in [-1, 1]: ``2 sigmoid(logit) - 1``, +1 for a sure outside along ``+axis``."""
        return np.tanh(self.logit(neighbours, point).astype(np.float64) / 2)


@functools.cache
def bundled_head() -> OrientHead:
    """The bundled head, read once."""
    return OrientHead.load(DEFAULT_HEAD)
