import subprocess
import sys
import warnings

import numpy as np
import pytest
import trimesh

from point2skeleton_addon.core import skeletonize
from point2skeleton_addon.core.cli import main
from point2skeleton_addon.core.skeleton.skeletal_mesh import SkeletalMesh
from point2skeleton_addon.core.surface.io import read_geometry
from tests.support import ROOT
from tests.support.shapes import capsule_mesh, capsule_points, mesh_samples


def _cli(*args):
    return subprocess.run(
        [sys.executable, "-m", "point2skeleton_addon", *map(str, args)], cwd=ROOT, capture_output=True, text=True
    )


def test_single_file_with_envelope(tmp_path):
    src = tmp_path / "capsule.xyz"
    np.savetxt(src, capsule_points(2500))
    out, env = tmp_path / "skel.ply", tmp_path / "env.ply"
    r = _cli("skeletonize", src, "--output", out, "--envelope", env, "--skeletal-points", 50, "--seed", 3)
    assert r.returncode == 0, r.stderr
    skel = SkeletalMesh.load(out)
    # the bare cloud is refined: its 50 network spheres move onto the capsule's axis (radius 0.25), one curve
    assert 2 < skel.num_vertices <= 75 and not len(skel.faces) and len(skel.edges) == skel.num_vertices - 1
    assert np.abs(skel.centers[:, 1:]).max() < 0.03 and np.ptp(skel.centers[:, 0]) > 1.4
    np.testing.assert_allclose(skel.radii, 0.25, atol=0.03)
    mesh = trimesh.load(env, process=False)  # keep the union's vertices (touching parts share no vertex)
    assert mesh.is_watertight and mesh.volume > 0


def test_envelope_command(tmp_path):
    skel = SkeletalMesh([[0, 0, 0], [1, 0, 0]], [0.2, 0.1], [[0, 1]])
    skel.save(tmp_path / "s.npz")
    assert main(["envelope", str(tmp_path / "s.npz"), "--output", str(tmp_path / "e.obj"), "--resolution", "3"]) == 0
    assert trimesh.load(tmp_path / "e.obj", process=False).is_watertight


def test_batch_skips_a_bad_file_and_keeps_going(tmp_path):
    folder = tmp_path / "in"
    folder.mkdir()
    np.save(folder / "a.npy", capsule_points(2000, seed=1))
    trimesh.creation.box(extents=[1, 0.2, 0.1]).export(folder / "b.off")
    (folder / "c.ply").write_bytes(b"ply\nthis is not a ply file\n")
    (folder / "d.obj").write_text("")
    out = tmp_path / "out"
    r = _cli("skeletonize", folder, "--output", out, "--format", "obj")
    assert r.returncode == 1
    assert sorted(p.name for p in out.iterdir()) == ["a.obj", "b.obj", "manifest.jsonl"]
    assert "c.ply" in r.stderr and "d.obj" in r.stderr and "empty" in r.stderr
    assert "Traceback" not in r.stderr
    assert SkeletalMesh.load(out / "b.obj").num_vertices > 0


@pytest.mark.parametrize(
    ("content", "name", "message"),
    [
        (None, "missing.ply", "file not found"),
        (b"", "empty.xyz", "file is empty"),
        (b"x y\n1 2\n3 4\n", "flat.txt", "no row of at least three numbers"),
        (b"1 2 3\n4 5 6\n7 8 nine\n", "word.xyz", "not a table of numbers"),
        (b"garbage", "bad.npy", "cannot read"),
        (np.ones((10, 3)), "same.npy", "identical"),
        (np.full((10, 3), np.nan), "nan.npy", "NaN or inf"),
        (np.zeros((10, 2)), "flat.npy", "(M, 3)"),
        (np.eye(3), "three.npy", "at least 4"),
        (np.empty((0, 3)), "none.npy", "no points"),
    ],
)
def test_user_errors_are_one_line_with_a_nonzero_status(tmp_path, content, name, message):
    path = tmp_path / name
    if isinstance(content, bytes):
        path.write_bytes(content)
    elif content is not None:
        np.save(path, content)
    r = _cli("skeletonize", path, "--output", tmp_path / "o.npz")
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:") and message in lines[0], r.stderr
    assert not (tmp_path / "o.npz").exists()


