"""Batches over a folder (``core.batch`` through the command line): shards, resume, the manifest,
bad inputs, a full disk, and the same bytes from one process, worker processes and Ray."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from point2skeleton_addon.core import SkeletalMesh
from point2skeleton_addon.core.batch import BatchOptions, plan
from point2skeleton_addon.core.batch.jobs import shard_of
from point2skeleton_addon.core.batch.options import add_batch_arguments, from_batch_arguments
from point2skeleton_addon.core.batch.outputs import write_atomic
from point2skeleton_addon.core.errors import InputError
from tools import shapenet

CLI = [sys.executable, "-m", "point2skeleton_addon", "skeletonize"]


def _records(folder: Path, name: str = "manifest.jsonl") -> list[dict]:
    return [json.loads(line) for line in (folder / name).read_text().splitlines()]


@pytest.fixture(scope="module")
def shapes(tmp_path_factory) -> Path:
    """Six ShapeNet validation clouds (two in a subfolder) and a text file named ``.ply``."""
    if not shapenet.DEFAULT_DATA.is_file():
        pytest.skip(f"needs the ShapeNet data file {shapenet.DEFAULT_DATA}")
    data = shapenet.load(shapenet.DEFAULT_DATA, "val")
    folder = tmp_path_factory.mktemp("inputs")
    (folder / "sub").mkdir()
    for i, k in enumerate(range(0, 6 * 97, 97)):
        np.save(folder / ("sub" if i % 3 == 2 else ".") / f"shape{i}.npy", data.points[k])
    (folder / "broken.ply").write_text("this is not a ply file\n")
    return folder


def test_shards_cover_every_input_exactly_once(tmp_path):
    """Shards 0..N-1 of a folder are disjoint and together hold every input, and the split is
    a stable function of the relative path (the same on every machine and run)."""
    for i in range(40):
        (tmp_path / f"d{i % 3}").mkdir(exist_ok=True)
        (tmp_path / f"d{i % 3}" / f"s{i}.npy").write_bytes(b"")
    names = []
    for k in range(4):
        options = BatchOptions(shard=k, shards=4)
        names += [
            j.name
            for j in plan(tmp_path, (".npy",), {"skeleton": (str(tmp_path / "out"), ".npz")}, options, tmp_path).todo
        ]
    assert sorted(names) == sorted(f"d{i % 3}/s{i}.npy" for i in range(40))
    assert shard_of("d1/s4.npy", 4) == shard_of("d1/s4.npy", 4)
    assert len({shard_of(n, 4) for n in names}) == 4  # every shard gets some


def test_shard_comes_from_rank_and_world_size(monkeypatch):
    """``--shard`` when given, else torchrun's and SLURM scripts' ``RANK``/``WORLD_SIZE``;
    a shard out of range is refused, naming it."""
    import argparse

    p = argparse.ArgumentParser()
    add_batch_arguments(p)
    monkeypatch.setenv("RANK", "2")
    monkeypatch.setenv("WORLD_SIZE", "3")
    assert (from_batch_arguments(p.parse_args([])).shard, from_batch_arguments(p.parse_args([])).shards) == (2, 3)
    assert from_batch_arguments(p.parse_args(["--shard", "0/5"])).shards == 5
    with pytest.raises(InputError, match="shard 3/3"):
        from_batch_arguments(p.parse_args(["--shard", "3/3"]))


def test_two_inputs_writing_one_output_are_refused(tmp_path):
    (tmp_path / "a.npy").write_bytes(b"")
    (tmp_path / "a.ply").write_bytes(b"")
    with pytest.raises(InputError, match=r"a\.npy and a\.ply would both write"):
        plan(tmp_path, (".npy", ".ply"), {"skeleton": (str(tmp_path / "o"), ".npz")}, BatchOptions(), tmp_path)


def test_a_failed_write_leaves_no_file(tmp_path):
    """The output is written under a hidden name and renamed: a writer that fails half way
    leaves neither the output nor its partial file."""

    def half(path: Path) -> None:
        path.write_bytes(b"half")
        raise OSError(28, "No space left on device")

    with pytest.raises(OSError, match="No space"):
        write_atomic(str(tmp_path / "x.npz"), half)
    assert list(tmp_path.iterdir()) == []


def test_a_bad_file_is_recorded_and_the_batch_goes_on(shapes, tmp_path):
    """The text file named .ply fails with its problem named in the manifest; every good input
    is done, with its skeleton's counts; the exit status says a file failed. Run again, the
    done inputs are skipped and the failed one is left alone unless --retry-failed asks."""
    out = tmp_path / "out"
    r = subprocess.run([*CLI, str(shapes), "--output", str(out)], capture_output=True, text=True, timeout=600)
    assert r.returncode == 1, r.stderr[-2000:]
    records = {rec["input"]: rec for rec in _records(out)}
    assert records["broken.ply"]["status"] == "failed" and "broken.ply" in records["broken.ply"]["error"]
    done = [rec for name, rec in records.items() if name != "broken.ply"]
    assert len(done) == 6 and all(rec["status"] == "done" and rec["spheres"] > 10 for rec in done)
    for rec in done:
        skel = SkeletalMesh.load(out / rec["input"].replace(".npy", ".npz"))
        assert skel.num_vertices == rec["spheres"] and len(skel.faces) == rec["faces"]
    again = subprocess.run([*CLI, str(shapes), "--output", str(out)], capture_output=True, text=True, timeout=600)
    assert again.returncode == 1 and "1 failed before" in again.stdout
    second = _records(out)[len(records) :]
    assert sorted(rec["status"] for rec in second) == ["skipped"] * 6
    retry = subprocess.run(
        [*CLI, str(shapes), "--output", str(out), "--retry-failed"], capture_output=True, text=True, timeout=600
    )
    assert [rec["input"] for rec in _records(out)[len(records) + 6 :] if rec["status"] == "failed"] == ["broken.ply"]
    assert retry.returncode == 1


def test_a_killed_batch_resumes_without_redoing_or_missing_a_file(shapes, tmp_path):
    """Killed (SIGKILL) once half of the inputs are done, then run again: every input ends with
    its output, none of the first run's outputs is written again, and no partial file is left."""
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [*CLI, str(shapes), "--output", str(out)], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE
    )
    manifest = out / "manifest.jsonl"
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and proc.poll() is None:
        if manifest.is_file() and sum(1 for rec in _records(out) if rec["status"] == "done") >= 3:
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    first = {p: p.stat().st_mtime_ns for p in out.rglob("*.npz")}
    assert 3 <= len(first) < 6
    subprocess.run([*CLI, str(shapes), "--output", str(out)], capture_output=True, timeout=600)
    final = {p: p.stat().st_mtime_ns for p in out.rglob("*.npz")}
    assert len(final) == 6 and all(final[p] == t for p, t in first.items())
    assert not [p for p in out.rglob(".*") if p.is_file()]
    statuses = [rec["status"] for rec in _records(out)]
    assert statuses.count("skipped") == len(first)


