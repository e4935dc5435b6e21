"""Build installable extension zips, one per platform and Blender Python, with Blender's builder.

For each target it copies the extension into a staging folder, downloads the runtime wheels of
``tools/requirements-runtime.txt`` for that platform and Python (minus numpy, which Blender
ships), writes ``platforms``, ``wheels`` and the Blender version range into the staged
manifest, then runs ``blender_ext.py build`` (from the bpy module, or ``blender --command
extension build``) and ``validate`` on the zip.

Dependencies are resolved here, not by pip: pip evaluates dependency markers against this
machine (torch's Linux-only CUDA requirements would be pulled for a Windows zip), so each wheel
is fetched with ``--no-deps`` and its ``Requires-Dist`` markers are evaluated for the target.

Every zip runs the model on the numpy inference path by default (``core/network/numpy_net.py``);
torch is bundled too, for ``POINT2SKELETON_BACKEND=torch``, where a CPU wheel of the pinned
version exists (``TORCH_CPU``).

    python -m tools.build_extension                          # linux-x64, Python 3.11 (Blender 4.2-5.0)
    python -m tools.build_extension --python 3.13            # linux-x64, Blender 5.1+
    python -m tools.build_extension --platforms windows-x64 macos-arm64 --python 3.11 3.13
    python -m tools.build_extension --all                    # every platform x both Pythons, with a size table
"""

from __future__ import annotations

import argparse
import glob
import importlib.util
import json
import re
import shutil
import subprocess
import sys
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path

from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

ROOT = Path(__file__).resolve().parents[1]
REQUIREMENTS = ROOT / "tools" / "requirements-runtime.txt"
SOURCES = ("__init__.py", "blender_manifest.toml", "point2skeleton_addon")
NOT_BUNDLED = {"numpy"}  # Blender ships it
PYTHONS = {"3.11": ("4.2.0", "5.1.0"), "3.13": ("5.1.0", None)}  # Blender versions [min, max) per Python

PIP_PLATFORMS = {
    "linux-x64": ["manylinux_2_28_x86_64", "manylinux_2_17_x86_64", "manylinux2014_x86_64", "linux_x86_64"],
    "linux-arm64": ["manylinux_2_28_aarch64", "manylinux_2_17_aarch64", "manylinux2014_aarch64"],
    "windows-x64": ["win_amd64"],
    "macos-arm64": ["macosx_11_0_arm64", "macosx_12_0_arm64", "macosx_13_0_arm64", "macosx_14_0_arm64"],
}
MARKERS = {  # packaging.markers environment of each target (python_version is added per build)
    "linux-x64": {
        "sys_platform": "linux",
        "platform_system": "Linux",
        "platform_machine": "x86_64",
        "os_name": "posix",
    },
    "linux-arm64": {
        "sys_platform": "linux",
        "platform_system": "Linux",
        "platform_machine": "aarch64",
        "os_name": "posix",
    },
    "windows-x64": {
        "sys_platform": "win32",
        "platform_system": "Windows",
        "platform_machine": "AMD64",
        "os_name": "nt",
    },
    "macos-arm64": {
        "sys_platform": "darwin",
        "platform_system": "Darwin",
        "platform_machine": "arm64",
        "os_name": "posix",
    },
}
# Where the pinned torch has a CPU wheel, and its local version label. Measured for 2.13.0: the
# Windows and macOS wheels on the index are CPU builds; the Linux ones there (x86_64 and aarch64,
# both Pythons) are CUDA builds (plus ~3 GB of NVIDIA wheels); a Linux x64 CPU build ("+cpu")
# is reachable here for Python 3.11 only. A target without one gets the numpy inference path.
TORCH_CPU = {"windows-x64": "", "macos-arm64": "", "linux-x64": "+cpu"}
GPU_REQUIREMENT = re.compile(r"^(nvidia-|cuda-|triton)")


@dataclass
class Built:
    """A validated zip: its target, whether torch is in it, zip size and installed size (bytes)."""

    path: Path
    platform: str
    python: str
    torch: bool
    size: int
    installed: int


