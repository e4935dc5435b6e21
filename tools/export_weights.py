"""Write the bundled model file from a training checkpoint (e.g. one taken part way).

python -m tools.export_weights tools/checkpoints/train_last.pt point2skeleton_addon/weights/point2skeleton_cpu.pt
"""

from __future__ import annotations

import argparse
from pathlib import Path

import torch

from point2skeleton_addon.core.network.config import ModelConfig
from point2skeleton_addon.core.network.model import Point2Skeleton
from point2skeleton_addon.core.network.weights import save_model


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("checkpoint", type=Path)
    p.add_argument("out", type=Path)
    args = p.parse_args(argv)
    state = torch.load(args.checkpoint, map_location="cpu", weights_only=True)
    config = ModelConfig.from_dict(state["config"])
    model = Point2Skeleton(config)
    model.load_state_dict(state["model"])
    targs = state["args"]
    meta = {
        "name": f"point2skeleton-{config.name}",
        "data": "ShapeNet-derived point clouds (8 categories, Point2Skeleton split); "
        "ShapeNet non-commercial research terms",
        "steps": int(state["step"]),
        "schedule_epochs": list(targs["epochs"]),
        "batch_size": int(targs["batch_size"]),
        "seed": int(targs["seed"]),
        "history": state["history"],
    }
    if targs.get("init"):  # a fine-tuning run: its history starts from that checkpoint's weights
        meta["init"] = str(targs["init"])
    for loss in ("lambda_inside", "lambda_medial"):  # the losses beyond the paper's, if used
        if targs.get(loss):
            meta[loss] = float(targs[loss])
    save_model(model, args.out, meta)
    print(f"wrote {args.out} (step {state['step']})")


if __name__ == "__main__":
    main()
