"""First-click timings of the installed extension, each in a fresh Blender (bpy module) session.

Builds the zip for this Python (or takes ``--zip``), installs it into a temporary user-resources
folder, runs one untimed session (it writes the ``__pycache__`` files, as a user's first Blender
session after installing does: Blender writes bytecode, so ``PYTHONDONTWRITEBYTECODE`` is
dropped from the sessions' environment), then starts a new process per run and times, from the
operator call to its return:

- a bad selection (an empty mesh): reported before the engine is waited for (target 0.5 s);
- the first Skeletonize of a session (target 1.5 s), then a second click in the same session
  (the model is loaded once per session);
- on a 2000-point cloud (a vertex-only mesh: normals oriented, then refined) and a UV-sphere
  mesh (64 x 32, refined with its face normals);

with the background preload that registration starts (``core.preload``; on by default in an
interactive Blender, forced here with ``POINT2SKELETON_PRELOAD=1`` since the bpy module runs in
background mode) and without it (``=0``), the click ``--delays`` seconds after registration (a
user needs a few seconds to select an object; 0 is a click at once). While it waits, the main
thread sleeps in 5 ms steps and the longest step beyond that is reported ("stall": how long the
preload thread kept Python, and so Blender's interface scripts, from running), with the mean
step beyond 5 ms (the wait for the GIL each time Python is entered), and how long the preload
took ("preload s", wall time from registration).

    .venv-blender/bin/python -m tools.bench_first_click       # bpy 5.0.1, the Python 3.11 zip (torch)
    .venv-blender52/bin/python -m tools.bench_first_click     # bpy 5.2.3, the Python 3.13 zip (numpy)
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

import numpy as np

from tools import docs_page

ROOT = Path(__file__).resolve().parents[1]
MODULE = "bl_ext.user_default.point2skeleton"

INSTALL = """
import bpy, sys
assert bpy.ops.extensions.package_install_files(filepath=sys.argv[-1], repo="user_default",
                                                 enable_on_install=True) == {"FINISHED"}
"""

SESSION = f"""
MODULE = "{MODULE}"
import json, sys, time
start = time.perf_counter()
import bpy
import addon_utils
import numpy as np
enable = time.perf_counter()
addon_utils.enable(MODULE)
ready = time.perf_counter()
case, delay = sys.argv[-2], float(sys.argv[-1])
stall, waited, steps, last = 0.0, 0.0, 0, time.perf_counter()
while time.perf_counter() - ready < delay:  # the user selecting an object; Python runs every 5 ms
    time.sleep(0.005)
    now = time.perf_counter()
    stall, waited, steps, last = max(stall, now - last - 0.005), waited + now - last - 0.005, steps + 1, now
run = sys.modules[MODULE + ".point2skeleton_addon.blender.run"]
job = getattr(run, "PRELOAD", {{}}).get("job")  # None: no preload (or an extension without one)
preload_running = job is not None and job.running
if case == "bad":
    mesh = bpy.data.meshes.new("empty")
elif case == "sphere":
    bpy.ops.mesh.primitive_uv_sphere_add(segments=64, ring_count=32)
    mesh = bpy.context.active_object.data
else:
    rng = np.random.default_rng(0)
    p = rng.normal(size=(2000, 3))
    mesh = bpy.data.meshes.new("cloud")
    mesh.from_pydata((p / np.linalg.norm(p, axis=1, keepdims=True) * [1.0, 0.4, 0.4]).tolist(), [], [])
for o in list(bpy.data.objects):
    bpy.data.objects.remove(o)
obj = bpy.data.objects.new(case, mesh)
bpy.context.scene.collection.objects.link(obj)
obj.select_set(True)
bpy.context.view_layer.objects.active = obj
clicks, cpu = [], []
for _ in range(1 if case == "bad" else 2):
    t, c = time.perf_counter(), time.process_time()
    try:
        result = sorted(bpy.ops.point2skeleton.skeletonize())
    except RuntimeError as e:
        result = str(e).strip().splitlines()[-1]
    clicks.append(1000 * (time.perf_counter() - t))
    cpu.append(1000 * (time.process_time() - c))
    obj.select_set(True)
    bpy.context.view_layer.objects.active = obj
inference = sys.modules.get(MODULE + ".point2skeleton_addon.core.network.inference")
backend = inference.load_network().backend if inference and case != "bad" else None
loads = inference._torch_network.cache_info().misses + inference._load_numpy.cache_info().misses if inference else 0
print("RESULT " + json.dumps({{
    "case": case, "clicks_ms": clicks, "cpu_ms": cpu, "result": result, "backend": backend, "loads": loads,
    "register_ms": 1000 * (ready - enable), "stall_ms": 1000 * stall, "wait_ms": 1000 * waited / max(steps, 1),
    "preload_running": preload_running, "preload_s": job.seconds if job else None,
    "preload_error": repr(job.error) if job and job.error else None,
    "loaded": sorted(m for m in ("torch", "trimesh", "networkx") if m in sys.modules)}}))
