"""Point2Skeleton networks (paper §3.1, §3.2 and appendix), in pure PyTorch.

``SkeletalPointNet`` maps K input points to N skeletal spheres by a convex combination of
the K' context points of a PointNet++ encoder. ``GraphAutoEncoder`` predicts links between
the skeletal points with a residual GCN and an inner-product decoder.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import torch
from torch import Tensor, nn

from ..geometry.measure import sphere_radii
from .config import LevelConfig, ModelConfig
from .ops import gather, nearest_distance, nearest_neighbours, within_ball


def _mlp2d(dims: tuple[int, ...]) -> nn.Sequential:
    layers: list[nn.Module] = []
    for a, b in zip(dims[:-1], dims[1:]):
        layers += [nn.Conv2d(a, b, 1, bias=False), nn.BatchNorm2d(b), nn.ReLU(inplace=True)]
    return nn.Sequential(*layers)


class SetAbstractionMSG(nn.Module):
    """PointNet++ set abstraction with multi-scale grouping.

    The centroids are the first ``npoint`` points of the (FPS-ordered) input, so no sampling
    happens here.
    """

    def __init__(self, level: LevelConfig, in_channels: int):
        super().__init__()
        self.npoint = level.npoint
        self.radii = level.radii
        self.nsamples = level.nsamples
        self.mlps = nn.ModuleList(_mlp2d((in_channels + 3, *m)) for m in level.mlps)

    def forward(self, xyz: Tensor, features: Tensor | None) -> tuple[Tensor, Tensor]:
        """``xyz`` ``(B, M, 3)``, ``features`` ``(B, M, C)`` or None -> ``(B, S, 3)``, ``(B, S, C')``."""
        centers = xyz[:, : self.npoint]
        outs = []
        near, near_sq = nearest_neighbours(centers, xyz, max(self.nsamples))  # one search for every scale
        for radius, k, mlp in zip(self.radii, self.nsamples, self.mlps):
            idx = within_ball(near[..., :k], near_sq[..., :k], radius)  # (B, S, k): the ball query
            local = (gather(xyz, idx) - centers[:, :, None]) / radius
            if features is not None:
                local = torch.cat([local, gather(features, idx)], dim=-1)
            h = mlp(local.permute(0, 3, 1, 2))  # (B, C', S, k)
            outs.append(h.amax(dim=-1))
        return centers, torch.cat(outs, dim=1).transpose(1, 2)


@dataclass
class SkeletalPrediction:
    """Network output for a batch, in the normalized frame.

    centers ``(B, N, 3)``, radii ``(B, N)``, combination W ``(B, K', N)`` (columns sum to 1),
    context_xyz P' ``(B, K', 3)``, context_features F ``(B, K', D)``.
    """

    centers: Tensor
    radii: Tensor
    combination: Tensor
    context_xyz: Tensor
    context_features: Tensor


class SkeletalPointNet(nn.Module):
    """PointNet++ encoder, shared MLP and softmax giving the convex combination W."""

    def __init__(self, config: ModelConfig):
        super().__init__()
        self.config = config
        levels, channels = [], 0
        for lv in config.levels:
            levels.append(SetAbstractionMSG(lv, channels))
            channels = sum(m[-1] for m in lv.mlps)
        self.levels = nn.ModuleList(levels)
        dims = (2 * channels, *config.head)
        head: list[nn.Module] = []
        for a, b in zip(dims[:-1], dims[1:]):
            head += [nn.Conv1d(a, b, 1, bias=False), nn.BatchNorm1d(b), nn.ReLU(inplace=True)]
        head += [nn.Dropout(config.dropout), nn.Conv1d(dims[-1], config.skeletal_points, 1)]
        self.head = nn.Sequential(*head)

    def forward(self, points: Tensor) -> SkeletalPrediction:
        """``points`` ``(B, K, 3)``, normalized and FPS-ordered (see ``ops.farthest_point_order``)."""
        xyz, feats = points, None
        for level in self.levels:
            xyz, feats = level(xyz, feats)
        assert feats is not None  # the config has at least one level
        global_feat = feats.amax(dim=1, keepdim=True).expand_as(feats)
        logits = self.head(torch.cat([feats, global_feat], dim=-1).transpose(1, 2))  # (B, N, K')
        combination = logits.softmax(dim=-1).transpose(1, 2)  # (B, K', N)
        centers = combination.transpose(1, 2) @ xyz
        closest, _ = nearest_distance(xyz, centers)  # D, (B, K')
        return SkeletalPrediction(centers, sphere_radii(combination, closest), combination, xyz, feats)


def normalize_adjacency(adj: Tensor) -> Tensor:
    """Symmetric normalization D^-1/2 (A + I) D^-1/2 of ``(B, N, N)`` adjacency matrices."""
    a = adj + torch.eye(adj.shape[-1], dtype=adj.dtype, device=adj.device)
    d = a.sum(-1).rsqrt()
    return d[..., :, None] * a * d[..., None, :]


class GraphAutoEncoder(nn.Module):
    """Residual GCN encoder with an inner-product decoder (appendix, "Graph AutoEncoder").

    ``X^l = ReLU(BN(Ã X^{l-1} W^{l-1}) + X^{l-1})`` for the hidden layers (a linear branch aligns
    widths when they change) and ``Z = Ã X^{L-1} W^{L-1}``; link logits are ``Z Zᵀ``.
    """

    def __init__(self, in_dim: int, dims: tuple[int, ...]):
        super().__init__()
        self.weights = nn.ModuleList()
        self.norms = nn.ModuleList()
        self.skips = nn.ModuleList()
        prev = in_dim
        for i, d in enumerate(dims):
            self.weights.append(nn.Linear(prev, d, bias=False))
            last = i == len(dims) - 1
            self.norms.append(nn.Identity() if last else nn.BatchNorm1d(d))
            self.skips.append(nn.Identity() if prev == d or last else nn.Linear(prev, d, bias=False))
            prev = d

    def encode(self, x: Tensor, adj: Tensor) -> Tensor:
        """``x`` ``(B, N, F)`` node features, ``adj`` ``(B, N, N)`` 0/1 -> latent ``Z`` ``(B, N, d)``."""
        a = normalize_adjacency(adj)
        last = len(self.weights) - 1
        for i, (w, bn, skip) in enumerate(zip(self.weights, self.norms, self.skips)):
            h = a @ w(x)
            if i == last:
                return h
            h = bn(h.transpose(1, 2)).transpose(1, 2)
            x = torch.relu(h + skip(x))
        return x

    def forward(self, x: Tensor, adj: Tensor) -> Tensor:
        """Link logits ``(B, N, N)``; ``sigmoid`` gives link probabilities."""
        z = self.encode(x, adj)
        return z @ z.transpose(1, 2)


def node_features(pred: SkeletalPrediction) -> Tensor:
    """GAE input ``[C, R, WᵀF]`` ``(B, N, 4 + D)``."""
    combined = pred.combination.transpose(1, 2) @ pred.context_features
    return torch.cat([pred.centers, pred.radii[..., None], combined], dim=-1)


class Point2Skeleton(nn.Module):
    """The skeletal point network and the GAE, saved and loaded together; ``meta``: the model
    card's fields (name, data, training history), set by ``weights.load_model``."""

    meta: dict[str, Any]

    def __init__(self, config: ModelConfig):
        super().__init__()
        self.config = config
        self.meta = {}
        self.points = SkeletalPointNet(config)
        self.gae = GraphAutoEncoder(4 + config.feature_dim, config.gcn)
