"""The torch-free inference path (numpy forward, torch-file reader, numpy point ops) against torch."""

from __future__ import annotations

import subprocess
import sys
import zipfile

import numpy as np
import pytest
import torch

from point2skeleton_addon.core import SkeletonizeOptions, skeletonize
from point2skeleton_addon.core.errors import WeightsError
from point2skeleton_addon.core.geometry.point_ops import (
    ball_query,
    farthest_point_order,
    nearest_candidates,
    nearest_distance,
    nearest_neighbours,
    prior_links,
    square_distance,
    within_ball,
)
from point2skeleton_addon.core.network import ops
from point2skeleton_addon.core.network.graph import initial_graph
from point2skeleton_addon.core.network.inference import load_network
from point2skeleton_addon.core.network.torch_file import TorchFileError, read_torch_file
from point2skeleton_addon.core.network.weights import DEFAULT_WEIGHTS
from point2skeleton_addon.core.surface.prepare import prepare_points
from tools import shapenet

VALIDATION_SHAPES = 24  # evenly spread over the validation split (all 8 categories)


@pytest.fixture(scope="module")
def validation_inputs() -> list[np.ndarray]:
    if not shapenet.DEFAULT_DATA.is_file():
        pytest.skip(f"needs the training data file {shapenet.DEFAULT_DATA}")
    data = shapenet.load(shapenet.DEFAULT_DATA, "val")
    cfg = load_network(backend="numpy").config
    pick = np.linspace(0, len(data.points) - 1, VALIDATION_SHAPES).astype(int)
    return [prepare_points(data.points[i], cfg.input_points, cfg.levels[0].npoint).points for i in pick]


def test_reader_gives_the_tensors_torch_loads(tmp_path):
    mine = read_torch_file(DEFAULT_WEIGHTS)
    ref = torch.load(DEFAULT_WEIGHTS, map_location="cpu", weights_only=True)
    assert mine["config"] == ref["config"] and mine["meta"] == ref["meta"]
    assert mine["state_dict"].keys() == ref["state_dict"].keys()
    for key, value in ref["state_dict"].items():
        np.testing.assert_array_equal(mine["state_dict"][key], value.numpy(), err_msg=key)
    card = read_torch_file(DEFAULT_WEIGHTS, tensors=False)  # the fields the panel shows, no weights read
    assert card["config"] == ref["config"] and card["meta"] == ref["meta"]
    assert card["state_dict"].keys() == ref["state_dict"].keys() and not any(card["state_dict"].values())
    # strided and offset views survive the round trip
    base = torch.arange(24, dtype=torch.float64).reshape(4, 6)
    path = tmp_path / "t.pt"
    torch.save({"t": base.T[1:], "s": torch.tensor(3), "x": [base[2, 1:4], (True, "a")]}, path)
    got = read_torch_file(path)
    np.testing.assert_array_equal(got["t"], base.T[1:].numpy())
    assert got["s"] == 3 and got["x"][1] == (True, "a")
    np.testing.assert_array_equal(got["x"][0], [13.0, 14.0, 15.0])


def test_reader_refuses_code_and_damage(tmp_path):
    torch.save({"f": np.linalg.norm}, tmp_path / "code.pt")  # pickles a function reference
    with pytest.raises(TorchFileError, match="does not allow"):
        read_torch_file(tmp_path / "code.pt")
    (tmp_path / "junk.pt").write_bytes(b"not a zip")
    with pytest.raises(TorchFileError):
        read_torch_file(tmp_path / "junk.pt")
    with zipfile.ZipFile(tmp_path / "empty.pt", "w") as z:
        z.writestr("x/other.txt", "")
    with pytest.raises(WeightsError, match="corrupt"):
        load_network(tmp_path / "empty.pt", backend="numpy")
    with pytest.raises(WeightsError, match="not found"):
        load_network(tmp_path / "missing.pt", backend="numpy")


def test_numpy_network_matches_torch_on_validation_shapes(validation_inputs):
    """Same weights, same inputs: every output of both networks within 1e-5 (features and GAE
    logits, of magnitude ~5 and ~100, relative to their largest value)."""
    ref, mine = load_network(backend="torch"), load_network(backend="numpy")
    assert (ref.backend, mine.backend) == ("torch", "numpy")
    for pts in validation_inputs:
        a, b = ref.predict(pts), mine.predict(pts)
        for name in ("centers", "radii", "combination", "context_xyz"):
            np.testing.assert_allclose(getattr(b, name), getattr(a, name), rtol=0, atol=1e-5, err_msg=name)
        scale = np.abs(a.context_features).max()
        np.testing.assert_allclose(b.context_features / scale, a.context_features / scale, rtol=0, atol=1e-5)
        links = prior_links(a.centers, pts)
        features = a.node_features()
        la, lb = ref.link_logits(features, links), mine.link_logits(features, links)
        np.testing.assert_allclose(lb / np.abs(la).max(), la / np.abs(la).max(), rtol=0, atol=1e-5)