def test_bad_output_suffix_is_refused(tmp_path):
    np.save(tmp_path / "a.npy", capsule_points(500))
    r = _cli("skeletonize", tmp_path / "a.npy", "--output", tmp_path / "o.txt")
    assert r.returncode == 2 and "must end in one of" in r.stderr


def _capsule_with_normals(n=3000):
    return mesh_samples(capsule_mesh(), n, seed=2)


def test_point_normals_are_read_from_ply_xyz_and_npy(tmp_path):
    from plyfile import PlyData, PlyElement

    from point2skeleton_addon.core.surface.io import read_geometry

    pts, normals = _capsule_with_normals(300)
    table = np.hstack([pts, normals])
    vertex = np.array([tuple(r) for r in table], dtype=[(k, "f4") for k in ("x", "y", "z", "nx", "ny", "nz")])
    PlyData([PlyElement.describe(vertex, "vertex")]).write(str(tmp_path / "a.ply"))
    np.savetxt(tmp_path / "a.xyz", table)
    np.save(tmp_path / "a.npy", table)
    np.save(tmp_path / "bare.npy", pts)
    for name in ("a.ply", "a.xyz", "a.npy"):
        data, got = read_geometry(tmp_path / name)
        np.testing.assert_allclose(data, pts, atol=1e-6)
        np.testing.assert_allclose(got, normals, atol=1e-6)
    assert read_geometry(tmp_path / "bare.npy")[1] is None
    mesh, none = read_geometry(_write_box(tmp_path))
    assert isinstance(mesh, trimesh.Trimesh) and none is None


def test_colour_columns_are_not_read_as_normals(tmp_path):
    """``x y z r g b`` (a photogrammetry export) is a bare cloud, with a warning naming the
    file; ``x y z r g b nx ny nz`` has its normals after the colours. Read as normals, the
    colours put half of a capsule's centers outside it."""
    from point2skeleton_addon.core.surface.io import read_geometry

    pts, normals = _capsule_with_normals(2000)
    rgb = np.random.default_rng(0).integers(40, 220, (len(pts), 3)).astype(float)
    np.savetxt(tmp_path / "rgb.xyz", np.hstack([pts, rgb]), fmt="%.6f")
    np.save(tmp_path / "rgb01.npy", np.hstack([pts, rgb / 255]))
    np.savetxt(tmp_path / "rgbn.xyz", np.hstack([pts, rgb, normals]), fmt="%.6f")
    for name in ("rgb.xyz", "rgb01.npy"):
        with pytest.warns(UserWarning, match=rf"{name}: columns 4-6 hold no unit normals"):
            data, got = read_geometry(tmp_path / name)
        assert got is None
        np.testing.assert_allclose(data, pts, atol=1e-6)
    data, got = read_geometry(tmp_path / "rgbn.xyz")
    np.testing.assert_allclose(got, normals, atol=1e-5)
    with pytest.warns(UserWarning):
        skel = skeletonize(*read_geometry(tmp_path / "rgb.xyz"))
    axis = np.linalg.norm(skel.centers[:, 1:], axis=1)  # the capsule's axis is x, its radius 0.25
    assert np.median(axis) < 0.05 and axis.max() < 0.25


def _write_box(tmp_path):
    path = tmp_path / "box.ply"
    trimesh.creation.box(extents=[1, 0.2, 0.1]).export(path)
    return path


def test_a_cloud_with_normals_is_refined_unless_told_not_to(tmp_path):
    pts, normals = _capsule_with_normals()
    np.savetxt(tmp_path / "c.xyz", np.hstack([pts, normals]))
    axis, skel = {}, {}
    for flag in ((), ("--no-refine",)):
        out = tmp_path / f"s{len(flag)}.npz"
        assert main(["skeletonize", str(tmp_path / "c.xyz"), "--output", str(out), *flag]) == 0
        skel[flag] = SkeletalMesh.load(out)
        axis[flag] = np.median(np.hypot(skel[flag].centers[:, 1], skel[flag].centers[:, 2]))
    refined, alone = skel[()], skel[("--no-refine",)]
    # refined: on the axis of the capsule (radius 0.25), one curve, each radius its inscribed ball's
    assert axis[()] < 0.02 and len(refined.faces) == 0 and len(refined.edges) == refined.num_vertices - 1
    assert np.median(np.abs(refined.radii - 0.25)) < 0.01
    # the network alone: its own 100 spheres, further from the axis
    assert alone.num_vertices == 100 and axis[("--no-refine",)] > 2 * axis[()]