def _full_disk(tmp_path: Path) -> Path:
    """A 48 KiB tmpfs, unmounted by the caller; skips where mounting is not allowed."""
    mount = tmp_path / "full"
    mount.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=48k", "tmpfs", str(mount)], capture_output=True, text=True)
    if r.returncode != 0:
        pytest.skip(f"cannot mount a small tmpfs to fill ({r.stderr.strip() or 'not permitted'})")
    return mount


def test_a_full_disk_is_recorded_and_loses_nothing(shapes, tmp_path):
    """Outputs to a disk that fills up: each input that cannot be written is recorded as failed
    with the system's message, every output that is there is whole, and the manifest (on
    another disk) has a record for every input."""
    disk = _full_disk(tmp_path)
    try:
        (disk / "filler").write_bytes(b"\0" * 36 * 1024)
        r = subprocess.run(
            [*CLI, str(shapes), "--output", str(disk / "out"), "--manifest", str(tmp_path)],
            capture_output=True,
            text=True,
            timeout=600,
        )
        assert r.returncode == 1
        records = _records(tmp_path)
        assert len(records) == 7
        full = [rec for rec in records if rec["error"] and "No space left" in rec["error"]]
        assert full, records
        for p in (disk / "out").rglob("*.npz"):
            assert SkeletalMesh.load(p).num_vertices > 10
        assert not [p for p in (disk / "out").rglob(".*") if p.is_file()]
    finally:
        subprocess.run(["umount", str(disk)], check=False)


def _outputs(folder: Path) -> dict[str, bytes]:
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*.np[zy]"))} | {
        p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*.ply"))
    }


def test_workers_and_ray_write_the_same_bytes_as_one_process(shapes, tmp_path):
    """The same inputs through one process, two worker processes and Ray tasks on a local Ray
    (this machine's CPUs) give byte-identical skeletal meshes and envelopes."""
    import ray  # the [cluster] extra; tools/requirements-dev.txt pins it for this test

    assert not ray.is_initialized()
    got = {}
    for name, flags in {"one": [], "workers": ["--workers", "2"], "ray": ["--engine", "ray"]}.items():
        out = tmp_path / name
        r = subprocess.run(
            [*CLI, str(shapes), "--output", str(out), "--envelope", str(out / "env"), *flags],
            capture_output=True,
            text=True,
            timeout=600,
        )
        assert r.returncode == 1, r.stderr[-2000:]  # the broken file
        got[name] = _outputs(out)
    assert len(got["one"]) == 12
    assert got["workers"] == got["one"]
    assert got["ray"] == got["one"]
