"""``BatchOptions``: how a batch runs (shard, workers, engine), read by both batch front ends."""

from __future__ import annotations

import argparse
import os
from dataclasses import dataclass

from ..errors import InputError

ENGINES = ("local", "ray")


@dataclass(frozen=True)
class BatchOptions:
    """How a batch runs; checked on construction (``InputError`` naming the setting).

    ``shard``/``shards``: this run takes the inputs whose stable hash falls in shard ``shard`` of
    ``shards`` (0-based). ``workers``: local worker processes (1: this process). ``engine``:
    "local" or "ray"; ``address``: the Ray cluster (None: a local one); ``task_cpus``: CPUs a Ray
    task reserves; ``task_retries``: how often Ray runs a task again after it crashed.
    ``threads``: torch and BLAS threads in each worker. ``retry_failed``: run again the inputs
    the manifest records as failed (otherwise they are left as they are)."""

    shard: int = 0
    shards: int = 1
    workers: int = 1
    engine: str = "local"
    address: str | None = None
    task_cpus: float = 1.0
    task_retries: int = 2
    threads: int = 1
    retry_failed: bool = False

    def __post_init__(self) -> None:
        if self.shards < 1 or not 0 <= self.shard < self.shards:
            raise InputError(f"shard {self.shard}/{self.shards}: the shard must be in 0..{max(self.shards, 1) - 1}")
        if self.workers < 1:
            raise InputError(f"workers must be at least 1, not {self.workers}")
        if self.engine not in ENGINES:
            raise InputError(f"engine must be one of {', '.join(ENGINES)}, not {self.engine!r}")
        if self.task_cpus <= 0 or self.task_retries < 0 or self.threads < 1:
            raise InputError("task CPUs and threads must be positive and task retries at least 0")

    @property
    def manifest_name(self) -> str:
        """The manifest's file name: one per shard, so that shards never write the same file."""
        return "manifest.jsonl" if self.shards == 1 else f"manifest.shard-{self.shard}-of-{self.shards}.jsonl"


def _shard(text: str) -> tuple[int, int]:
    try:
        index, count = (int(v) for v in text.split("/"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--shard takes I/N, as 0/4, not {text!r}") from None
    return index, count


def add_batch_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the batch flags to a front end's parser (``from_batch_arguments`` reads them)."""
    g = parser.add_argument_group("batch (a folder input)")
    g.add_argument(
        "--shard",
        type=_shard,
        help="I/N: run shard I (0-based) of N, a stable share of the inputs by their relative path; "
        "default RANK/WORLD_SIZE from the environment when set, else 0/1",
    )
    g.add_argument("--workers", type=int, default=1, help="worker processes on this machine (default 1)")
    g.add_argument("--engine", choices=ENGINES, default="local", help="local processes or Ray tasks (default local)")
    g.add_argument("--address", help="Ray cluster address (default: start a local Ray)")
    g.add_argument("--task-cpus", type=float, default=1.0, help="CPUs each Ray task reserves (default 1)")
    g.add_argument("--threads", type=int, default=1, help="torch and BLAS threads in each worker (default 1)")
    g.add_argument("--retry-failed", action="store_true", help="run again the inputs the manifest records as failed")


def from_batch_arguments(args: argparse.Namespace) -> BatchOptions:
    """``BatchOptions`` from ``add_batch_arguments``' flags; the shard from ``RANK``/``WORLD_SIZE``
    (torchrun, SLURM arrays through them) when ``--shard`` is not given."""
    shard = args.shard
    if shard is None and "WORLD_SIZE" in os.environ:
        try:
            shard = int(os.environ.get("RANK", "0")), int(os.environ["WORLD_SIZE"])
        except ValueError:
            raise InputError(
                f"RANK/WORLD_SIZE must be integers, not {os.environ.get('RANK')!r}/{os.environ['WORLD_SIZE']!r}"
            ) from None
    index, count = shard if shard is not None else (0, 1)
    return BatchOptions(
        shard=index,
        shards=count,
        workers=args.workers,
        engine=args.engine,
        address=args.address,
        task_cpus=args.task_cpus,
        threads=args.threads,
        retry_failed=args.retry_failed,
    )
