"""The background preload (``core.preload``): it loads the network once, and a failure in it is
reported by the call that follows."""

from __future__ import annotations

import shutil

import numpy as np
import pytest
import torch

from point2skeleton_addon.core import SkeletonizeOptions, skeletonize
from point2skeleton_addon.core.errors import WeightsError
from point2skeleton_addon.core.network.inference import load_network
from point2skeleton_addon.core.network.weights import DEFAULT_WEIGHTS
from point2skeleton_addon.core.preload import Preload


@pytest.mark.parametrize("backend", ["torch", "numpy"])
def test_preload_loads_the_network_the_engine_then_uses(tmp_path, monkeypatch, backend):
    monkeypatch.setenv("POINT2SKELETON_BACKEND", backend)
    path = tmp_path / "model.pt"  # a file of its own: not loaded by another test yet
    shutil.copy(DEFAULT_WEIGHTS, path)
    job = Preload(path).start()
    assert job.wait(600) and not job.running
    assert job.error is None and job.network is not None and job.network.backend == backend
    assert load_network(path) is job.network  # loaded once per session
    rng = np.random.default_rng(0)
    pts = rng.normal(size=(3000, 3)) * [1.0, 0.2, 0.2]
    skel = skeletonize(pts, options=SkeletonizeOptions(skeletal_points=30, refine=False), model_file=path)
    assert len(skel.centers) == 30 and np.ptp(skel.centers[:, 0]) > 1.0  # spread along the long axis


def test_a_failed_preload_is_reported_by_the_next_call(tmp_path):
    path = tmp_path / "model.pt"
    path.write_bytes(b"definitely not a torch file")
    job = Preload(path).start()
    assert job.wait(600)
    assert isinstance(job.error, WeightsError) and job.network is None
    with pytest.raises(WeightsError, match="corrupt"):  # the click does the step again and reports it
        skeletonize(np.random.default_rng(0).normal(size=(500, 3)), model_file=path)


@pytest.mark.parametrize("backend", ["torch", "numpy"])
def test_a_model_file_with_a_wrong_shape_is_refused(tmp_path, backend):
    blob = torch.load(DEFAULT_WEIGHTS, map_location="cpu", weights_only=True)
    key = "points.head.3.weight"  # the second 1x1 layer of the head: 256 -> 256 in the bundled model
    blob["state_dict"][key] = blob["state_dict"][key][:, :200].clone()  # a 200-wide input
    torch.save(blob, tmp_path / "bad.pt")
    with pytest.raises(WeightsError, match="does not match"):
        load_network(tmp_path / "bad.pt", backend=backend)
