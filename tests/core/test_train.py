"""Training: a few steps, resuming, determinism, and DistributedDataParallel on 2 CPU processes."""

import os
import subprocess
import sys

import numpy as np
import pytest
import torch

from point2skeleton_addon.core.network.weights import load_model
from tests.support import ROOT

TRAIN = ["-m", "tools.train"]  # run from the repository root (cwd=ROOT)


@pytest.fixture(scope="module")
def tiny_data(tmp_path_factory):
    """A file in the format of shapenet8_train.npz with 24 random boxes and capsules."""
    import trimesh

    rng = np.random.default_rng(0)
    pts, cats = [], []
    for i in range(24):
        if i % 2:
            mesh = trimesh.creation.box(extents=rng.uniform(0.2, 1.0, 3))
        else:
            mesh = trimesh.creation.capsule(height=rng.uniform(0.5, 1.5), radius=rng.uniform(0.1, 0.3))
        pts.append(trimesh.sample.sample_surface(mesh, 2000, seed=i)[0])
        cats.append("box" if i % 2 else "capsule")
    path = tmp_path_factory.mktemp("data") / "tiny.npz"
    np.savez(
        path,
        points=np.array(pts, dtype=np.float16),
        normals=np.zeros((24, 2000, 3), np.int8),
        ids=np.array([f"x/{i}" for i in range(24)]),
        categories=np.array(cats),
    )
    return path


def _train(data, ckpt, *extra, nproc=None):
    args = [
        *TRAIN,
        "--data",
        str(data),
        "--checkpoint",
        str(ckpt),
        "--batch-size",
        "2",
        "--epochs",
        "0.2",
        "0.2",
        "0.2",
        "--checkpoint-every",
        "1",
        "--threads",
        "1",
        *map(str, extra),
    ]
    if nproc:
        cmd = [
            sys.executable,
            "-m",
            "torch.distributed.run",
            "--nproc-per-node",
            str(nproc),
            "--master-port",
            str(29500 + os.getpid() % 1000),
            *args,
        ]
    else:
        cmd = [sys.executable, *args]
    r = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    return r


def test_three_phases_then_a_loadable_model(tiny_data, tmp_path):
    out = tmp_path / "model.pt"
    r = _train(tiny_data, tmp_path / "ck.pt", "--out", out)
    assert "wrote" in r.stdout
    model = load_model(out)
    phases = [h["phase"] for h in model.meta["history"]]
    assert phases[-1] == "gae" and "skeletal" in phases and "pretrain" in phases


def test_resume_matches_an_uninterrupted_run(tiny_data, tmp_path):
    _train(tiny_data, tmp_path / "full.pt", "--seed", "5")
    _train(tiny_data, tmp_path / "part.pt", "--seed", "5", "--max-steps", "3")
    r = _train(tiny_data, tmp_path / "part.pt", "--seed", "5")
    assert "resumed" in r.stdout
    full = torch.load(tmp_path / "full.pt", weights_only=True)["model"]
    part = torch.load(tmp_path / "part.pt", weights_only=True)["model"]
    for k in full:
        torch.testing.assert_close(full[k], part[k], rtol=1e-4, atol=1e-5, msg=k)


def test_ddp_on_two_cpu_processes_keeps_the_copies_equal(tiny_data, tmp_path):
    r = _train(tiny_data, tmp_path / "ddp.pt", "--max-steps", "3", "--report-weights", nproc=2)
    digests = [line.split()[-1] for line in r.stdout.splitlines() if line.startswith("weights digest rank")]
    assert len(digests) == 2 and digests[0] == digests[1]
    single = torch.load(tmp_path / "ddp.pt", weights_only=True)
    assert single["step"] == 3


def test_paper_config_trains_with_the_same_script(tiny_data, tmp_path):
    r = _train(tiny_data, tmp_path / "paper.pt", "--config", "paper", "--max-steps", "2")
    state = torch.load(tmp_path / "paper.pt", weights_only=True)
    assert state["step"] == 2 and state["config"]["name"] == "paper"
    assert "Traceback" not in r.stderr


def test_synthetic_shapes_fill_part_of_each_batch(tiny_data, tmp_path):
    _train(tiny_data, tmp_path / "syn.pt", "--synthetic", "0.5", "--max-steps", "2")
    assert torch.load(tmp_path / "syn.pt", weights_only=True)["step"] == 2


def test_init_starts_a_new_schedule_from_trained_weights(tiny_data, tmp_path):
    _train(tiny_data, tmp_path / "a.pt", "--max-steps", "2")
    r = _train(
        tiny_data,
        tmp_path / "b.pt",
        "--init",
        tmp_path / "a.pt",
        "--epochs",
        "0",
        "1",
        "0",
        "--max-steps",
        "1",
        "--synthetic",
        "0.5",
        "--lambda-inside",
        "3",
    )
    assert "initialized the model from" in r.stdout
    b = torch.load(tmp_path / "b.pt", weights_only=True)
    assert b["step"] == 1 and b["args"]["init"] == str(tmp_path / "a.pt")
    bad = subprocess.run(
        [
            sys.executable,
            *TRAIN,
            "--data",
            str(tiny_data),
            "--checkpoint",
            str(tmp_path / "c.pt"),
            "--init",
            str(tmp_path / "a.pt"),
            "--config",
            "paper",
            "--max-steps",
            "1",
        ],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=600,
    )
    assert bad.returncode != 0 and "--init" in bad.stderr and "another config" in bad.stderr


def test_each_phase_lowers_its_loss(tiny_data, tmp_path):
    """Each phase, trained on one fixed batch (no shape-to-shape noise), lowers its loss: the mean
    of its last 4 steps is below that of its first 4."""
    from tools import train

    args = train.parse_args(
        ["--data", str(tiny_data), "--checkpoint", str(tmp_path / "ck.pt"), "--batch-size", "4"]
        + ["--epochs", "2", "2", "2"]
    )
    trainer = train.Trainer(args)
    fixed = trainer.batch(0)
    trainer.batch = lambda step: fixed
    steps = 2 * trainer.steps_per_epoch
    for i, phase in enumerate(train.PHASES):
        span = range(i * steps, (i + 1) * steps)
        assert {trainer.phase(s) for s in span} == {phase}
        losses = np.array([trainer.train_step(s) for s in span])
        assert losses[-4:].mean() < losses[:4].mean(), f"{phase}: {losses.round(4).tolist()}"
