"""Train the learned orientation vote (``core/orient_head.py``) on the ShapeNet training split.

Each training shape is prepared as the engine prepares a bare cloud (``prepare_points``, its
neighbour search), and each point gets the head's inputs (``orient.head_inputs``: its
neighbourhood and the two hand-made votes) and, from the data's normals, the side of its axis
that is outside; the loss is the binary cross-entropy weighted by |axis . normal| (a point whose
axis lies in the surface says little). The validation split is never seen; the script prints the
share of its points (axis within 60 degrees of the data's normal) whose vote has the right sign,
against the sign of the hand votes' sum. A checkpoint after every epoch (``--checkpoint``) is
resumed automatically.

    # all 4919 shapes, every 2nd prepared point, 8 epochs, H = 16 (about 10 minutes here)
    python -m tools.train_orient --out point2skeleton_addon/weights/orient_head.npz
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import torch
from scipy.spatial import cKDTree
from tqdm import tqdm

from point2skeleton_addon.core.geometry.neighbours import Neighbours
from point2skeleton_addon.core.surface import orient
from point2skeleton_addon.core.surface.orient_head import LAYERS, NEIGHBOUR_FLIP, POINT_FLIP
from point2skeleton_addon.core.surface.prepare import prepare_points
from tools import shapenet

INPUT_POINTS, FIRST_LEVEL = 2000, 512  # as the bundled model prepares its input (engine.skeletonize)


class Head(torch.nn.Module):
    """The torch twin of ``orient_head.OrientHead`` (same layers, same antisymmetry)."""

    def __init__(self, hidden: int) -> None:
        super().__init__()
        self.a1, self.a2 = torch.nn.Linear(4, hidden), torch.nn.Linear(hidden, hidden)
        self.b1, self.b2 = torch.nn.Linear(2 * hidden + 4, hidden), torch.nn.Linear(hidden, 1)
        self.register_buffer("neighbour_flip", torch.from_numpy(NEIGHBOUR_FLIP))
        self.register_buffer("point_flip", torch.from_numpy(POINT_FLIP))

    def half(self, neighbours: torch.Tensor, point: torch.Tensor) -> torch.Tensor:
        f = torch.relu(self.a2(torch.relu(self.a1(neighbours))))
        g = torch.cat([f.max(1).values, f.mean(1), point], 1)
        return self.b2(torch.relu(self.b1(g)))[:, 0]

    def forward(self, neighbours: torch.Tensor, point: torch.Tensor) -> torch.Tensor:
        return self.half(neighbours, point) - self.half(neighbours * self.neighbour_flip, point * self.point_flip)


def shape_examples(points: np.ndarray, normals: np.ndarray, every: int = 1) -> tuple[np.ndarray, ...]:
    """The head's inputs ``(P', K, 4)``, ``(P', 4)``, label ``(P',)`` (1: outside along +axis) and
    weight ``(P',)`` (|axis . normal|) of one shape ``(M, 3)`` with its normals ``(M, 3)``: every
    ``every``-th of its ``P`` prepared points (farthest-point order, so still spread over the shape)."""
    prep = prepare_points(points, INPUT_POINTS, FIRST_LEVEL, seed=0)
    p = prep.points.astype(np.float64)
    source = (np.asarray(points, np.float64) - prep.offset) / prep.scale
    n = np.asarray(normals, np.float64)[cKDTree(source).query(p)[1]]
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
    votes = orient.LocalVotes.of(p, Neighbours.of(p))
    neighbours, point = orient.head_inputs(p, votes)
    dot = (votes.axis * n).sum(1)
    keep = slice(None, None, every)
    return neighbours[keep], point[keep], (dot[keep] > 0).astype(np.float32), np.abs(dot[keep]).astype(np.float32)


def examples(data: shapenet.ShapeSet, idx: np.ndarray, every: int = 1) -> tuple[torch.Tensor, ...]:
    parts = [shape_examples(data.points[i], data.normals[i], every) for i in tqdm(idx, desc="features", unit="shape")]
    return tuple(torch.from_numpy(np.concatenate([part[k] for part in parts])) for k in range(4))


def export(model: Head, path: Path) -> None:
    """Write the weights as ``orient_head.OrientHead.load`` reads them (weights as (in, out))."""
    arrays = {}
    for name in LAYERS:
        layer = getattr(model, name)
        arrays[f"{name}.weight"] = np.ascontiguousarray(layer.weight.detach().numpy().T, np.float32)
        arrays[f"{name}.bias"] = layer.bias.detach().numpy().astype(np.float32)
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez(path, **arrays)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, default=shapenet.DEFAULT_DATA)
    ap.add_argument("--shapes", type=int, default=0, help="training shapes (a seeded random subset; 0: all)")
    ap.add_argument("--every", type=int, default=2, help="train on every n-th prepared point of a shape")
    ap.add_argument("--val-per-category", type=int, default=10)
    ap.add_argument("--epochs", type=int, default=8)
    ap.add_argument("--hidden", type=int, default=16)
    ap.add_argument("--batch", type=int, default=4096)
    ap.add_argument("--lr", type=float, default=3e-3)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--checkpoint", type=Path, default=Path("tools/checkpoints/train_orient.pt"))
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args(argv)
    torch.manual_seed(0)
    torch.set_num_threads(args.threads)

    train = shapenet.load(args.data, "train")
    val = shapenet.load(args.data, "val")
    chosen = np.random.default_rng(0).permutation(len(train.points))[: args.shapes or None]
    tn, tp, ty, tw = examples(train, chosen, args.every)
    vn, vp, vy, vw = examples(val, shapenet.first_per_category(val.categories, args.val_per_category))
    scored = vw > 0.5
    hand = ((vp[:, 0] + vp[:, 1] > 0).float() == vy)[scored].float().mean().item()

    model = Head(args.hidden)
    opt = torch.optim.Adam(model.parameters(), args.lr)
    per_epoch = len(ty) // args.batch
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, args.lr, total_steps=args.epochs * per_epoch)
    start = 0
    if args.checkpoint.exists():
        state = torch.load(args.checkpoint, weights_only=True)
        model.load_state_dict(state["model"])
        opt.load_state_dict(state["opt"])
        sched.load_state_dict(state["sched"])
        start = int(state["epoch"])
        print(f"resumed from {args.checkpoint} after epoch {start}")
    print(f"{len(ty)} training points from {len(chosen)} shapes; validation: hand votes right on {hand:.2%}")
    for epoch in range(start, args.epochs):
        begin = time.perf_counter()
        order = torch.randperm(len(ty), generator=torch.Generator().manual_seed(epoch))
        for k in tqdm(range(per_epoch), desc=f"epoch {epoch}", unit="batch", leave=False):
            j = order[k * args.batch : (k + 1) * args.batch]
            loss = torch.nn.functional.binary_cross_entropy_with_logits(model(tn[j], tp[j]), ty[j], weight=tw[j])
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
        with torch.no_grad():
            right = ((model(vn, vp) > 0).float() == vy)[scored].float().mean().item()
        seconds = time.perf_counter() - begin
        print(f"epoch {epoch}: loss {loss.item():.4f}, validation right {right:.2%} ({seconds:.0f} s)")
        args.checkpoint.parent.mkdir(parents=True, exist_ok=True)
        state = {"model": model.state_dict(), "opt": opt.state_dict(), "sched": sched.state_dict(), "epoch": epoch + 1}
        torch.save(state, args.checkpoint)
    export(model, args.out)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
