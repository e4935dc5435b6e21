import numpy as np
import pytest

from point2skeleton_addon.core.errors import InputError
from point2skeleton_addon.core.skeleton.skeletal_mesh import SkeletalMesh


@pytest.fixture
def skel():
    rng = np.random.default_rng(0)
    return SkeletalMesh(rng.random((6, 3)), rng.random(6) + 0.1, [[0, 1], [1, 2]], [[2, 3, 4], [3, 4, 5]])


@pytest.mark.parametrize("suffix", [".npz", ".obj", ".ply"])
def test_round_trip(tmp_path, skel, suffix):
    path = skel.save(tmp_path / f"s{suffix}")
    back = SkeletalMesh.load(path)
    np.testing.assert_allclose(back.centers, skel.centers, rtol=1e-6)
    np.testing.assert_allclose(back.radii, skel.radii, rtol=1e-6)
    assert np.array_equal(back.edges, skel.edges) and np.array_equal(back.faces, skel.faces)


def test_npz_has_exactly_the_four_keys(tmp_path, skel):
    with np.load(skel.save(tmp_path / "s.npz")) as d:
        assert sorted(d.files) == ["centers", "edges", "faces", "radii"]
        assert d["centers"].dtype == np.float64 and d["centers"].shape == (6, 3)


def test_ply_has_a_radius_vertex_property(tmp_path, skel):
    from plyfile import PlyData

    ply = PlyData.read(str(skel.save(tmp_path / "s.ply")))
    np.testing.assert_allclose(ply["vertex"]["radius"], skel.radii)


def test_invalid_indices_and_formats_are_refused(tmp_path):
    with pytest.raises(ValueError, match="outside"):
        SkeletalMesh(np.zeros((2, 3)), [1, 1], [[0, 2]])
    with pytest.raises(InputError, match=r"'\.stl'"):
        SkeletalMesh(np.zeros((2, 3)), [1, 1]).save(tmp_path / "x.stl")
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    with pytest.raises(InputError, match="not a readable"):
        SkeletalMesh.load(bad)
    with pytest.raises(InputError, match="file not found"):
        SkeletalMesh.load(tmp_path / "missing.ply")