@pytest.mark.parametrize("command", [[], ["skeletonize"], ["envelope"]])
def test_help_lists_every_setting(command, capsys):
    # argparse formats help strings with %: a setting's doc with a bare "%" crashed ``skeletonize --help``
    with pytest.raises(SystemExit) as done:
        main([*command, "--help"])
    assert done.value.code == 0
    text = capsys.readouterr().out
    assert text.startswith("usage:")
    if command == ["skeletonize"]:
        assert "--no-ignore-strays" in text and "under 2 % of the points" in text


@pytest.mark.parametrize("suffix", [".stl", ".glb", ".gltf"])
def test_stl_and_gltf_meshes_are_read_welded_and_placed(tmp_path, suffix):
    # STL stores each triangle with its own corners and is welded; a glTF node's transform places its mesh
    mesh = capsule_mesh()
    scene = trimesh.Scene()
    scene.add_geometry(mesh, transform=trimesh.transformations.translation_matrix([3.0, 0.0, 0.0]))
    src = tmp_path / f"capsule{suffix}"
    (mesh.copy().apply_translation([3.0, 0.0, 0.0]) if suffix == ".stl" else scene).export(src)
    got, normals = read_geometry(src)
    assert isinstance(got, trimesh.Trimesh) and normals is None
    assert len(got.vertices) == len(mesh.vertices) and got.is_watertight
    np.testing.assert_allclose(got.bounds, mesh.bounds + [3.0, 0.0, 0.0], atol=1e-5)
    out = tmp_path / "skel.npz"
    assert main(["skeletonize", str(src), "--output", str(out)]) == 0
    skel = SkeletalMesh.load(out)
    assert not len(skel.faces) and np.abs(skel.centers[:, 1:]).max() < 0.02  # a curve on the axis
    assert 3.0 - 0.8 < skel.centers[:, 0].min() and skel.centers[:, 0].max() < 3.0 + 0.8
    np.testing.assert_allclose(skel.radii, 0.25, atol=0.03)


@pytest.mark.parametrize(
    ("name", "head", "delimiter", "extra"),
    [
        ("cloud.csv", "X,Y,Z,Nx,Ny,Nz\n", ",", "normals"),
        ("cloud.txt", "//X;Y;Z\n", ";", None),
        ("cloud.xyz", "# exported\nx y z r g b\n", " ", "colours"),
        ("cloud.pts", "{count}\n", " ", "intensity"),  # Leica's: a point count, then x y z intensity r g b
    ],
)
def test_point_tables_as_tools_write_them(tmp_path, name, head, delimiter, extra):
    pts, normals = mesh_samples(capsule_mesh(), 1500)
    columns = [pts]
    if extra == "normals":
        columns.append(normals)
    elif extra == "colours":
        columns.append(np.full((len(pts), 3), 128.0))
    elif extra == "intensity":
        columns += [np.full((len(pts), 1), -1200.0), np.full((len(pts), 3), 200.0)]
    path = tmp_path / name
    with open(path, "w") as f:
        f.write(head.format(count=len(pts)))
        np.savetxt(f, np.hstack(columns), delimiter=delimiter, fmt="%.6f")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        got, got_normals = read_geometry(path)
    np.testing.assert_allclose(got, pts, atol=1e-6)
    assert (got_normals is not None) == (extra == "normals")
    if extra == "normals":
        np.testing.assert_allclose(got_normals, normals, atol=1e-5)
    assert any("no unit normals" in str(w.message) for w in caught) == (extra in ("colours", "intensity"))


def test_a_dense_cloud_is_told_about_surface_points(tmp_path):
    for n, told in ((2000, False), (9000, True)):
        src = tmp_path / f"capsule{n}.xyz"
        np.savetxt(src, capsule_points(n))
        r = _cli("skeletonize", src, "--output", tmp_path / f"s{n}.npz")
        assert r.returncode == 0, r.stderr
        assert ("note: " in r.stderr and f"of the cloud's {n} points" in r.stderr) == told, r.stderr
    r = _cli("skeletonize", tmp_path / "capsule9000.xyz", "--output", tmp_path / "t.npz", "--surface-points", 4000)
    assert r.returncode == 0 and "note: " not in r.stderr  # 9000 points are under 4 x 4000
