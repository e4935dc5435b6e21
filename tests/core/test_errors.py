"""Every error a user can cause is one of the package's own types with the problem named, and the
command line reports it in one line with a non-zero status; no bare ValueError or RuntimeError is
raised in the engine."""

import ast
import re
from pathlib import Path

import numpy as np
import pytest
import trimesh

from point2skeleton_addon.core import envelope
from point2skeleton_addon.core.cli import main
from point2skeleton_addon.core.errors import USER_ERRORS, InputError, InternalError, WeightsError
from point2skeleton_addon.core.geometry.point_ops import farthest_point_order
from point2skeleton_addon.core.network.inference import choose_backend, load_network
from point2skeleton_addon.core.network.torch_file import TorchFileError
from point2skeleton_addon.core.skeleton.skeletal_mesh import SkeletalMesh
from point2skeleton_addon.core.surface.io import read_geometry
from tests.support import ROOT

CORE = ROOT / "point2skeleton_addon" / "core"


def _segment() -> SkeletalMesh:
    return SkeletalMesh(np.array([[0.0, 0, 0], [1, 0, 0]]), np.array([0.2, 0.3]), edges=np.array([[0, 1]]))


@pytest.mark.parametrize(
    ("skel", "arguments", "message"),
    [
        (SkeletalMesh(np.empty((0, 3)), np.empty(0)), {}, "the skeletal mesh is empty"),
        (SkeletalMesh(np.array([[0.0, np.nan, 0], [1, 0, 0]]), np.array([0.2, 0.3])), {}, "NaN or infinite centers"),
        (_segment(), {"resolution": 6}, "envelope resolution must be 0..5, got 6"),
        (_segment(), {"resolution": -1}, "envelope resolution must be 0..5, got -1"),
        (_segment(), {"edge_fraction": -0.1}, "envelope edge_fraction must be >= 0, got -0.1"),
        (_segment(), {"edge_fraction": float("nan")}, "envelope edge_fraction must be >= 0, got nan"),
    ],
)
def test_a_bad_envelope_input_is_an_input_error_naming_it(skel, arguments, message):
    with pytest.raises(InputError, match=re.escape(message)):
        envelope(skel, **arguments)


def test_a_good_envelope_input_still_gives_a_closed_surface():
    mesh = envelope(_segment())
    assert mesh.is_watertight and mesh.volume > 0
    assert mesh.bounds[0][0] == pytest.approx(-0.2, abs=0.01) and mesh.bounds[1][0] == pytest.approx(1.3, abs=0.01)


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        ({"centers": np.zeros((3, 3)), "radii": np.ones(2)}, "3 centers but 2 radii"),
        ({"centers": np.zeros((3, 3)), "radii": np.ones(3), "edges": [[0, 3]]}, "edges index a vertex outside 0..2"),
        ({"centers": np.zeros((3, 3)), "radii": np.ones(3), "faces": [[0, 1, -1]]}, "faces index a vertex outside"),
    ],
)
def test_an_inconsistent_skeletal_mesh_is_an_input_error(arguments, message):
    with pytest.raises(InputError, match=re.escape(message)):
        SkeletalMesh(**arguments)


def _binary_ply(path: Path) -> bytes:
    trimesh.creation.icosphere(subdivisions=2).export(path)
    return path.read_bytes()


def _binary_stl(path: Path) -> bytes:
    trimesh.creation.icosphere(subdivisions=2).export(path)
    return path.read_bytes()


