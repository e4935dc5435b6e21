"""Build installable extension zips with Blender's own extension builder.

Copies the extension into a staging folder, downloads the runtime wheels of
``tools/requirements-runtime.txt`` (and their dependencies, minus numpy, which Blender ships)
for each target platform, writes ``platforms`` and ``wheels`` into the staged manifest, then runs
``blender_ext.py build`` (from the bpy module, or ``blender --command extension build``) and
``validate`` on every zip.

    python tools/build_extension.py                       # linux-x64, Python 3.11 (Blender 4.2-5.0)
    python tools/build_extension.py --platforms linux-x64 windows-x64 macos-arm64 --split-platforms
    python tools/build_extension.py --python 3.13         # Blender 5.1+
"""

from __future__ import annotations

import argparse
import glob
import importlib.util
import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
REQUIREMENTS = ROOT / "tools" / "requirements-runtime.txt"
SOURCES = ("__init__.py", "blender_manifest.toml", "point2skeleton_addon")
NOT_BUNDLED = ("numpy",)  # Blender ships it

PIP_PLATFORMS = {
    "linux-x64": ["manylinux_2_28_x86_64", "manylinux_2_17_x86_64", "manylinux2014_x86_64", "linux_x86_64"],
    "linux-arm64": ["manylinux_2_28_aarch64", "manylinux_2_17_aarch64", "manylinux2014_aarch64"],
    "windows-x64": ["win_amd64"],
    "macos-arm64": ["macosx_11_0_arm64", "macosx_12_0_arm64", "macosx_13_0_arm64", "macosx_14_0_arm64"],
}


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


def download_wheels(platform: str, python: str, dest: Path) -> list[Path]:
    """Runtime wheels for one platform and Python version, without the ones Blender ships."""
    if platform not in PIP_PLATFORMS:
        raise SystemExit(f"unknown platform {platform}; choose from {', '.join(PIP_PLATFORMS)}")
    tag = python.replace(".", "")
    cmd = [
        sys.executable,
        "-m",
        "pip",
        "download",
        "--quiet",
        "-r",
        str(REQUIREMENTS),
        "--dest",
        str(dest),
        "--only-binary=:all:",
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
    ]
    for p in PIP_PLATFORMS[platform]:
        cmd += ["--platform", p]
    if subprocess.run(cmd).returncode != 0:
        raise SystemExit(
            f"error: the runtime wheels for {platform}, Python {python} are not reachable from here "
            "(pip's message is above); build this target where they are"
        )
    wheels = sorted(dest.glob("*.whl"))
    for w in wheels:
        if w.name.split("-")[0].lower() in NOT_BUNDLED:
            w.unlink()
    return sorted(dest.glob("*.whl"))


def stage(platforms: list[str], python: str, workdir: Path) -> Path:
    src = workdir / "point2skeleton"
    src.mkdir()
    for name in SOURCES:
        path = ROOT / name
        if path.is_dir():
            shutil.copytree(path, src / name, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
        else:
            shutil.copy2(path, src / name)
    wheels: list[Path] = []
    for platform in platforms:
        got = download_wheels(platform, python, workdir / "download" / platform)
        (src / "wheels").mkdir(exist_ok=True)
        for w in got:
            if not (src / "wheels" / w.name).exists():
                shutil.copy2(w, src / "wheels" / w.name)
            wheels.append(src / "wheels" / w.name)
    names = sorted({w.name for w in wheels})
    manifest = (src / "blender_manifest.toml").read_text()
    lines = manifest.splitlines()
    first_table = next(i for i, line in enumerate(lines) if line.startswith("["))
    extra = [f"platforms = {json.dumps(platforms)}", "wheels = ["] + [f'  "./wheels/{n}",' for n in names] + ["]", ""]
    (src / "blender_manifest.toml").write_text("\n".join(lines[:first_table] + extra + lines[first_table:]) + "\n")
    return src


def build(platforms: list[str], python: str, output_dir: Path, split: bool, blender: str | None) -> list[Path]:
    """Build (and validate) the zips; returns their paths."""
    tool = blender_ext_command(blender)
    output_dir = output_dir.resolve()
    output_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="p2s-build-") as tmp:
        src = stage(platforms, python, Path(tmp))
        before = set(output_dir.glob("*.zip"))
        cmd = tool + ["build", "--source-dir", str(src)]
        if split:
            cmd += ["--output-dir", str(output_dir), "--split-platforms"]
        else:
            cmd += ["--output-filepath", str(output_dir / f"point2skeleton-{'-'.join(platforms)}-py{python}.zip")]
        subprocess.run(cmd, check=True)
    zips = sorted(set(output_dir.glob("*.zip")) - before) or sorted(output_dir.glob("*.zip"))
    for z in zips:
        subprocess.run(tool + ["validate", str(z)], check=True)
    return zips


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--platforms", nargs="+", default=["linux-x64"], choices=sorted(PIP_PLATFORMS))
    p.add_argument("--python", default="3.11", help="3.11 for Blender 4.2-5.0, 3.13 for Blender 5.1+")
    p.add_argument("--output-dir", type=Path, default=ROOT / "dist")
    p.add_argument("--split-platforms", action="store_true", help="one zip per platform")
    p.add_argument("--blender", help="use this Blender executable's extension tool instead of the bpy module's")
    args = p.parse_args(argv)
    for z in build(args.platforms, args.python, args.output_dir, args.split_platforms, args.blender):
        print(f"built {z} ({z.stat().st_size / 2**20:.0f} MiB)")


if __name__ == "__main__":
    main()
