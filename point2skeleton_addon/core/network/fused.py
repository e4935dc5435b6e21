"""The skeletal point network's eval-mode forward in torch with its layers fused, for inference.

``model.SkeletalPointNet`` is the network as trained: 1x1 convolutions on ``(B, C, S, k)``
groups, each followed by a BatchNorm. At inference the BatchNorms are constants, so each is
folded into the layer before it (``numpy_net``'s folding), the groups stay channels-last so that
every layer is one matrix product over all the grouped rows and the max-pool runs along a
contiguous axis, and the first layer of a scale, linear in ``[offset / radius, feature]``, applies
its feature part to the level's points once, then gathers it, instead of to each of the S k
grouped copies. The ball query searches a KD-tree's candidates (``point_ops.nearest_candidates``)
and gives the same neighbours as the model's whole rows. One cloud, any torch device for the
layers; ``tests/core/test_numpy_net.py`` checks it against the model.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import Tensor

from ..geometry.point_ops import nearest_candidates
from ..geometry.point_ops import nearest_neighbours as nearest_in_rows
from .config import ModelConfig
from .numpy_net import Layer, NetworkOutput, NumpyPoint2Skeleton
from .ops import nearest_distance, square_distance, within_ball

TorchLayer = tuple[Tensor, Tensor]  # (in, out) matrix and (out,) bias


class FusedPointNet:
    """The skeletal point network of a ``model.Point2Skeleton`` (its ``state_dict`` and config),
    fused for inference on ``device``."""

    def __init__(self, config: ModelConfig, state: dict[str, Tensor], device: torch.device):
        folded = NumpyPoint2Skeleton(config, {k: v.detach().cpu().numpy() for k, v in state.items()})
        self.config, self.device = config, device

        def move(layers: list[Layer]) -> list[TorchLayer]:
            return [(torch.from_numpy(w).to(device), torch.from_numpy(b).to(device)) for w, b in layers]

        self.levels = [[move(layers) for layers in scales] for scales in folded.levels]
        self.head = move(folded.head)
        self.logits = move([folded.logits])[0]

    def predict(self, points: np.ndarray) -> NetworkOutput:
        """``points`` ``(K, 3)`` float32, normalized and farthest-point ordered (``prepare``)."""
        cloud = np.ascontiguousarray(points, np.float32)
        with torch.inference_mode():
            xyz = torch.from_numpy(cloud).to(self.device)
            feats: Tensor | None = None
            for lv, scales in zip(self.config.levels, self.levels):
                centers = xyz[: lv.npoint]
                near, near_sq = self._search(centers, xyz, max(lv.nsamples))
                outs = []
                for radius, k, layers in zip(lv.radii, lv.nsamples, scales):
                    idx = within_ball(near[:, :k], near_sq[:, :k], radius)  # (S, k): the ball query
                    outs.append(_grouped_mlp(xyz, centers, feats, idx, radius, layers))
                xyz, feats = centers, torch.cat(outs, dim=-1)
            assert feats is not None  # the config has at least one level (NumpyPoint2Skeleton checks)
            h = torch.cat([feats, feats.amax(dim=0, keepdim=True).expand_as(feats)], dim=-1)
            for w, b in self.head:
                h = torch.addmm(b, h, w).relu_()
            combination = torch.addmm(self.logits[1], h, self.logits[0]).softmax(dim=0)  # (K', N) over the K'
            centers = combination.T @ xyz
            closest, _ = nearest_distance(xyz[None], centers[None])
            radii = (combination.T @ closest[0, :, None])[:, 0]
            return NetworkOutput(*(t.cpu().numpy() for t in (centers, radii, combination, xyz, feats)))

    def _search(self, centers: Tensor, xyz: Tensor, k: int) -> tuple[Tensor, Tensor]:
        """The ``k`` nearest of ``xyz`` ``(M, 3)`` to each center ``(S, 3)`` and their squared
        distances, nearest first, ties by index: ``ops.nearest_neighbours``' result, ranked by the
        same float32 squared distances."""
        d2 = square_distance(centers[None], xyz[None])[0].cpu().numpy()
        c, p = centers.cpu().numpy(), xyz.cpu().numpy()
        near, near_sq = nearest_in_rows(d2, k, nearest_candidates(c, p, k))
        return torch.from_numpy(near).to(self.device), torch.from_numpy(near_sq).to(self.device)


def _grouped_mlp(
    xyz: Tensor, centers: Tensor, feats: Tensor | None, idx: Tensor, radius: float, layers: list[TorchLayer]
) -> Tensor:
    """One scale's shared MLP on each center's group ``idx`` ``(S, k)``, max-pooled -> ``(S, C')``
    (``numpy_net._grouped_mlp``)."""
    local = ((xyz[idx] - centers[:, None]) / radius).reshape(-1, 3)  # (S k, 3)
    rest = layers
    if feats is None:
        h = local
    else:
        (w, b), rest = layers[0], layers[1:]
        per_point = torch.addmm(b, feats, w[3:])
        h = (local @ w[:3]).add_(per_point[idx].reshape(-1, w.shape[1])).relu_()
    for w, b in rest:
        h = torch.addmm(b, h, w).relu_()
    return h.view(*idx.shape, -1).amax(dim=1)