def test_fused_forward_matches_the_model_as_trained(validation_inputs):
    """The torch backend's fused forward on the CPU (fused.py: BatchNorms folded, channels-last
    groups, the KD-tree's candidates for the ball query) against ``model.SkeletalPointNet``, the
    network as trained, within 1e-5."""
    net = load_network(backend="torch")
    assert net.fused is not None  # the CPU's
    for pts in validation_inputs:
        with torch.inference_mode():
            ref = net.model.points(torch.from_numpy(pts)[None])
        got = net.predict(pts)
        for name in ("centers", "radii", "combination", "context_xyz"):
            want = getattr(ref, name)[0].numpy()
            np.testing.assert_allclose(getattr(got, name), want, rtol=0, atol=1e-5, err_msg=name)
        features = ref.context_features[0].numpy()
        scale = np.abs(features).max()
        np.testing.assert_allclose(got.context_features / scale, features / scale, rtol=0, atol=1e-5)


def test_candidates_give_the_neighbours_of_whole_rows(validation_inputs):
    """The ball query's neighbours from a KD-tree's candidates are those of the whole rows, bit
    for bit, for either backend's squared distances, also where a candidate ties or the candidates
    fall short (every row searched whole)."""
    for pts in validation_inputs[:6]:
        t = torch.from_numpy(pts)[None]
        for centers in (pts[:512], pts[:40]):
            for d2 in (square_distance(centers, pts), ops.square_distance(t[:, : len(centers)], t)[0].numpy()):
                cand = nearest_candidates(centers, pts, 16)
                assert cand is not None
                whole = nearest_neighbours(d2, 16)
                for got in (nearest_neighbours(d2, 16, cand), nearest_neighbours(d2, 16, (cand[0], cand[1] * 0))):
                    np.testing.assert_array_equal(got[0], whole[0])
                    np.testing.assert_array_equal(got[1], whole[1])
    grid = np.stack(np.meshgrid(*[np.arange(8.0)] * 3), -1).reshape(-1, 3).astype(np.float32) / 4 - 1  # many ties
    d2 = square_distance(grid[:100], grid)
    cand = nearest_candidates(grid[:100], grid, 16)
    assert cand is not None
    np.testing.assert_array_equal(nearest_neighbours(d2, 16, cand)[0], nearest_neighbours(d2, 16)[0])
    assert nearest_candidates(pts[:10], pts[:100], 16) is None  # too few points: whole rows


def test_numpy_point_ops_match_torch(validation_inputs):
    for pts in validation_inputs[:6]:
        t = torch.from_numpy(pts)[None]
        np.testing.assert_array_equal(farthest_point_order(pts, 512), ops.farthest_point_order(t, 512)[0].numpy())
        d2 = square_distance(pts[:300], pts)
        for radius, k in ((0.08, 8), (0.5, 16)):
            ref = ops.ball_query(t[:, :300], t, radius, k)[0].numpy()
            np.testing.assert_array_equal(ball_query(d2, radius, k), ref)
        d, i = nearest_distance(pts[:50], pts[50:])
        td, ti = ops.nearest_distance(t[:, :50], t[:, 50:])
        np.testing.assert_allclose(d, td[0].numpy(), atol=1e-6)
        np.testing.assert_array_equal(i, ti[0].numpy())
        centers = np.random.default_rng(0).uniform(-1, 1, (100, 3)).astype(np.float32)
        existing = initial_graph(torch.from_numpy(centers)[None], t).existing[0].numpy()
        np.testing.assert_array_equal(prior_links(centers, pts), existing)


def test_ball_query_orders_equal_distances_by_index():
    """Points mirrored about a center are equally far: both backends take the lower indices."""
    c = np.zeros((1, 3), np.float32)
    ring = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1]], np.float32) * 0.5
    pts = np.vstack([c, ring[::-1], ring])  # indices 1-5 and 6-10 at distance 0.5
    got = ball_query(square_distance(c, pts), 1.0, 4)
    np.testing.assert_array_equal(got, [[0, 1, 2, 3]])
    np.testing.assert_array_equal(
        ops.ball_query(torch.from_numpy(c)[None], torch.from_numpy(pts)[None], 1.0, 4)[0], got
    )


def test_one_neighbour_search_gives_every_scale_its_ball_query(validation_inputs):
    """The set abstraction searches once for its largest scale: the first k columns of that search,
    padded at each scale's radius, are that scale's own ball query, in both backends."""
    pts = validation_inputs[0]
    t = torch.from_numpy(pts)[None]
    d2 = square_distance(pts[:300], pts)
    near, near_sq = nearest_neighbours(d2, 16)
    t_near, t_sq = ops.nearest_neighbours(t[:, :300], t, 16)
    np.testing.assert_array_equal(near, t_near[0].numpy())
    assert (np.diff(near_sq, axis=1) >= 0).all()  # nearest first
    for radius, k in ((0.08, 8), (0.16, 16)):
        own = ball_query(d2, radius, k)
        np.testing.assert_array_equal(within_ball(near[:, :k], near_sq[:, :k], radius), own)
        np.testing.assert_array_equal(ops.within_ball(t_near[..., :k], t_sq[..., :k], radius)[0].numpy(), own)
        assert (own != own[:, :1]).any()  # some balls hold more than their center: not all padding


