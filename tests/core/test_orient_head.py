"""The learned orientation vote: the bundled weights load, the vote is antisymmetric in the axis,
the numpy head equals its torch twin, and a bad weights file is reported by name."""

import numpy as np
import pytest

from point2skeleton_addon.core.errors import WeightsError
from point2skeleton_addon.core.surface.orient_head import NEIGHBOUR_FLIP, POINT_FLIP, OrientHead, bundled_head


def _inputs(seed=0, p=50, k=15):
    rng = np.random.default_rng(seed)
    neighbours = rng.normal(size=(p, k, 4)).astype(np.float32)
    neighbours[..., 0] = np.abs(neighbours[..., 0])  # a distance from the axis
    point = np.column_stack([rng.uniform(-1, 1, (p, 2)), rng.uniform(0, 1, (p, 2))]).astype(np.float32)
    return neighbours, point


def test_reversing_the_axis_reverses_the_vote():
    head = bundled_head()
    neighbours, point = _inputs()
    vote = head.vote(neighbours, point)
    assert np.allclose(head.vote(neighbours * NEIGHBOUR_FLIP, point * POINT_FLIP), -vote, atol=1e-5)
    assert (np.abs(vote) <= 1).all() and np.abs(vote).max() > 0.1  # not a constant


def test_a_point_above_a_two_layer_plate_votes_up():
    """Two layers 0.1 spacings apart, the point on the upper one, no help from the hand votes:
    the head reads the layer from the neighbours' offsets along the axis."""
    rng = np.random.default_rng(1)
    k = 15
    across = rng.uniform(0.3, 1.5, (1, k))
    along = np.where(rng.random((1, k)) < 0.5, 0.0, -0.1)  # own layer at 0, the other below
    neighbours = np.stack([across, along, np.zeros((1, k)), np.zeros((1, k))], -1).astype(np.float32)
    point = np.array([[0.0, 0.0, 0.01, 0.1]], np.float32)
    assert bundled_head().vote(neighbours, point)[0] > 0


def test_the_numpy_head_equals_its_torch_twin(tmp_path):
    torch = pytest.importorskip("torch", reason="the torch twin needs torch (the training environment)")
    from tools import train_orient

    torch.manual_seed(0)
    model = train_orient.Head(8)
    train_orient.export(model, tmp_path / "head.npz")
    neighbours, point = _inputs(2)
    with torch.no_grad():
        want = model(torch.from_numpy(neighbours), torch.from_numpy(point)).numpy()
    assert np.allclose(OrientHead.load(tmp_path / "head.npz").logit(neighbours, point), want, atol=1e-4)


def test_a_missing_or_corrupt_head_file_is_named(tmp_path):
    with pytest.raises(WeightsError, match=r"not found.*nothere\.npz"):
        OrientHead.load(tmp_path / "nothere.npz")
    bad = tmp_path / "bad.npz"
    np.savez(bad, other=np.zeros(3))
    with pytest.raises(WeightsError, match=r"bad\.npz"):
        OrientHead.load(bad)