"""


def run_session(case: str, delay: float, env: dict) -> dict:
    out = subprocess.run([sys.executable, "-c", SESSION, case, str(delay)], env=env, capture_output=True, text=True)
    line = next((ln for ln in out.stdout.splitlines() if ln.startswith("RESULT ")), None)
    if out.returncode or line is None:
        raise SystemExit(f"session {case} failed:\n{out.stdout[-2000:]}\n{out.stderr[-3000:]}")
    return json.loads(line[len("RESULT ") :])


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--zip", type=Path, help="extension zip (default: build it for this Python)")
    p.add_argument("--runs", type=int, default=3, help="fresh sessions per row")
    p.add_argument("--delays", type=float, nargs="+", default=[0.0, 2.0], help="seconds from registration to click")
    p.add_argument("--cases", nargs="+", default=["bad", "cloud", "sphere"], choices=["bad", "cloud", "sphere"])
    p.add_argument("--preload", nargs="+", default=["1", "0"], choices=["1", "0"], help="POINT2SKELETON_PRELOAD")
    docs_page.add_options(p, "performance.md")
    args = p.parse_args(argv)
    python = f"{sys.version_info.major}.{sys.version_info.minor}"
    with tempfile.TemporaryDirectory(prefix="p2s-bench-") as tmp:
        zip_path = args.zip
        if zip_path is None:
            subprocess.run(
                [sys.executable, str(ROOT / "tools" / "build_extension.py"), "--python", python, "--output-dir", tmp],
                check=True,
                stdout=subprocess.DEVNULL,
            )
            zip_path = next(Path(tmp).glob("*.zip"))
        env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
        env["BLENDER_USER_RESOURCES"] = str(Path(tmp) / "user")  # never the real configuration
        subprocess.run(
            [sys.executable, "-c", textwrap.dedent(INSTALL), str(zip_path)], env=env, check=True, capture_output=True
        )
        first = run_session("cloud", 0.0, {**env, "POINT2SKELETON_PRELOAD": "0"})  # writes the bytecode
        import bpy

        with docs_page.capture() as out:
            print(f"bpy {bpy.app.version_string}, Python {python}, {zip_path.name}, {args.runs} fresh sessions per row")
            print(
                f"first session after installing (compiles every module): cloud, no preload, "
                f"{first['clicks_ms'][0]:.0f} ms ({first['cpu_ms'][0]:.0f} ms cpu)"
            )
            print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs; cpu: the process's CPU time")
            print()
            print(
                "| case | preload | delay s | click 1 median ms (cpu) | max ms | click 2 median ms (cpu) "
                "| preload busy at click | preload s | max stall ms (mean) | register ms | loads | result | network |"
            )
            print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
            for case in args.cases:
                for preload in args.preload:
                    for delay in args.delays:
                        session_env = {**env, "POINT2SKELETON_PRELOAD": preload}
                        rows = [run_session(case, delay, session_env) for _ in range(args.runs)]
                        print(table_row(case, preload == "1", delay, rows), flush=True)
    docs_page.publish(args, "bench_first_click", docs_page.slug(f"python-{python}"), out.getvalue())


def table_row(case: str, preload: bool, delay: float, rows: list[dict]) -> str:
    """One row of the table: medians over the sessions ``rows``, the largest stall and click."""

    def median(key: str, i: int) -> float:
        return float(np.median([r[key][i] for r in rows]))

    later = f"{median('clicks_ms', 1):.0f} ({median('cpu_ms', 1):.0f})" if case != "bad" else "-"
    errors = sorted({r["preload_error"] for r in rows if r["preload_error"]})
    cells = [
        case,
        "on" if preload else "off",
        f"{delay:g}",
        f"{median('clicks_ms', 0):.0f} ({median('cpu_ms', 0):.0f})",
        f"{max(r['clicks_ms'][0] for r in rows):.0f}",
        later,
        f"{sum(r['preload_running'] for r in rows)}/{len(rows)}",
        f"{np.median(seconds):.1f}" if (seconds := [r["preload_s"] for r in rows if r["preload_s"]]) else "-",
        f"{max(r['stall_ms'] for r in rows):.0f} ({np.mean([r['wait_ms'] for r in rows]):.1f})",
        f"{np.median([r['register_ms'] for r in rows]):.0f}",
        str(max(r["loads"] for r in rows)),
        " ".join([str(rows[0]["result"]), *errors]),
        rows[0]["backend"] or "-",
    ]
    return "| " + " | ".join(cells) + " |"


if __name__ == "__main__":
    main()
