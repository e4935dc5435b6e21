"""The command line's ``segment`` on a folder: one ``.npz`` of labels per input (and a coloured
``.ply``), a bad file reported while the others are written, a non-zero exit, a rerun that
skips what is done, and a folder of skeletons by name (``--skeleton``) used for the inputs."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh

from point2skeleton_addon.core.engine import skeletonize
from point2skeleton_addon.core.options import SkeletonizeOptions
from point2skeleton_addon.core.parts import segment
from point2skeleton_addon.core.skeleton.skeletal_mesh import SkeletalMesh
from point2skeleton_addon.core.surface.io import read_geometry
from tests.support import ROOT
from tests.support.real import CHARACTERS

WOLF = CHARACTERS / "wolf" / "wolf-1.obj"
CHAIR = ROOT / "tools" / "samples" / "chair.ply"


def _cli(*args):
    return subprocess.run(
        [sys.executable, "-m", "point2skeleton_addon", *map(str, args)], cwd=ROOT, capture_output=True, text=True
    )


@pytest.fixture
def folder(tmp_path: Path) -> Path:
    """A real character mesh, the bundled ShapeNet chair cloud and a file that is not a mesh."""
    if not WOLF.is_file():
        pytest.skip(f"the real characters are not here ({WOLF} is absent)")
    src = tmp_path / "in"
    (src / "animals").mkdir(parents=True)
    shutil.copy(WOLF, src / "animals" / "wolf.obj")
    shutil.copy(CHAIR, src / "chair.ply")
    (src / "broken.ply").write_bytes(b"ply\nthis is not a ply file\n")
    return src


def test_a_folder_is_segmented_file_by_file_and_a_bad_file_is_reported(folder, tmp_path):
    out, colored = tmp_path / "parts", tmp_path / "colored"
    r = _cli("segment", folder, "--output", out, "--colored", colored)
    assert r.returncode == 1, r.stderr
    assert "broken.ply" in r.stderr and "Traceback" not in r.stderr
    assert "2 done" in r.stdout and "1 failed" in r.stdout
    assert sorted(p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file()) == [
        "animals/wolf.npz",
        "chair.npz",
        "manifest.jsonl",
    ]

    mesh, _ = read_geometry(folder / "animals" / "wolf.obj")
    assert isinstance(mesh, trimesh.Trimesh)
    wolf = np.load(out / "animals" / "wolf.npz")
    kinds = wolf["part_kinds"]
    assert wolf["face_labels"].shape == (len(mesh.faces),) and wolf["vertex_labels"].shape == (len(mesh.vertices),)
    assert "point_labels" not in wolf
    assert set(kinds.tolist()) <= {"curve", "sheet", "blob"} and 3 <= len(kinds) <= 20  # body, legs, head, tail
    assert set(np.unique(wolf["face_labels"]).tolist()) == set(range(len(kinds)))
    assert wolf["skeleton_labels"].min() >= 0 and wolf["skeleton_labels"].max() < len(kinds)

    points = np.asarray(read_geometry(CHAIR)[0])
    chair = np.load(out / "chair.npz")
    assert chair["point_labels"].shape == (len(points),) and "face_labels" not in chair
    assert chair["point_labels"].max() < len(chair["part_kinds"]) and len(chair["part_kinds"]) >= 2

    painted = trimesh.load(colored / "animals" / "wolf.ply", process=False)
    assert isinstance(painted, trimesh.Trimesh) and len(painted.faces) == len(mesh.faces)
    face_colors = np.asarray(painted.visual.face_colors)  # pyright: ignore[reportAttributeAccessIssue, reportOptionalMemberAccess]
    assert len(np.unique(face_colors[:, :3], axis=0)) == len(kinds)  # one colour per part
    cloud = trimesh.load(colored / "chair.ply")
    assert len(np.asarray(cloud.vertices)) == len(points)  # pyright: ignore[reportAttributeAccessIssue]
    assert not (colored / "broken.ply").exists()

    records = [json.loads(line) for line in (out / "manifest.jsonl").read_text().splitlines()]
    status = {r["input"]: r["status"] for r in records}
    assert status == {"animals/wolf.obj": "done", "chair.ply": "done", "broken.ply": "failed"}

    again = _cli("segment", folder, "--output", out, "--colored", colored)  # done ones skipped, the bad one left
    assert again.returncode == 1 and "2 skipped" in again.stdout and "1 failed before" in again.stdout


def test_a_folder_needs_folder_outputs(folder, tmp_path):
    r = _cli("segment", folder, "--output", tmp_path / "labels.npz")
    assert r.returncode == 2 and "must be a folder" in r.stderr
    r = _cli("segment", folder, "--output", tmp_path / "o", "--skeleton", tmp_path / "s.npz")
    assert r.returncode == 2 and "--skeleton must be a folder of skeletons" in r.stderr and "s.npz" in r.stderr
    assert not (tmp_path / "o").exists()
    r = _cli("segment", CHAIR, "--output", tmp_path / "chair.npz", "--skeleton", folder)
    assert r.returncode == 2 and "must be its skeletal mesh file" in r.stderr
    assert not (tmp_path / "chair.npz").exists()


def test_a_folder_is_segmented_by_its_skeletons_by_name(folder, tmp_path):
    # the batch user's two steps: skeletonize the folder, then segment it by those skeletons
    skeletons = tmp_path / "skeletons"
    r = _cli("skeletonize", folder, "--output", skeletons)
    assert r.returncode == 1 and (skeletons / "animals" / "wolf.npz").is_file()  # broken.ply fails here too
    wolf_skel = SkeletalMesh.load(skeletons / "animals" / "wolf.npz")
    # the chair's skeleton, from the other seed, as an .obj: found by name whatever its format
    chair_skel = skeletonize(read_geometry(CHAIR)[0], options=SkeletonizeOptions(seed=1))
    (skeletons / "chair.npz").unlink()
    chair_skel.save(skeletons / "chair.obj")
    chair_skel = SkeletalMesh.load(skeletons / "chair.obj")
    out = tmp_path / "parts"
    r = _cli("segment", folder, "--output", out, "--skeleton", skeletons)
    assert r.returncode == 1 and "2 done" in r.stdout and "1 failed" in r.stdout
    wolf = np.load(out / "animals" / "wolf.npz")
    assert wolf["skeleton_labels"].shape == (wolf_skel.num_vertices,)
    assert 3 <= len(wolf["part_kinds"]) <= 20  # body, legs, head, tail
    chair = np.load(out / "chair.npz")
    assert chair["skeleton_labels"].shape == (chair_skel.num_vertices,) and len(chair["part_kinds"]) >= 2
    given = segment(read_geometry(CHAIR)[0], chair_skel)  # the labels by that skeleton, not by a fresh one
    assert given.point_labels is not None and np.array_equal(chair["point_labels"], given.point_labels)
    assert np.array_equal(chair["skeleton_labels"], given.skeleton_labels)

    # an input without a skeleton fails, named, while the others are written
    (skeletons / "chair.obj").unlink()
    again = tmp_path / "again"
    r = _cli("segment", folder, "--output", again, "--skeleton", skeletons)
    assert r.returncode == 1 and "1 done" in r.stdout and "2 failed" in r.stdout
    assert "no skeleton for chair.ply" in r.stderr and "chair.npz is absent" in r.stderr
    assert (again / "animals" / "wolf.npz").is_file() and not (again / "chair.npz").exists()


def test_one_file_is_segmented_and_a_bad_one_writes_nothing(tmp_path):
    out = tmp_path / "chair.npz"
    r = _cli("segment", CHAIR, "--output", out, "--colored", tmp_path / "chair.ply")
    assert r.returncode == 0, r.stderr
    points = np.asarray(read_geometry(CHAIR)[0])
    labels = np.load(out)
    assert labels["point_labels"].shape == (len(points),)
    assert "parts (" in r.stdout and (tmp_path / "chair.ply").is_file()
    (tmp_path / "bad.obj").write_text("")
    r = _cli("segment", tmp_path / "bad.obj", "--output", tmp_path / "bad.npz")
    assert r.returncode == 2 and r.stderr.startswith("error:") and not (tmp_path / "bad.npz").exists()
