import torch

from point2skeleton_addon.core.network.config import CONFIGS, CPU
from point2skeleton_addon.core.network.graph import initial_graph
from point2skeleton_addon.core.network.model import Point2Skeleton, node_features, normalize_adjacency
from point2skeleton_addon.core.network.ops import farthest_point_order, gather


def test_initial_graph_priors_on_a_line():
    centers = torch.tensor([[[float(i), 0, 0] for i in range(6)]])
    points = torch.tensor([[[i + 0.5, 0.1, 0] for i in range(5)]])
    g = initial_graph(centers, points, farthest=2)
    a = g.existing[0]
    assert torch.equal(a, a.T)
    assert not a.diagonal().any()
    chain = {(i, i + 1) for i in range(5)}
    assert {(i, j) for i, j in a.nonzero().tolist() if i < j} == chain
    assert g.known[0, 0, 5] and not a[0, 5]  # 5 is among the 2 farthest from 0
    assert not g.known[0, 2, 4]  # linked by no prior, and neither is among the other's 2 farthest


def test_normalized_adjacency_is_symmetric_with_unit_spectral_radius():
    a = (torch.rand(1, 20, 20) > 0.7).float()
    a = ((a + a.transpose(1, 2)) > 0).float()
    a[0].fill_diagonal_(0)
    n = normalize_adjacency(a)[0]
    assert torch.allclose(n, n.T)
    assert torch.linalg.eigvalsh(n).abs().max() < 1 + 1e-5


def test_networks_shapes_and_convex_combination():
    torch.manual_seed(0)
    model = Point2Skeleton(CPU).eval()
    pts = torch.rand(2, CPU.input_points, 3) * 2 - 1
    pts = gather(pts, farthest_point_order(pts, CPU.input_points))
    with torch.no_grad():
        pred = model.points(pts)
        assert pred.centers.shape == (2, CPU.skeletal_points, 3)
        assert pred.combination.shape == (2, CPU.context_points, CPU.skeletal_points)
        torch.testing.assert_close(pred.combination.sum(1), torch.ones(2, CPU.skeletal_points))
        assert (pred.combination >= 0).all()
        lo, hi = pred.context_xyz.amin(1, keepdim=True), pred.context_xyz.amax(1, keepdim=True)
        assert ((pred.centers >= lo - 1e-6) & (pred.centers <= hi + 1e-6)).all()
        assert (pred.radii > 0).all()
        logits = model.gae(node_features(pred), torch.zeros(2, 100, 100))
        torch.testing.assert_close(logits, logits.transpose(1, 2))


def test_paper_config_is_named_and_has_four_msg_levels():
    paper = CONFIGS["paper"]
    assert len(paper.levels) == 4 and all(len(lv.radii) == 2 for lv in paper.levels)
    assert paper.skeletal_points == 100 and len(paper.gcn) == 12
