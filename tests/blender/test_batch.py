"""tools/batch_skeletonize.py end to end with the bpy module, on a folder with a corrupt file."""

from __future__ import annotations

import os
import subprocess
import sys

import bpy
import numpy as np

from tests.support import ROOT
from tests.support.blender import USER_RESOURCES, capsule_points


def _ply_points(path, points):
    header = (
        f"ply\nformat ascii 1.0\nelement vertex {len(points)}\nproperty float x\nproperty float y\n"
        "property float z\nend_header\n"
    )
    path.write_text(header + "\n".join(" ".join(f"{v:.6f}" for v in p) for p in points) + "\n")


def _obj_box(path, extents):
    x, y, z = np.asarray(extents) / 2
    v = [(sx * x, sy * y, sz * z) for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]
    f = [(1, 3, 4, 2), (5, 6, 8, 7), (1, 2, 6, 5), (3, 7, 8, 4), (1, 5, 7, 3), (2, 4, 8, 6)]
    path.write_text("".join(f"v {a} {b} {c}\n" for a, b, c in v) + "".join(f"f {a} {b} {c} {d}\n" for a, b, c, d in f))


def test_batch_folder_with_a_corrupt_file(extension, tmp_path):
    src = tmp_path / "in"
    src.mkdir()
    _ply_points(src / "capsule.ply", capsule_points(2000))
    _obj_box(src / "plank.obj", [2.0, 0.4, 0.1])
    (src / "broken.stl").write_bytes(b"solid nothing\nthis is not an stl\n")
    out, blend = tmp_path / "out", tmp_path / "scene.blend"
    env = dict(os.environ, BLENDER_USER_RESOURCES=USER_RESOURCES)
    r = subprocess.run(
        [
            sys.executable,
            str(ROOT / "tools" / "batch_skeletonize.py"),
            "--input",
            str(src),
            "--output",
            str(out),
            "--envelope",
            "--armature",
            "--blend",
            str(blend),
        ],
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 1, r.stdout + r.stderr
    assert "broken.stl" in r.stderr
    names = sorted(p.name for p in out.iterdir())
    assert names == [
        "capsule.npz",
        "capsule.ply",
        "capsule_envelope.ply",
        "plank.npz",
        "plank.ply",
        "plank_envelope.ply",
    ]
    with np.load(out / "capsule.npz") as d:
        assert sorted(d.files) == ["centers", "edges", "faces", "radii"]
        assert (np.linalg.norm(d["centers"][:, 1:], axis=1) < 0.25).all()  # inside the capsule
    with bpy.data.libraries.load(str(blend)) as (data_from, _):
        objects = set(data_from.objects)
    assert {"capsule_skeleton", "capsule_envelope", "plank", "plank_skeleton", "plank_rig"} <= objects
    assert any(name.startswith("capsule") and name.endswith("_rig") for name in objects)


def test_help_lists_every_setting(extension):
    # the settings' docs come from core.options; a bare "%" in one crashed argparse's --help
    env = dict(os.environ, BLENDER_USER_RESOURCES=USER_RESOURCES)
    r = subprocess.run(
        [sys.executable, str(ROOT / "tools" / "batch_skeletonize.py"), "--help"],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr
    assert "--no-ignore-strays" in r.stdout and "--skeletal-points" in r.stdout and "under 2 % of" in r.stdout
