"""The trained networks for inference: numpy (``numpy_net``) on the CPU, torch on other devices.

Both load the same model file and give the same ``NetworkOutput`` (numpy, one cloud), so the
engine has one code path around them. On the CPU the numpy network is as fast as torch's fused
forward and needs no torch, whose import alone costs about 1.6 s of a session's first click;
torch is imported here only, when a torch network is first loaded (a device other than the CPU,
or ``backend="torch"``; ``POINT2SKELETON_BACKEND=torch`` or ``numpy`` chooses a backend for the
whole process, for tests and benchmarks). Training (``tools/train.py``) uses ``model.py`` directly.
"""

from __future__ import annotations

import functools
import os
from collections.abc import Iterator
from contextlib import AbstractContextManager, contextmanager
from pathlib import Path
from typing import Protocol

import numpy as np

from ..errors import InputError, WeightsError
from .config import ModelConfig
from .numpy_net import NetworkOutput, NumpyPoint2Skeleton
from .weights import model_path, read_model_file

BACKENDS = ("torch", "numpy")


class Network(Protocol):
    """What the engine needs from a trained model."""

    config: ModelConfig
    meta: dict
    backend: str

    def predict(self, points: np.ndarray) -> NetworkOutput: ...

    def link_logits(self, features: np.ndarray, adjacency: np.ndarray) -> np.ndarray: ...

    def threads(self, n: int) -> AbstractContextManager[None]: ...


class TorchNetwork:
    """``model.Point2Skeleton`` behind the ``Network`` interface."""

    backend = "torch"

    def __init__(self, model, device: str = "cpu"):
        import torch

        from .fused import FusedPointNet

        self.torch, self.device = torch, torch.device(device)
        self.model = model.to(self.device)
        self.config, self.meta = model.config, model.meta
        # on the CPU the spheres come from the fused forward (fused.py: the same outputs within
        # float32 rounding, in about half the time); elsewhere from the model as trained
        self.fused = FusedPointNet(model.config, model.state_dict(), self.device) if self.device.type == "cpu" else None

    def predict(self, points: np.ndarray) -> NetworkOutput:
        if self.fused is not None:
            return self.fused.predict(points)
        with self.torch.inference_mode():
            pred = self.model.points(
                self.torch.from_numpy(np.ascontiguousarray(points, np.float32))[None].to(self.device)
            )
        return NetworkOutput(
            *(
                t[0].cpu().numpy()
                for t in (pred.centers, pred.radii, pred.combination, pred.context_xyz, pred.context_features)
            )
        )

    def link_logits(self, features: np.ndarray, adjacency: np.ndarray) -> np.ndarray:
        t = self.torch
        with t.inference_mode():
            x = t.from_numpy(np.ascontiguousarray(features, np.float32))[None].to(self.device)
            a = t.from_numpy(np.asarray(adjacency, np.float32))[None].to(self.device)
            return self.model.gae(x, a)[0].cpu().numpy()

    @contextmanager
    def threads(self, n: int) -> Iterator[None]:
        """Run with ``n`` torch CPU threads, then restore the caller's count. One thread: with
        another process busy on the machine, more threads oversubscribe the cores and a call gets
        several times slower, while with the cores free one thread costs little (the networks are
        small)."""
        before = self.torch.get_num_threads()
        self.torch.set_num_threads(n)
        try:
            yield
        finally:
            self.torch.set_num_threads(before)


def choose_backend(backend: str | None = None, device: str = "cpu") -> str:
    """``backend``, else ``$POINT2SKELETON_BACKEND``, else numpy on the CPU and torch on any
    other ``device`` (the numpy network runs on the CPU only). ``InputError`` naming it when it
    is none of ``BACKENDS``."""
    backend = backend or os.environ.get("POINT2SKELETON_BACKEND") or None
    if backend is None:
        return "numpy" if device == "cpu" else "torch"
    if backend not in BACKENDS:
        raise InputError(f"unknown backend {backend!r}; choose from {', '.join(BACKENDS)}")
    return backend


def model_card(path: str | Path | None = None) -> tuple[ModelConfig, dict]:
    """The config and ``meta`` fields of a model file, without loading the networks.

    Raises:
        WeightsError: naming the file, when it is missing, corrupt or incompatible.
    """
    path = model_path(path)
    return _read_card(str(path.resolve()), path.stat().st_mtime)


def model_info(model_file: str | Path | None = None) -> dict:
    """Name, training data and size of the model, for display and provenance (read from the
    file without building the networks or importing torch: the panel shows it at once)."""
    config, meta = model_card(model_file)
    return {
        "name": meta.get("name", config.name),
        "data": meta.get("data", "unknown"),
        "skeletal_points": config.skeletal_points,
        "input_points": config.input_points,
    }


@functools.lru_cache(maxsize=4)
def _read_card(path: str, mtime: float) -> tuple[ModelConfig, dict]:
    blob = read_model_file(path, tensors=False)
    try:
        return ModelConfig.from_dict(blob["config"]), dict(blob.get("meta", {}))
    except (KeyError, TypeError, ValueError) as e:
        raise WeightsError(f"model file does not match this version of the code: {path} ({e})") from e


@functools.lru_cache(maxsize=4)
def _load_numpy(path: str, mtime: float) -> NumpyPoint2Skeleton:
    blob = read_model_file(path)
    try:
        return NumpyPoint2Skeleton(ModelConfig.from_dict(blob["config"]), blob["state_dict"], blob.get("meta"))
    except Exception as e:  # wrong keys or shapes surface as several types
        raise WeightsError(f"model file does not match this version of the code: {path} ({e})") from e


def load_network(path: str | Path | None = None, *, backend: str | None = None, device: str = "cpu") -> Network:
    """The model at ``path`` (default: the bundled one), loaded once per file and backend
    (``choose_backend``: numpy on the CPU unless torch is asked for).

    Raises:
        WeightsError: naming the file, when it is missing, corrupt or incompatible.
        InputError: an unknown ``backend``, or a device other than the CPU for the numpy one.
    """
    path = model_path(path)
    if choose_backend(backend, device) == "numpy":
        if device != "cpu":
            raise InputError(f"the numpy backend runs on the CPU only, not on device {device!r}")
        return _load_numpy(str(path.resolve()), path.stat().st_mtime)
    return _torch_network(str(path.resolve()), path.stat().st_mtime, device)


@functools.lru_cache(maxsize=4)
def _torch_network(path: str, mtime: float, device: str) -> TorchNetwork:
    from .weights import load_model

    return TorchNetwork(load_model(path), device)