@pytest.mark.parametrize("refine", [False, True])
def test_engine_gives_the_same_skeleton_with_either_backend(monkeypatch, validation_inputs, refine):
    """The network's links (no refinement), and the whole engine on a bare cloud: normals
    oriented, spheres refined, links from geometry."""
    pts = validation_inputs[3]
    options = SkeletonizeOptions(skeletal_points=60, refine=refine)
    monkeypatch.setenv("POINT2SKELETON_BACKEND", "torch")
    a = skeletonize(pts, options=options)
    monkeypatch.setenv("POINT2SKELETON_BACKEND", "numpy")
    b = skeletonize(pts, options=options)
    np.testing.assert_allclose(b.centers, a.centers, atol=1e-5)
    np.testing.assert_allclose(b.radii, a.radii, atol=1e-5)
    np.testing.assert_array_equal(b.edges, a.edges)
    np.testing.assert_array_equal(b.faces, a.faces)


def test_engine_runs_without_torch():
    """Where torch cannot be imported (the Linux Python 3.13 zip), the whole engine runs: a bare
    cloud (orientation, refinement) and a mesh (surface samples with normals), and torch is
    never imported."""
    code = """
import sys
sys.modules["torch"] = None  # any import of torch raises ImportError
import numpy as np
import trimesh
from point2skeleton_addon.core import SkeletonizeOptions, model_info, skeletonize
from point2skeleton_addon.core.network.inference import load_network
assert load_network().backend == "numpy"
assert model_info()["skeletal_points"] == 100
mesh = trimesh.creation.capsule(height=2.0, radius=0.4)
bare = skeletonize(mesh.sample(3000, seed=0), options=SkeletonizeOptions(skeletal_points=40))
refined = skeletonize(mesh, options=SkeletonizeOptions(skeletal_points=40))
plain = skeletonize(mesh, options=SkeletonizeOptions(skeletal_points=40, refine=False))
for s in (bare, refined):  # the refined spheres: the capsule's inscribed balls, on its axis, one curve
    assert len(s.edges) == len(s.centers) - 1 >= 20 and not len(s.faces)
    assert np.abs(s.centers[:, :2]).max() < 0.05 and np.ptp(s.centers[:, 2]) > 1.8
    assert np.all((s.radii > 0.35) & (s.radii < 0.42))
assert len(plain.centers) == 40 and len(plain.edges) + len(plain.faces) > 0
assert (np.abs(plain.centers) <= mesh.bounds[1] + 1e-6).all()
assert sys.modules["torch"] is None  # never imported for real
print("ok")
"""
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr[-3000:]
    assert run.stdout.strip().endswith("ok")


def test_the_default_inference_path_never_imports_torch():
    """Torch is installed, yet a session's preload and skeletonize calls (a bare validation
    cloud: orientation, refinement; a mesh with its face normals; the network's links) run the
    numpy network on the CPU and never import torch, whose import alone costs a first click
    about 1.6 s; torch stays one ``backend="torch"`` away."""
    if not shapenet.DEFAULT_DATA.is_file():
        pytest.skip(f"needs the training data file {shapenet.DEFAULT_DATA}")
    code = """
import importlib.util, sys
import numpy as np
import trimesh
from point2skeleton_addon.core import SkeletonizeOptions, skeletonize
from point2skeleton_addon.core.network.inference import choose_backend, load_network
from point2skeleton_addon.core.preload import Preload
from tools import shapenet
assert importlib.util.find_spec("torch") is not None  # installed: only the default keeps it out
job = Preload().start()
assert job.wait(600) and job.error is None and job.network.backend == "numpy"
cloud = shapenet.load(shapenet.DEFAULT_DATA, "val").points[0]
bare = skeletonize(cloud)
mesh = trimesh.creation.capsule(height=2.0, radius=0.4)
refined = skeletonize(mesh, options=SkeletonizeOptions(skeletal_points=40))
plain = skeletonize(cloud, options=SkeletonizeOptions(refine=False))
assert choose_backend() == "numpy" and load_network().backend == "numpy"
print("torch loaded:", sorted(m for m in sys.modules if m == "torch" or m.startswith("torch.")))
print("bare:", len(bare.centers), float(np.abs(bare.centers).max()), float(bare.radii.min()))
print("capsule:", float(np.abs(refined.centers[:, :2]).max()), float(refined.radii.min()), float(refined.radii.max()))
print("plain:", len(plain.centers))
"""
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr[-3000:]
    out = dict(line.split(": ", 1) for line in run.stdout.strip().splitlines())
    assert out["torch loaded"] == "[]"
    count, extent, smallest = (float(x) for x in out["bare"].split())
    assert count >= 60 and extent <= 1.0 + 1e-6 and smallest > 0  # spheres inside the normalized box
    axis, small, large = (float(x) for x in out["capsule"].split())
    assert axis < 0.05 and 0.35 < small <= large < 0.42  # the capsule's inscribed balls, on its axis
    assert int(out["plain"]) == 100  # the network's own spheres, linked by its GAE
