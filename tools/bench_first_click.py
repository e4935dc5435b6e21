"""First-click timings of the installed extension, each in a fresh Blender (bpy module) session.

Builds the zip for this Python (or takes ``--zip``), installs it into a temporary user-resources
folder, then starts a new process per run and times, from the operator call to its return:

- a bad selection (an empty mesh): reported before the engine, trimesh or torch load (target 0.5 s);
- the first Skeletonize of a session (engine import, model load, network), target 1.5 s, then a
  second click in the same session (the model is loaded once per session);
- on a UV-sphere mesh (refined) and a 2000-point cloud (a vertex-only mesh, not refined).

    .venv-blender/bin/python tools/bench_first_click.py       # bpy 5.0.1, the Python 3.11 zip (torch)
    .venv-blender52/bin/python tools/bench_first_click.py     # bpy 5.2.3, the Python 3.13 zip (numpy)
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
addon_utils.enable(MODULE)
ready = time.perf_counter()
case = sys.argv[-1]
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
core = sys.modules.get(MODULE + ".point2skeleton_addon.core.inference")
backend = core.load_network().backend if core and case != "bad" else None
print("RESULT " + json.dumps({{"case": case, "clicks_ms": clicks, "cpu_ms": cpu, "result": result, "backend": backend,
                             "session_start_ms": 1000 * (ready - start),
                             "loaded": sorted(m for m in ("torch", "trimesh", "networkx") if m in sys.modules)}}))
"""


def run_session(case: str, env: dict) -> dict:
    out = subprocess.run([sys.executable, "-c", SESSION, case], env=env, capture_output=True, text=True)
    line = next((ln for ln in out.stdout.splitlines() if ln.startswith("RESULT ")), None)
    if out.returncode or line is None:
        raise SystemExit(f"session {case} failed:\n{out.stdout[-2000:]}\n{out.stderr[-3000:]}")
    return json.loads(line[len("RESULT ") :])


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--zip", type=Path, help="extension zip (default: build it for this Python)")
    p.add_argument("--runs", type=int, default=5, help="fresh sessions per case")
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
        env = {**os.environ, "BLENDER_USER_RESOURCES": str(Path(tmp) / "user")}  # never the real config
        subprocess.run(
            [sys.executable, "-c", textwrap.dedent(INSTALL), str(zip_path)], env=env, check=True, capture_output=True
        )
        import bpy

        print(f"bpy {bpy.app.version_string}, Python {python}, {zip_path.name}, {args.runs} fresh sessions per case")
        print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs; cpu ms: process CPU time of the click")
        print(
            "| case | click 1 median ms | max ms | cpu ms | click 2 median ms | cpu ms | result | modules loaded "
            "| network |"
        )
        print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
        for case in ("bad", "cloud", "sphere"):
            rows = [run_session(case, env) for _ in range(args.runs)]
            first = [r["clicks_ms"][0] for r in rows]
            cpu1 = np.median([r["cpu_ms"][0] for r in rows])
            second = [r["clicks_ms"][1] for r in rows if len(r["clicks_ms"]) > 1]
            cpu2 = [r["cpu_ms"][1] for r in rows if len(r["cpu_ms"]) > 1]
            later = f"{np.median(second):.0f} | {np.median(cpu2):.0f}" if second else "- | -"
            print(
                f"| {case} | {np.median(first):.0f} | {max(first):.0f} | {cpu1:.0f} | {later} | "
                f"{rows[0]['result']} | {', '.join(rows[0]['loaded']) or '-'} | {rows[0]['backend'] or '-'} |",
                flush=True,
            )


if __name__ == "__main__":
    main()
