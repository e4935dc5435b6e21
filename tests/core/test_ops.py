import numpy as np
import torch

from point2skeleton_addon.core.network.ops import ball_query, farthest_point_order, gather, nearest_distance


def test_fps_prefix_is_fps_of_prefix():
    torch.manual_seed(0)
    pts = torch.rand(2, 500, 3)
    order = farthest_point_order(pts, 100)
    assert order.shape == (2, 100)
    assert all(len(set(o.tolist())) == 100 for o in order)
    sub = gather(pts, order)
    again = farthest_point_order(sub, 40)
    assert torch.equal(again, torch.arange(40).expand(2, 40))


def test_fps_spreads_points():
    pts = torch.rand(1, 2000, 3)
    fps = gather(pts, farthest_point_order(pts, 64))[0]
    rnd = pts[0, :64]
    spacing = lambda x: torch.cdist(x, x).fill_diagonal_(9).min(1).values.min()  # noqa: E731
    assert spacing(fps) > 2 * spacing(rnd)


def test_ball_query_stays_in_radius_and_pads_with_nearest():
    pts = torch.tensor([[[0.0, 0, 0], [0.1, 0, 0], [0.2, 0, 0], [5, 0, 0]]])
    idx = ball_query(pts[:, :1], pts, radius=0.15, k=4)[0, 0]
    assert idx[0] == 0
    assert set(idx.tolist()) == {0, 1}


def test_nearest_distance():
    a = torch.tensor([[[0.0, 0, 0], [3, 0, 0]]])
    b = torch.tensor([[[1.0, 0, 0], [3, 4, 0]]])
    d, i = nearest_distance(a, b)
    np.testing.assert_allclose(d[0].numpy(), [1, 2], atol=1e-5)
    assert i[0].tolist() == [0, 0]
