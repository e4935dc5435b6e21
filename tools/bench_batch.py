"""Batch throughput and robustness: files per second for one process, worker processes and Ray,
a killed run resumed, and a corrupt file and a full disk among good inputs.

    .venv/bin/python -m tools.bench_batch [--shapes 120] [--write-docs]

The inputs are ShapeNet validation clouds written as ``.npy`` files. Each run is the command
line a user types (``python -m point2skeleton_addon skeletonize IN --output OUT ...``), timed
from start to exit (start-up, model loading and Ray's start included).
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from tools import docs_page, shapenet

CLI = [sys.executable, "-m", "point2skeleton_addon", "skeletonize"]


def _inputs(folder: Path, count: int) -> None:
    data = shapenet.load(shapenet.DEFAULT_DATA, "val")
    pick = np.random.default_rng(0).choice(len(data.points), count, replace=False)
    for i, k in enumerate(pick):
        np.save(folder / f"{data.categories[k]}_{i:03d}.npy", data.points[k])


def _records(folder: Path, name: str = "manifest.jsonl") -> list[dict]:
    return [json.loads(line) for line in (folder / name).read_text().splitlines() if line.strip()]


def _timed(args: list[str]) -> float:
    start = time.perf_counter()
    subprocess.run([*CLI, *args], capture_output=True, check=False)
    return time.perf_counter() - start


def _throughput(inputs: Path, root: Path, count: int) -> list[tuple[str, float, float]]:
    """For each engine over the same inputs (the outputs compared byte for byte): the seconds
    from start to exit, and the files per second once running: the inputs done between the
    tenth record of the manifest and the last, over the time between them (``Record.finished``),
    start-up (interpreters, the model, Ray) excluded."""
    runs = {"1 process": [], "--workers 2": ["--workers", "2"], "--engine ray (local)": ["--engine", "ray"]}
    seconds, outputs = [], {}
    for name, flags in runs.items():
        out = root / name.replace(" ", "_").strip("-")
        wall = _timed([str(inputs), "--output", str(out), *flags])
        stamps = sorted(r["finished"] for r in _records(out))
        seconds.append((name, wall, (len(stamps) - 10) / (stamps[-1] - stamps[9])))
        outputs[name] = {p.name: p.read_bytes() for p in out.glob("*.npz")}
    reference = outputs["1 process"]
    assert len(reference) == count, f"{len(reference)} of {count} outputs"
    for name, got in outputs.items():
        assert got == reference, f"{name}: outputs differ from one process's"
    return seconds


def _resume(inputs: Path, out: Path, count: int) -> dict[str, int]:
    """Kill (SIGKILL) a run once half of the inputs are done, run it again, and count."""
    proc = subprocess.Popen(
        [*CLI, str(inputs), "--output", str(out)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    while proc.poll() is None:
        if (out / "manifest.jsonl").is_file() and len(_records(out)) >= count // 2:
            break
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    before = {p: p.stat().st_mtime_ns for p in out.glob("*.npz")}
    subprocess.run([*CLI, str(inputs), "--output", str(out)], capture_output=True, check=False)
    after = {p: p.stat().st_mtime_ns for p in out.glob("*.npz")}
    return {
        "done when killed": len(before),
        "redone": sum(after[p] != t for p, t in before.items()),
        "missing": count - len(after),
        "partial files": sum(1 for p in out.glob(".*") if p.is_file()),
    }


def _bad_inputs(inputs: Path, root: Path) -> list[str]:
    """A text file named .ply among the inputs, and outputs to a disk that fills up (a small
    tmpfs, where this machine lets it be mounted): what the manifest says."""
    lines = []
    (inputs / "broken.ply").write_text("this is not a ply file\n")
    out = root / "bad"
    code = subprocess.run([*CLI, str(inputs), "--output", str(out)], capture_output=True, check=False).returncode
    rec = next(r for r in _records(out) if r["input"] == "broken.ply")
    done = sum(r["status"] == "done" for r in _records(out))
    error = rec["error"].replace(f"{inputs}/", "")  # the message names the file, not this run's scratch folder
    lines.append(f"| corrupt file among good ones | exit {code}; {done} done; `broken.ply`: {error} |")
    disk = root / "full"
    disk.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=256k", "tmpfs", str(disk)], capture_output=True).returncode:
        lines.append("| full disk | not measured: this machine cannot mount a small tmpfs |")
        return lines
    try:
        (disk / "filler").write_bytes(bytes(224 * 1024))  # room for a few outputs only
        code = subprocess.run(
            [*CLI, str(inputs), "--output", str(disk / "out"), "--manifest", str(root)],
            capture_output=True,
            check=False,
        ).returncode
        records = _records(root)
        full = [r for r in records if r["error"] and "No space" in r["error"]]
        whole = sum(1 for _ in (disk / "out").glob("*.npz"))
        partial = sum(1 for p in (disk / "out").glob(".*") if p.is_file())
        lines.append(
            f"| full disk (32 KiB free) | exit {code}; {len(records)} records for {len(records)} inputs; {whole} whole "
            f"outputs, {partial} partial files; {len(full)} recorded as `{full[0]['error'] if full else '-'}` |"
        )
    finally:
        subprocess.run(["umount", str(disk)], check=False)
    return lines


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--shapes", type=int, default=120, help="inputs of the throughput runs (default 120)")
    p.add_argument("--robustness-shapes", type=int, default=40, help="inputs of the resume and bad-input runs")
    docs_page.add_options(p, "performance.md")
    args = p.parse_args()
    with tempfile.TemporaryDirectory() as tmp, docs_page.capture() as out:
        root = Path(tmp)
        inputs = root / "in"
        inputs.mkdir()
        _inputs(inputs, args.shapes)
        seconds = _throughput(inputs, root, args.shapes)
        base_wall, base_rate = seconds[0][1], seconds[0][2]
        print(
            f"| engine | {args.shapes} files, s | files per second | speed-up "
            "| files per second once running | speed-up |"
        )
        print("| --- | --- | --- | --- | --- | --- |")
        for name, wall, rate in seconds:
            print(
                f"| {name} | {wall:.1f} | {args.shapes / wall:.2f} | {base_wall / wall:.2f}x "
                f"| {rate:.2f} | {rate / base_rate:.2f}x |"
            )
        print(
            "\nOnce running: the inputs recorded between the manifest's tenth record and its last, over the "
            "time between them (start-up excluded, as in a data set's batch that runs for hours)."
        )
        print()
        robust = root / "robust"
        robust.mkdir()
        for f in sorted(inputs.glob("*.npy"))[: args.robustness_shapes]:
            (robust / f.name).symlink_to(f)
        resumed = _resume(robust, root / "resume", args.robustness_shapes)
        print("| killed at half way, then run again | count |")
        print("| --- | --- |")
        for k, v in resumed.items():
            print(f"| {k} | {v} |")
        print()
        print("| bad input | what the batch did |")
        print("| --- | --- |")
        for line in _bad_inputs(robust, root):
            print(line)
    docs_page.publish(
        args, "bench_batch", docs_page.slug(f"{args.shapes}-shapes"), out.getvalue(), f"{os.cpu_count()} CPUs"
    )


if __name__ == "__main__":
    main()
