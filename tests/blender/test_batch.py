"""tools/batch_skeletonize.py end to end with the bpy module, on a folder with a corrupt file."""

from __future__ import annotations

import importlib
import json
import os
import subprocess
import sys

import bpy
import numpy as np

from tests.support import ROOT
from tests.support.blender import MODULE, USER_RESOURCES, capsule_points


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
    assert "Add-on not loaded" not in r.stdout + r.stderr
    names = sorted(p.name for p in out.iterdir())
    assert names == [
        "capsule.npz",
        "capsule.ply",
        "capsule_envelope.ply",
        "manifest.jsonl",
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
    records = {rec["input"]: rec for rec in map(json.loads, (out / "manifest.jsonl").read_text().splitlines())}
    assert records["broken.stl"]["status"] == "failed" and "cannot import" in records["broken.stl"]["error"]
    assert records["capsule.ply"]["status"] == "done" and records["capsule.ply"]["spheres"] > 10
    # run again: what is done is skipped and kept as it is; the failed file is left alone
    written = {p.name: p.stat().st_mtime_ns for p in out.iterdir() if p.suffix in (".npz", ".ply")}
    again = _batch("--input", str(src), "--output", str(out), "--envelope", timeout=600)
    assert again.returncode == 1 and "2 skipped" in again.stdout and "1 failed before" in again.stdout, again.stdout
    assert {p.name: p.stat().st_mtime_ns for p in out.iterdir() if p.suffix in (".npz", ".ply")} == written


def test_workers_are_refused_with_what_to_do_instead(extension, tmp_path):
    """Blender's batch runs in one Blender process: more workers or Ray are refused before any
    file is read, pointing at --shard and the plain command line."""
    r = _batch("--input", str(tmp_path), "--output", str(tmp_path / "out"), "--workers", "2")
    assert r.returncode == 2 and "--shard" in r.stderr, r.stderr


def _batch(*args, timeout=120):
    env = dict(os.environ, BLENDER_USER_RESOURCES=USER_RESOURCES)
    command = [sys.executable, str(ROOT / "tools" / "batch_skeletonize.py"), *args]
    return subprocess.run(command, env=env, capture_output=True, text=True, timeout=timeout)


def test_help_lists_every_setting(extension):
    """The flags come from ``SkeletonizeOptions`` and ``RigOptions``: one for each field."""
    r = _batch("--help")
    assert r.returncode == 0, r.stderr
    assert "under 2 % of" in r.stdout  # argparse formats help with %: a doc's "%" must reach it escaped
    package = f"{MODULE}.point2skeleton_addon.core"
    skeleton = importlib.import_module(f"{package}.options").SkeletonizeOptions
    rig = importlib.import_module(f"{package}.rig.options").RigOptions
    for options in (skeleton, rig):
        for f, s in options.settings():
            if s.cli == "":
                continue
            flag = s.cli or "--" + f.name.replace("_", "-")
            if f.default is True:
                flag = flag.replace("--", "--no-", 1)
            assert flag in r.stdout.split(), flag


def test_a_bad_rig_setting_is_refused_before_any_file_is_read(extension, tmp_path):
    (tmp_path / "in").mkdir()
    _ply_points(tmp_path / "in" / "capsule.ply", capsule_points(500))
    r = _batch("--input", str(tmp_path / "in"), "--output", str(tmp_path / "out"), "--armature", "--max-bones", "0")
    assert r.returncode == 2 and "max_bones must be at least 1" in r.stderr, r.stderr
    assert not (tmp_path / "out").exists()


def test_without_the_installed_extension_it_runs_this_checkout_quietly(tmp_path):
    """No extension in Blender's user folder: the checkout's code, with no add-on error printed."""
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(tmp_path), PYTHONPATH=str(ROOT))
    command = [sys.executable, str(ROOT / "tools" / "batch_skeletonize.py"), "--help"]
    r = subprocess.run(command, env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and "--max-bones" in r.stdout, r.stderr
    assert "Add-on not loaded" not in r.stdout + r.stderr