@pytest.mark.parametrize(
    ("name", "content", "message"),
    [
        ("table.ply", b"1 2 3\n4 5 6\n7 8 9\n", "not a valid PLY file: it does not start with a 'ply' line"),
        ("words.ply", b"hello\nthis is text\n", "not a valid PLY file: it does not start with a 'ply' line"),
        ("short.ply", b"ply\n", "not a valid PLY file: its second line is not 'format"),
        ("open.ply", b"ply\nformat ascii 1.0\nelement vertex 3\n", "not a valid PLY file: its header does not end"),
        ("truncated.ply", _binary_ply, "not a valid PLY file, damaged or truncated"),
        ("empty.ply", b"", "file is empty"),
        ("words.stl", b"hello\nthis is text\n", "no vertices read: not a valid STL file"),
        ("truncated.stl", _binary_stl, "no vertices read: not a valid STL file"),
        ("words.obj", b"hello\nthis is text\n", "no vertices read: not a valid OBJ file"),
        ("bad_face.obj", b"v 1 2\nf 1 2 3\n", "not a valid OBJ file, damaged or truncated"),
        ("words.off", b"hello\n", "not a valid OFF file, damaged or truncated"),
    ],
)
def test_a_bad_geometry_file_is_an_input_error_naming_the_file_and_format(tmp_path, name, content, message):
    path = tmp_path / name
    if callable(content):  # the first half of a good binary file
        whole = content(tmp_path / f"whole{path.suffix}")
        content = whole[: len(whole) // 2]
    path.write_bytes(content)
    with pytest.raises(InputError) as caught:
        read_geometry(path)
    assert str(caught.value).startswith(f"{path}: ") and message in str(caught.value)


def test_a_good_ply_still_reads_as_its_mesh(tmp_path):
    sphere = trimesh.creation.icosphere(subdivisions=2)
    sphere.export(tmp_path / "sphere.ply")
    mesh, normals = read_geometry(tmp_path / "sphere.ply")
    assert normals is None and isinstance(mesh, trimesh.Trimesh)
    np.testing.assert_allclose(np.sort(np.asarray(mesh.vertices), axis=0), np.sort(sphere.vertices, axis=0), atol=1e-6)


def test_the_command_line_reports_a_text_file_named_ply_in_one_line(tmp_path, capsys):
    path = tmp_path / "points.ply"
    path.write_text("0 0 0\n1 0 0\n0 1 0\n0 0 1\n")
    assert main(["skeletonize", str(path), "--output", str(tmp_path / "o.npz")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and "points.ply: not a valid PLY file" in err[0]
    assert not (tmp_path / "o.npz").exists()


def test_the_command_line_reports_a_bad_skeleton_file_in_one_line(tmp_path, capsys):
    path = tmp_path / "s.npz"
    np.savez(path, centers=np.zeros((3, 3)), radii=np.ones(2), edges=np.zeros((0, 2)), faces=np.zeros((0, 3)))
    assert main(["envelope", str(path), "--output", str(tmp_path / "e.ply")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and "s.npz" in err[0] and "3 centers but 2 radii" in err[0]
    assert not (tmp_path / "e.ply").exists()


def test_a_bad_model_file_is_a_weights_error_naming_the_file(tmp_path):
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"not a zip file at all")
    with pytest.raises(WeightsError, match=r"junk\.pt") as caught:
        load_network(junk, backend="numpy")
    assert isinstance(caught.value.__cause__, TorchFileError)
    assert issubclass(TorchFileError, USER_ERRORS)


def test_an_unknown_backend_or_a_numpy_gpu_is_an_input_error():
    with pytest.raises(InputError, match="unknown backend 'jax'"):
        choose_backend("jax")
    with pytest.raises(InputError, match="numpy backend runs on the CPU only, not on device 'cuda'"):
        load_network(backend="numpy", device="cuda")


def test_a_broken_invariant_is_an_internal_error_not_a_user_error():
    with pytest.raises(InternalError, match="cannot take 5 farthest points from 4"):
        farthest_point_order(np.zeros((4, 3), np.float32), 5)
    assert not issubclass(InternalError, USER_ERRORS)


def _bare_raises(path: Path) -> list[str]:
    """``file:line`` of each ``raise ValueError(...)`` or ``raise RuntimeError(...)`` in ``path``."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Raise) and node.exc is not None:
            exc = node.exc.func if isinstance(node.exc, ast.Call) else node.exc
            if isinstance(exc, ast.Name) and exc.id in ("ValueError", "RuntimeError"):
                found.append(f"{path.relative_to(ROOT)}:{node.lineno}")
    return found


def test_the_engine_raises_no_bare_value_or_runtime_error():
    files = sorted(CORE.rglob("*.py"))
    assert len(files) > 40
    assert [hit for path in files for hit in _bare_raises(path)] == []
