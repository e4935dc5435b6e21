"""The trained networks' inference in plain numpy, from the same model file as the torch path.

The default on the CPU (``inference.load_network``): as fast as torch's fused forward, and a
session's first click does not import torch; the only backend where no CPU torch wheel exists
for the platform (Linux x64 with Blender's Python 3.13). Eval mode only:
every BatchNorm is folded into the 1x1 convolution or linear layer before it, dropout is the
identity. The layers follow ``model.py`` (PointNet++ multi-scale grouping with ball query,
shared MLP and softmax; the residual GCN auto-encoder); ``tests/core/test_numpy_net.py`` checks
the outputs against torch.
"""

from __future__ import annotations

from contextlib import AbstractContextManager, nullcontext
from dataclasses import dataclass

import numpy as np

from ..errors import InternalError, WeightsError
from ..geometry.measure import group_max, sphere_radii
from ..geometry.point_ops import (
    nearest_candidates,
    nearest_distance,
    nearest_neighbours,
    square_distance,
    within_ball,
)
from .config import ModelConfig

BN_EPS = 1e-5  # torch.nn.BatchNorm's default, which model.py uses


@dataclass
class NetworkOutput:
    """The skeletal point network's output for one cloud, in the normalized frame (float32):
    centers ``(N, 3)``, radii ``(N,)``, the convex combination W ``(K', N)`` (columns sum to 1),
    context points P' ``(K', 3)`` and their features F ``(K', D)`` (as ``model.SkeletalPrediction``)."""

    centers: np.ndarray
    radii: np.ndarray
    combination: np.ndarray
    context_xyz: np.ndarray
    context_features: np.ndarray

    def node_features(self) -> np.ndarray:
        """GAE input ``[C, R, WᵀF]`` ``(N, 4 + D)`` (as ``model.node_features``)."""
        return np.concatenate([self.centers, self.radii[:, None], self.combination.T @ self.context_features], 1)


Layer = tuple[np.ndarray, np.ndarray]  # (in, out) matrix and (out,) bias, float32


def _folded(state: dict, weight: str, norm: str | None, bias: str | None = None) -> Layer:
    """A bias-free layer's weight ``(out, in[, 1, 1])`` with the eval-mode BatchNorm ``norm``
    after it folded in, as an ``(in, out)`` matrix and an ``(out,)`` bias."""
    w = np.asarray(state[f"{weight}.weight"], np.float64).reshape(state[f"{weight}.weight"].shape[0], -1)
    b = np.asarray(state[f"{bias}.bias"], np.float64) if bias else np.zeros(len(w))
    if norm is not None:
        scale = np.asarray(state[f"{norm}.weight"], np.float64) / np.sqrt(
            np.asarray(state[f"{norm}.running_var"], np.float64) + BN_EPS
        )
        w = w * scale[:, None]
        b = (b - np.asarray(state[f"{norm}.running_mean"], np.float64)) * scale + np.asarray(
            state[f"{norm}.bias"], np.float64
        )
    return np.ascontiguousarray(w.T, np.float32), b.astype(np.float32)


def _check_chain(name: str, layers: list[Layer], width: int, dims: tuple[int, ...]) -> None:
    """``layers`` map ``width`` inputs through ``dims`` outputs (``WeightsError`` naming ``name`` otherwise)."""
    for j, ((w, b), d) in enumerate(zip(layers, dims, strict=True)):
        if w.shape != (width, d) or b.shape != (d,):
            raise WeightsError(f"{name}, layer {j}: weight {w.shape}, bias {b.shape}; the config gives ({width}, {d})")
        width = d


def _mlp(x: np.ndarray, layers: list[Layer]) -> np.ndarray:
    """Shared 1x1 layers with ReLU on ``(..., in)`` rows, as one matrix product per layer over all
    the rows (numpy multiplies a stack of matrices one at a time: twice as slow)."""
    shape = x.shape
    x = x.reshape(-1, shape[-1])
    for w, b in layers:
        x = x @ w
        x += b
        np.maximum(x, 0, out=x)
    return x.reshape(*shape[:-1], x.shape[-1])


def _grouped_mlp(
    xyz: np.ndarray, centers: np.ndarray, feats: np.ndarray | None, idx: np.ndarray, radius: float, layers: list[Layer]
) -> np.ndarray:
    """The shared MLP of one scale on each center's group ``idx`` ``(S, k)`` of points ``xyz``
    ``(M, 3)`` with features ``feats`` ``(M, C)`` (or none), max-pooled over the group ->
    ``(S, C')``. The first layer is linear in ``[offset / radius, feature]``, so its feature part
    is applied to the M points once and gathered, not to the S k grouped copies (paper §3.1's
    set abstraction; the same sums in another order)."""
    local = (xyz[idx] - centers[:, None]) / np.float32(radius)  # (S, k, 3)
    if feats is None:
        return group_max(_mlp(local, layers))
    (w, b), rest = layers[0], layers[1:]
    per_point = feats @ w[3:]
    per_point += b
    h = (local.reshape(-1, 3) @ w[:3]).reshape(*idx.shape, -1)
    h += per_point[idx]
    np.maximum(h, 0, out=h)
    return group_max(_mlp(h, rest))


