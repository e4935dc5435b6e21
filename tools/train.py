"""Train Point2Skeleton in the paper's three phases (§4, "Implementation details").

1. ``pretrain``: the skeletal point network with the CD loss only;
2. ``skeletal``: the same network with L_skel = L_s + λ1 L_p + λ2 L_r;
3. ``gae``: the point network frozen, the graph auto-encoder with the masked balanced BCE.

Phase lengths are in epochs over the training split (fractions allowed). The run checkpoints
every ``--checkpoint-every`` steps and resumes from ``--checkpoint`` when it exists; the data
order and augmentation depend only on ``--seed`` and the step, so a resumed run matches an
uninterrupted one. Scale out with ``torchrun --nproc-per-node P -m tools.train ...``
(DistributedDataParallel; gloo on CPU, nccl on CUDA).

    python -m tools.train --config cpu --out point2skeleton_addon/weights/point2skeleton_cpu.pt
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import time
from pathlib import Path

import numpy as np
import torch
import torch.distributed as dist
from torch.nn.parallel import DistributedDataParallel
from tqdm import tqdm

from point2skeleton_addon.core.network.config import CONFIGS
from point2skeleton_addon.core.network.graph import initial_graph
from point2skeleton_addon.core.network.model import Point2Skeleton, node_features
from point2skeleton_addon.core.network.ops import farthest_first_order
from point2skeleton_addon.core.network.weights import save_model
from tools import losses, shapenet, synthetic

ROOT = Path(__file__).resolve().parents[1]

PHASES = ("pretrain", "skeletal", "gae")


def parse_args(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", type=Path, default=shapenet.DEFAULT_DATA)
    p.add_argument("--config", choices=sorted(CONFIGS), default="cpu")
    p.add_argument("--device", default="cpu")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--batch-size", type=int, default=8, help="per process")
    p.add_argument("--epochs", type=float, nargs=3, default=(1.0, 5.0, 2.0), metavar=("PRE", "SKEL", "GAE"))
    p.add_argument("--lr", type=float, default=1e-3, help="point network")
    p.add_argument("--lambda-point", type=float, default=losses.LAMBDA_POINT, help="λ1 of L_skel")
    p.add_argument(
        "--lambda-radius",
        type=float,
        default=losses.LAMBDA_RADIUS,
        help="λ2 of L_skel; larger values pull spheres off the surface left by CD pre-training",
    )
    p.add_argument(
        "--lambda-inside",
        type=float,
        default=0.0,
        help="weight of the inside hinge (losses.inside_loss, on the data's normals; 0: the paper)",
    )
    p.add_argument(
        "--lambda-medial",
        type=float,
        default=0.0,
        help="weight of the medial distillation (losses.medial_loss: spheres on the medial balls of the "
        "data's oriented points; 0: the paper)",
    )
    p.add_argument(
        "--init",
        type=Path,
        help="start a new run (no --checkpoint yet) from the model weights of this training checkpoint",
    )
    p.add_argument("--lr-gae", type=float, default=5e-4)
    p.add_argument("--checkpoint", type=Path, default=ROOT / "tools" / "checkpoints" / "train_last.pt")
    p.add_argument("--checkpoint-every", type=int, default=100, help="steps")
    p.add_argument("--out", type=Path, help="write the bundled model file here when done")
    p.add_argument("--max-steps", type=int, help="stop after this many steps (for tests)")
    p.add_argument("--limit-shapes", type=int, help="train on the first S training shapes only")
    p.add_argument(
        "--synthetic",
        type=float,
        default=0.0,
        help="fraction of each batch replaced by procedural shapes (tools/synthetic.py)",
    )
    p.add_argument("--threads", type=int, default=0, help="torch CPU threads (0: torch default)")
    p.add_argument("--report-weights", action="store_true", help="print a digest of each process's weights at the end")
    return p.parse_args(argv)


class Trainer:
    def __init__(self, args: argparse.Namespace):
        self.args = args
        self.distributed = "WORLD_SIZE" in os.environ and int(os.environ["WORLD_SIZE"]) > 1
        self.rank, self.world = 0, 1
        self.device = torch.device(args.device)
        if self.distributed:
            backend = "nccl" if self.device.type == "cuda" else "gloo"
            dist.init_process_group(backend)
            self.rank, self.world = dist.get_rank(), dist.get_world_size()
            if self.device.type == "cuda":
                self.device = torch.device("cuda", int(os.environ.get("LOCAL_RANK", 0)))
                torch.cuda.set_device(self.device)
        if args.threads:
            torch.set_num_threads(args.threads)
        torch.manual_seed(args.seed)
        self.config = CONFIGS[args.config]
        self.model = Point2Skeleton(self.config).to(self.device)

        data = shapenet.load(args.data, "train")
        pts = data.points[: args.limit_shapes] if args.limit_shapes else data.points
        nrm = data.normals[: len(pts)]
        pts, nrm = self.fps_reorder(pts, nrm)
        self.points, self.normals = torch.from_numpy(pts), torch.from_numpy(nrm)
        self.steps_per_epoch = max(1, len(self.points) // (args.batch_size * self.world))
        ends = np.cumsum([math.ceil(e * self.steps_per_epoch) for e in args.epochs])
        self.phase_ends = dict(zip(PHASES, ends.tolist()))
        self.total = int(ends[-1]) if args.max_steps is None else min(int(ends[-1]), args.max_steps)
        self.step = 0
        self.optimizers = {
            "points": torch.optim.Adam(self.model.points.parameters(), lr=args.lr),
            "gae": torch.optim.Adam(self.model.gae.parameters(), lr=args.lr_gae),
        }
        self.history: list[dict] = []
        self.resume()
        self.points_net = self.model.points
        self.gae_net = self.model.gae
        if self.distributed:
            self.points_net = DistributedDataParallel(self.model.points)
            self.gae_net = DistributedDataParallel(self.model.gae)

    def fps_reorder(self, pts: np.ndarray, normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Put each shape's first-level FPS sample first, as the encoder expects; normals follow."""
        n1 = self.config.levels[0].npoint
        out, out_n = np.empty_like(pts), np.empty_like(normals)
        for s in range(0, len(pts), 512):
            order = farthest_first_order(torch.from_numpy(pts[s : s + 512]), n1).numpy()
            out[s : s + 512] = np.take_along_axis(pts[s : s + 512], order[..., None], 1)
            out_n[s : s + 512] = np.take_along_axis(normals[s : s + 512], order[..., None], 1)
        return out, out_n

    def phase(self, step: int) -> str:
        return next(p for p in PHASES if step < self.phase_ends[p])

    def batch(self, step: int) -> tuple[torch.Tensor, torch.Tensor]:
        """The ``(B, K, 3)`` points and normals of this process at ``step``; depend on seed and step only."""
        epoch, within = divmod(step, self.steps_per_epoch)
        perm = np.random.default_rng((self.args.seed, epoch)).permutation(len(self.points))
        b = self.args.batch_size
        start = (within * self.world + self.rank) * b
        idx = perm[start : start + b]
        rng = np.random.default_rng((self.args.seed, epoch, within, self.rank))
        pts, nrm = self.points[idx].numpy(), self.normals[idx].numpy()
        n_syn = round(self.args.synthetic * b)
        if n_syn:
            syn, syn_n = map(np.stack, zip(*(synthetic.random_shape(rng) for _ in range(n_syn))))
            syn, syn_n = self.fps_reorder(shapenet.normalize(syn), syn_n)
            pts, nrm = np.concatenate([pts[: b - n_syn], syn]), np.concatenate([nrm[: b - n_syn], syn_n])
        pts, nrm = shapenet.augment(pts, nrm, rng)
        return torch.from_numpy(pts).to(self.device), torch.from_numpy(nrm).to(self.device)

    def train_step(self, step: int) -> float:
        phase = self.phase(step)
        pts, normals = self.batch(step)
        torch.manual_seed(self.args.seed * 1_000_003 + step)  # dropout depends on seed and step only
        if phase == "gae":
            self.model.points.eval()
            self.model.gae.train()
            with torch.no_grad():
                pred = self.model.points(pts)
                graph = initial_graph(pred.centers, pts)
                feats = node_features(pred)
            logits = self.gae_net(feats, graph.existing.float())
            loss = losses.masked_balanced_bce(logits, graph.existing, graph.known)
            opt = self.optimizers["gae"]
        else:
            self.model.points.train()
            pred = self.points_net(pts)
            if phase == "pretrain":
                loss = losses.pretrain_loss(pts, pred.centers)
            else:
                loss = losses.skeletal_loss(
                    pts, pred.centers, pred.radii, self.args.lambda_point, self.args.lambda_radius
                )
                if self.args.lambda_inside:
                    loss = loss + self.args.lambda_inside * losses.inside_loss(pts, normals, pred.centers)
                if self.args.lambda_medial:
                    targets = losses.medial_targets(pts, normals)
                    loss = loss + self.args.lambda_medial * losses.medial_loss(pred.centers, pred.radii, targets)
            opt = self.optimizers["points"]
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        return loss.item()

    def state(self) -> dict:
        return {
            "config": self.config.to_dict(),
            "model": self.model.state_dict(),
            "optimizers": {k: o.state_dict() for k, o in self.optimizers.items()},
            "step": self.step,
            "args": {k: str(v) if isinstance(v, Path) else v for k, v in vars(self.args).items()},
            "history": self.history,
        }

    def save_checkpoint(self) -> None:
        if self.rank != 0:
            return
        path = self.args.checkpoint
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".tmp")
        torch.save(self.state(), tmp)
        tmp.replace(path)

    def load_state(self, path: Path, what: str, advice: str = "") -> dict:
        """A training checkpoint, refused unless it was made with this run's config."""
        state = torch.load(path, map_location=self.device, weights_only=True)
        if state["config"] != self.config.to_dict():
            raise SystemExit(f"{what} {path} was made with another config{advice}")
        return state

    def resume(self) -> None:
        path = self.args.checkpoint
        if not path.is_file():
            if self.args.init:
                self.model.load_state_dict(self.load_state(self.args.init, "--init")["model"])
                if self.rank == 0:
                    print(f"initialized the model from {self.args.init}", flush=True)
            return
        state = self.load_state(path, "checkpoint", "; pass a new --checkpoint")
        self.model.load_state_dict(state["model"])
        for k, o in self.optimizers.items():
            o.load_state_dict(state["optimizers"][k])
        self.step = int(state["step"])
        self.history = list(state["history"])
        if self.rank == 0:
            print(f"resumed from {path} at step {self.step}", flush=True)

    def run(self) -> None:
        bar = tqdm(total=self.total, initial=self.step, disable=self.rank != 0, dynamic_ncols=True)
        window: list[float] = []
        started = time.time()
        while self.step < self.total:
            phase = self.phase(self.step)
            loss = self.train_step(self.step)
            self.step += 1
            window = (window + [loss])[-50:]
            bar.set_description(phase)
            bar.set_postfix(loss=f"{np.mean(window):.4f}")
            bar.update()
            boundary = self.step in self.phase_ends.values()
            if boundary or self.step % 50 == 0:
                self.history.append(
                    {
                        "step": self.step,
                        "phase": phase,
                        "loss": float(np.mean(window)),
                        "seconds": round(time.time() - started, 1),
                    }
                )
            if boundary or self.step % self.args.checkpoint_every == 0 or self.step == self.total:
                self.save_checkpoint()
        bar.close()
        if self.rank == 0 and self.args.out and self.step >= self.phase_ends["gae"]:
            meta = {
                "name": f"point2skeleton-{self.config.name}",
                "data": "ShapeNet-derived point clouds (8 categories, Point2Skeleton split); "
                "ShapeNet non-commercial research terms",
                "steps": self.step,
                "schedule_epochs": list(self.args.epochs),
                "batch_size": self.args.batch_size * self.world,
                "seed": self.args.seed,
                "history": self.history,
            }
            save_model(self.model, self.args.out, meta)
            print(f"wrote {self.args.out}")
            print(json.dumps(self.history[-3:], indent=1))
        if self.args.report_weights:
            digest = hashlib.sha256()
            for v in self.model.parameters():  # BatchNorm statistics are rank 0's, broadcast each step
                digest.update(v.detach().cpu().contiguous().numpy().tobytes())
            print(f"weights digest rank {self.rank}: {digest.hexdigest()}", flush=True)
        if self.distributed:
            dist.barrier()
            dist.destroy_process_group()


def main(argv=None) -> None:
    Trainer(parse_args(argv)).run()


if __name__ == "__main__":
    main()