def blender_ext_command(blender: str | None) -> list[str]:
    """The command prefix of Blender's extension tool."""
    if blender:
        return [blender, "--background", "--factory-startup", "--command", "extension"]
    spec = importlib.util.find_spec("bpy")
    if spec is None or spec.origin is None:
        raise SystemExit("need the bpy module (pip install bpy==5.0.1) or --blender PATH")
    pattern = Path(spec.origin).parent / "*" / "scripts" / "addons_core" / "bl_pkg" / "cli" / "blender_ext.py"
    found = glob.glob(str(pattern))
    if not found:
        raise SystemExit(f"blender_ext.py not found under {Path(spec.origin).parent}")
    return [sys.executable, found[0]]


def marker_env(platform: str, python: str) -> dict[str, str]:
    return {
        **MARKERS[platform],
        "python_version": python,
        "python_full_version": f"{python}.0",
        "implementation_name": "cpython",
        "platform_python_implementation": "CPython",
        "extra": "",
    }


def fetch(requirement: str, platform: str, python: str, cache: Path) -> Path | None:
    """Download one wheel (no dependencies) for the target into ``cache``; None if unreachable."""
    tag = python.replace(".", "")
    cmd = [
        sys.executable,
        "-m",
        "pip",
        "download",
        "--no-deps",
        "--only-binary=:all:",
        "--dest",
        str(cache),
        "--python-version",
        python,
        "--implementation",
        "cp",
        "--abi",
        f"cp{tag}",
        "--abi",
        "abi3",
        "--abi",
        "none",
        requirement,
    ]
    for p in PIP_PLATFORMS[platform]:
        cmd += ["--platform", p]
    run = subprocess.run(cmd, capture_output=True, text=True)
    found = re.findall(r"(?:Saved|File was already downloaded) (\S+\.whl)", run.stdout)
    if run.returncode != 0 or not found:
        return None
    return Path(found[-1])


def requires(wheel: Path) -> list[Requirement]:
    """The wheel's ``Requires-Dist`` entries."""
    with zipfile.ZipFile(wheel) as z:
        meta = next(n for n in z.namelist() if n.endswith(".dist-info/METADATA"))
        text = z.read(meta).decode()
    return [
        Requirement(line.split(":", 1)[1].strip()) for line in text.splitlines() if line.startswith("Requires-Dist:")
    ]


def for_target(requirements: list[Requirement], platform: str, python: str) -> list[Requirement]:
    """The requirements whose markers hold on the target (not on this machine)."""
    env = marker_env(platform, python)
    return [r for r in requirements if r.marker is None or r.marker.evaluate(env)]


def gpu_requirements(requirements: list[Requirement]) -> list[Requirement]:
    """The CUDA/NVIDIA/Triton ones: a torch wheel that needs them is a GPU build."""
    return [r for r in requirements if GPU_REQUIREMENT.match(canonicalize_name(r.name))]


def resolve(platform: str, python: str, cache: Path) -> tuple[list[Path], bool]:
    """Wheels for one target (top-level pins first, then their dependencies whose markers hold
    for the target) and whether torch is among them."""
    pins = [
        Requirement(line.split("#")[0].strip())
        for line in REQUIREMENTS.read_text().splitlines()
        if line.split("#")[0].strip()
    ]
    queue, wheels, seen, with_torch = [], [], set(), False
    for req in pins:
        name = canonicalize_name(req.name)
        if name == "torch":
            if platform not in TORCH_CPU:
                continue
            req = Requirement(f"torch=={next(iter(req.specifier)).version}{TORCH_CPU[platform]}")
        queue.append(req)
    while queue:
        req = queue.pop(0)
        name = canonicalize_name(req.name)
        if name in seen or name in NOT_BUNDLED:
            continue
        seen.add(name)
        wheel = fetch(f"{req.name}{req.specifier}", platform, python, cache)
        if wheel is None:
            if name == "torch" and platform.startswith("linux"):
                print(f"  {platform} py{python}: no CPU torch wheel ({req}) reachable: numpy only")
                continue
            raise SystemExit(f"error: no wheel of {req} for {platform}, Python {python} on the package index")
        deps = for_target(requires(wheel), platform, python)
        if name == "torch":
            gpu = gpu_requirements(deps)
            if gpu:
                raise SystemExit(f"error: {wheel.name} is a GPU build (needs {', '.join(map(str, gpu[:3]))}, ...)")
            with_torch = True
        wheels.append(wheel)
        queue += deps
    return wheels, with_torch