class NumpyPoint2Skeleton:
    """The skeletal point network and the GAE of ``model.Point2Skeleton`` for one cloud."""

    backend = "numpy"

    def __init__(self, config: ModelConfig, state: dict, meta: dict | None = None):
        """``state``: the model's ``state_dict`` as numpy arrays. Raises KeyError (a layer
        missing) or ``WeightsError`` (a shape the config does not give) when it does not match
        ``config``."""
        self.config, self.meta = config, dict(meta or {})
        self.levels: list[list[list[Layer]]] = []
        for li, lv in enumerate(config.levels):
            scales = []
            for si, dims in enumerate(lv.mlps):
                pre = f"points.levels.{li}.mlps.{si}"
                scales.append([_folded(state, f"{pre}.{3 * j}", f"{pre}.{3 * j + 1}") for j in range(len(dims))])
            self.levels.append(scales)
        hidden = len(config.head)
        self.head = [_folded(state, f"points.head.{3 * j}", f"points.head.{3 * j + 1}") for j in range(hidden)]
        last = f"points.head.{3 * hidden + 1}"
        self.logits = _folded(state, last, None, bias=last)
        self.gcn: list[tuple[Layer, np.ndarray | None]] = []
        prev = 4 + config.feature_dim
        for i, d in enumerate(config.gcn):
            is_last = i == len(config.gcn) - 1
            layer = _folded(state, f"gae.weights.{i}", None if is_last else f"gae.norms.{i}")
            skip = None if prev == d or is_last else _folded(state, f"gae.skips.{i}", None)[0]
            self.gcn.append((layer, skip))
            prev = d
        self._check()

    def _check(self) -> None:
        """Every layer's shape is what the config gives (``WeightsError`` otherwise), checked without
        running the network: input and output widths chain through the levels, the head and the GAE."""
        if not self.levels:
            raise WeightsError("the model has no set-abstraction levels")
        if not self.gcn:
            raise WeightsError("the GAE has no layers")
        channels = 0
        for li, (lv, scales) in enumerate(zip(self.config.levels, self.levels)):
            for si, (dims, layers) in enumerate(zip(lv.mlps, scales)):
                _check_chain(f"level {li} scale {si}", layers, channels + 3, dims)
            channels = sum(m[-1] for m in lv.mlps)
        _check_chain("head", [*self.head, self.logits], 2 * channels, (*self.config.head, self.config.skeletal_points))
        _check_chain("GAE", [layer for layer, _ in self.gcn], 4 + channels, self.config.gcn)
        for i, ((w, _), skip) in enumerate(self.gcn):
            if skip is not None and skip.shape != w.shape:
                raise WeightsError(f"GAE skip {i}: weight {skip.shape}; its layer's is {w.shape}")

    def predict(self, points: np.ndarray) -> NetworkOutput:
        """``points`` ``(K, 3)`` float32, normalized and farthest-point ordered (``prepare``)."""
        xyz = np.ascontiguousarray(points, np.float32)
        feats = None
        for lv, scales in zip(self.config.levels, self.levels):
            centers = xyz[: lv.npoint]
            k = max(lv.nsamples)  # one search for every scale
            near, near_sq = nearest_neighbours(square_distance(centers, xyz), k, nearest_candidates(centers, xyz, k))
            outs = []
            for radius, k, layers in zip(lv.radii, lv.nsamples, scales):
                idx = within_ball(near[:, :k], near_sq[:, :k], radius)  # (S, k): the ball query
                outs.append(_grouped_mlp(xyz, centers, feats, idx, radius, layers))
            xyz, feats = centers, np.concatenate(outs, axis=-1)
        if feats is None:
            raise InternalError("the model has no set-abstraction levels (its check lets none through)")
        glob = np.broadcast_to(feats.max(axis=0), feats.shape)
        h = _mlp(np.concatenate([feats, glob], axis=-1), self.head)
        logits = h @ self.logits[0] + self.logits[1]  # (K', N)
        logits -= logits.max(axis=0, keepdims=True)
        combination = np.exp(logits)
        combination /= combination.sum(axis=0, keepdims=True)  # softmax over the K' context points
        centers = combination.T @ xyz
        closest, _ = nearest_distance(xyz, centers)
        return NetworkOutput(centers, sphere_radii(combination, closest.astype(np.float32)), combination, xyz, feats)

    def link_logits(self, features: np.ndarray, adjacency: np.ndarray) -> np.ndarray:
        """GAE link logits ``(N, N)`` from node features ``(N, F)`` and 0/1 links ``(N, N)``."""
        a = adjacency.astype(np.float32) + np.eye(len(adjacency), dtype=np.float32)
        d = 1 / np.sqrt(a.sum(-1))
        a = d[:, None] * a * d[None, :]
        x = np.asarray(features, np.float32)
        for i, ((w, b), skip) in enumerate(self.gcn):
            h = a @ (x @ w)
            if i == len(self.gcn) - 1:
                return h @ h.T
            h += b
            h += x if skip is None else x @ skip
            x = np.maximum(h, 0)
        raise InternalError("the GAE has no layers (its check lets none through)")

    def threads(self, n: int) -> AbstractContextManager[None]:
        """numpy's BLAS keeps its own thread count: nothing to set."""
        return nullcontext()
