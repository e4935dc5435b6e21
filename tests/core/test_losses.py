import numpy as np
import torch

from tools import losses


def _sphere_points(center, radius, n=500):
    torch.manual_seed(0)
    v = torch.nn.functional.normalize(torch.randn(n, 3), dim=1)
    return (torch.tensor(center) + radius * v)[None]


def test_sampling_loss_uses_the_eight_diagonal_directions():
    c = torch.zeros(1, 1, 3)
    r = torch.full((1, 1), 0.5)
    pts = (losses.SPHERE_DIRECTIONS * 0.5)[None]
    assert losses.sampling_loss(pts, c, r).item() < 1e-5
    assert losses.sampling_loss(pts * 2, c, r).item() > 0.4


def test_point_to_sphere_loss_is_zero_on_the_sphere_and_grows_off_it():
    pts = _sphere_points([0.0, 0, 0], 0.3)
    c = torch.zeros(1, 1, 3)
    assert losses.point_to_sphere_loss(pts, c, torch.full((1, 1), 0.3)).item() < 1e-3
    assert losses.point_to_sphere_loss(pts, c, torch.full((1, 1), 0.1)).item() > 0.3


def test_skeletal_loss_combines_with_the_paper_weights():
    pts = _sphere_points([0.0, 0, 0], 0.3)
    c, r = torch.zeros(1, 1, 3), torch.full((1, 1), 0.25)
    expected = losses.sampling_loss(pts, c, r) + 0.3 * losses.point_to_sphere_loss(pts, c, r) - 0.4 * r.mean()
    assert torch.allclose(losses.skeletal_loss(pts, c, r), expected)


def test_pretrain_loss_is_chamfer():
    a = torch.tensor([[[0.0, 0, 0]]])
    b = torch.tensor([[[1.0, 0, 0], [0, 2, 0]]])
    assert abs(losses.pretrain_loss(b, a).item() - (1 + 1.5)) < 1e-5


def test_masked_balanced_bce():
    logits = torch.tensor([[[0.0, 2.0], [2.0, -1.0]]])
    target = torch.tensor([[[0, 1], [1, 0]]])
    known = torch.tensor([[[1, 1], [1, 0]]])
    xi = 1 / 2  # one known absent link over two known existing ones
    sp = torch.nn.functional.softplus
    expected = (sp(torch.tensor(0.0)) + 2 * xi * sp(torch.tensor(-2.0))) / 4
    assert torch.allclose(losses.masked_balanced_bce(logits, target, known), expected)
    # Unknown entries do not matter.
    logits2 = logits.clone()
    logits2[0, 1, 1] = 50
    assert torch.allclose(losses.masked_balanced_bce(logits2, target, known), expected)


def test_inside_loss_penalizes_only_centers_in_front_of_the_surface():
    pts = _sphere_points([0.0, 0, 0], 0.5)
    normals = pts / 0.5
    inside = torch.tensor([[[0.0, 0, 0], [0.2, 0.1, 0]]])
    outside = torch.tensor([[[0.0, 0, 0.7]]])
    assert losses.inside_loss(pts, normals, inside).item() == 0.0
    assert abs(losses.inside_loss(pts, normals, outside).item() - 0.2) < 0.02
    assert losses.inside_loss(pts, torch.zeros_like(pts), outside).item() == 0.0
    c = outside.clone().requires_grad_()
    losses.inside_loss(pts, normals, c).backward()
    assert c.grad[0, 0, 2] > 0  # descending the gradient moves the center back inside


def test_medial_targets_of_a_sphere_are_its_center_and_the_loss_pulls_spheres_there():
    rng = np.random.default_rng(0)
    n = rng.normal(size=(1, 2000, 3))
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    pts, nrm = torch.tensor(0.8 * n, dtype=torch.float32), torch.tensor(n, dtype=torch.float32)
    centers, radii, valid = losses.medial_targets(pts, nrm)
    assert valid.float().mean() > 0.95
    assert centers[valid].norm(dim=-1).max() < 0.05 and (radii[valid] - 0.8).abs().max() < 0.05
    at_center = losses.medial_loss(torch.zeros(1, 1, 3), torch.full((1, 1), 0.8), (centers, radii, valid))
    off = losses.medial_loss(torch.tensor([[[0.3, 0.0, 0.0]]]), torch.full((1, 1), 0.5), (centers, radii, valid))
    assert at_center < 0.1 and off > at_center + 0.5