def stage(platform: str, python: str, workdir: Path, cache: Path) -> tuple[Path, bool]:
    """The extension's files, its wheels and the target's manifest fields, in ``workdir``."""
    src = workdir / "point2skeleton"
    src.mkdir()
    for name in SOURCES:
        path = ROOT / name
        if path.is_dir():
            shutil.copytree(path, src / name, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
        else:
            shutil.copy2(path, src / name)
    wheels, with_torch = resolve(platform, python, cache)
    (src / "wheels").mkdir()
    for w in wheels:
        shutil.copy2(w, src / "wheels" / w.name)
    lo, hi = PYTHONS[python]
    lines = (src / "blender_manifest.toml").read_text().splitlines()
    lines = [line for line in lines if not line.startswith("blender_version_min")]
    first_table = next(i for i, line in enumerate(lines) if line.startswith("["))
    extra = [f'blender_version_min = "{lo}"'] + ([f'blender_version_max = "{hi}"'] if hi else [])
    extra += [f"platforms = {json.dumps([platform])}", "wheels = ["]
    extra += [f'  "./wheels/{w.name}",' for w in sorted(wheels, key=lambda w: w.name)] + ["]", ""]
    (src / "blender_manifest.toml").write_text("\n".join(lines[:first_table] + extra + lines[first_table:]) + "\n")
    return src, with_torch


def installed_size(zip_path: Path) -> int:
    """Bytes on disk after Blender installs the zip: its files plus every wheel unpacked."""
    total = 0
    with zipfile.ZipFile(zip_path) as z:
        for info in z.infolist():
            if info.filename.endswith(".whl"):
                with z.open(info) as f, zipfile.ZipFile(f) as wheel:
                    total += sum(i.file_size for i in wheel.infolist())
            else:
                total += info.file_size
    return total


def build_one(platform: str, python: str, output_dir: Path, tool: list[str], cache: Path) -> Built:
    """Build and validate one zip, ``point2skeleton-<platform>-py<python>.zip``."""
    if platform not in PIP_PLATFORMS:
        raise SystemExit(f"unknown platform {platform}; choose from {', '.join(PIP_PLATFORMS)}")
    if python not in PYTHONS:
        raise SystemExit(f"unknown Python {python}; choose from {', '.join(PYTHONS)}")
    out = output_dir.resolve() / f"point2skeleton-{platform}-py{python}.zip"
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="p2s-build-") as tmp:
        src, with_torch = stage(platform, python, Path(tmp), cache)
        out.unlink(missing_ok=True)
        subprocess.run(
            tool + ["build", "--source-dir", str(src), "--output-filepath", str(out)],
            check=True,
            stdout=subprocess.DEVNULL,
        )
    subprocess.run(tool + ["validate", str(out)], check=True, stdout=subprocess.DEVNULL)
    return Built(out, platform, python, with_torch, out.stat().st_size, installed_size(out))


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--platforms", nargs="+", default=["linux-x64"], choices=sorted(PIP_PLATFORMS))
    p.add_argument(
        "--python",
        nargs="+",
        default=["3.11"],
        choices=sorted(PYTHONS),
        help="3.11 for Blender 4.2-5.0, 3.13 for Blender 5.1+",
    )
    p.add_argument("--all", action="store_true", help="every platform for both Pythons")
    p.add_argument("--output-dir", type=Path, default=ROOT / "dist")
    p.add_argument("--cache", type=Path, default=ROOT / "dist" / "wheel-cache", help="downloaded wheels, reused")
    p.add_argument("--blender", help="use this Blender executable's extension tool instead of the bpy module's")
    args = p.parse_args(argv)
    platforms, pythons = (list(PIP_PLATFORMS), list(PYTHONS)) if args.all else (args.platforms, args.python)
    tool = blender_ext_command(args.blender)
    args.cache.mkdir(parents=True, exist_ok=True)
    built = []
    for platform in platforms:
        for python in pythons:
            b = build_one(platform, python, args.output_dir, tool, args.cache)
            built.append(b)
            print(
                f"built {b.path} ({b.size / 2**20:.0f} MiB, {b.installed / 2**20:.0f} MiB installed, "
                f"{'numpy and torch' if b.torch else 'numpy'} bundled)",
                flush=True,
            )
    if len(built) > 1:
        print("\n| zip | bundled network backends | zip MiB | installed MiB |\n| --- | --- | --- | --- |")
        for b in built:
            print(
                f"| {b.path.name} | {'numpy, torch' if b.torch else 'numpy'} | {b.size / 2**20:.0f} | "
                f"{b.installed / 2**20:.0f} |"
            )


if __name__ == "__main__":
    main()
