"""Headless batch skeletonization with Blender's importers.

    blender -b --python tools/batch_skeletonize.py -- --input FILE_OR_DIR --output DIR [--envelope] [--blend OUT.blend]
    python -m tools.batch_skeletonize --input FILE_OR_DIR --output DIR ...        # with the bpy module
    python -m tools.batch_skeletonize ... --armature [--max-bones 32 --root center ...]

Imports .ply, .obj, .stl and .glb files, skeletonizes each with the Point2Skeleton extension
(the installed one when enabled in Blender, else this checkout's code), and writes
``NAME.npz`` and ``NAME.ply`` skeletal meshes, ``NAME_envelope.ply`` with ``--envelope``, and
optionally one .blend with every source, skeleton and envelope; ``--armature`` also rigs each
source (the rig settings are ``RigOptions``'). A file that fails is reported and skipped; the
exit status is 1 if any failed, 2 for a bad setting or no input files.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from pathlib import Path

import bpy

EXTENSION_MODULE = "bl_ext.user_default.point2skeleton"
IMPORTERS = {
    ".ply": lambda p: bpy.ops.wm.ply_import(filepath=p),
    ".obj": lambda p: bpy.ops.wm.obj_import(filepath=p),
    ".stl": lambda p: bpy.ops.wm.stl_import(filepath=p),
    ".glb": lambda p: bpy.ops.import_scene.gltf(filepath=p),
}


def _args(argv: list[str], options, rig_options) -> argparse.Namespace:
    """The command line; the skeleton and envelope settings come from ``core.options`` (``options``),
    the rig's from ``core.rig.options`` (``rig_options``)."""
    p = argparse.ArgumentParser(
        prog="batch_skeletonize.py", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--input", type=Path, required=True, help="a file or a folder of .ply/.obj/.stl/.glb files")
    p.add_argument("--output", type=Path, required=True, help="output folder")
    p.add_argument("--envelope", action="store_true", help="also build and write the envelope (NAME_envelope.ply)")
    p.add_argument("--blend", type=Path, help="save a .blend with sources, skeletons and envelopes")
    p.add_argument("--armature", action="store_true", help="also build an armature and skin the source (or envelope)")
    options.add_arguments(p)
    rig_options.RigOptions.add_arguments(p)
    return p.parse_args(argv)


def _extension() -> str:
    """Package name of ``point2skeleton_addon``: the installed extension's if Blender has it
    installed (enabled here; a failure to enable is Blender's report), else the project's own
    (``pip install -e .``, registered here)."""
    import addon_utils

    installed = any(m.__name__ == EXTENSION_MODULE for m in addon_utils.modules())
    if installed and addon_utils.enable(EXTENSION_MODULE, default_set=False) is not None:
        return f"{EXTENSION_MODULE}.point2skeleton_addon"
    blender = importlib.import_module("point2skeleton_addon.blender")
    blender.register("point2skeleton_addon")
    return "point2skeleton_addon"


def main(argv: list[str]) -> int:
    package = _extension()
    options_module = importlib.import_module(f"{package}.core.options")
    rig_options_module = importlib.import_module(f"{package}.core.rig.options")
    errors = importlib.import_module(f"{package}.core.errors")
    args = _args(argv, options_module, rig_options_module)
    try:  # every setting is checked before any file is read
        options = options_module.from_arguments(args)
        rig_options = rig_options_module.RigOptions.from_arguments(args)
    except errors.InputError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    run = importlib.import_module(f"{package}.blender.run")
    objects = importlib.import_module(f"{package}.blender.objects")
    rig = importlib.import_module(f"{package}.blender.rigging") if args.armature else None
    from tqdm import tqdm

    files = (
        [args.input]
        if args.input.is_file()
        else sorted(f for f in args.input.iterdir() if f.suffix.lower() in IMPORTERS)
    )
    if not files:
        print(f"error: no .ply/.obj/.stl/.glb files at {args.input}", file=sys.stderr)
        return 2
    args.output.mkdir(parents=True, exist_ok=True)
    for obj in list(bpy.data.objects):  # start from an empty scene (keeps the enabled extension)
        bpy.data.objects.remove(obj)
    failed: list[str] = []
    for path in tqdm(files, desc="skeletonize", unit="file", file=sys.stderr):
        before = set(bpy.data.objects)
        try:
            if path.suffix.lower() not in IMPORTERS:
                raise ValueError(f"unsupported format '{path.suffix}'")
            IMPORTERS[path.suffix.lower()](str(path))
        except Exception as e:  # importers raise RuntimeError with Blender's message
            failed.append(path.name)
            tqdm.write(f"error: {path.name}: cannot import ({str(e).strip().splitlines()[-1]})", file=sys.stderr)
            for obj in set(bpy.data.objects) - before:
                bpy.data.objects.remove(obj)
            continue
        sources = [o for o in set(bpy.data.objects) - before if o.type in {"MESH", "POINTCLOUD"}]
        if not sources:
            failed.append(path.name)
            tqdm.write(f"error: {path.name}: the file holds no mesh or points", file=sys.stderr)
            continue
        try:
            outcome = run.skeletonize_objects(bpy.context, sources, options)
        except RuntimeError as e:
            print(f"error: {e}", file=sys.stderr)
            return 2
        if outcome.failed or not outcome.created:
            failed.append(path.name)
            for message in outcome.failed.values():
                tqdm.write(f"error: {path.name}: {message}", file=sys.stderr)
            continue
        for i, (source_name, made) in enumerate(outcome.created.items()):
            stem = path.stem if i == 0 else f"{path.stem}_{i}"
            skel_obj = made[0]
            skel = objects.skeleton_from_object(skel_obj)
            skel.save(args.output / f"{stem}.npz")
            skel.save(args.output / f"{stem}.ply")
            if len(made) > 1:
                objects.export_mesh_object(made[1], args.output / f"{stem}_envelope.ply")
            if rig is not None:
                try:
                    rig.rig_from_skeleton(
                        bpy.context,
                        skel_obj,
                        bpy.data.objects[source_name],
                        made[1] if len(made) > 1 else None,
                        rig_options,
                    )
                except (RuntimeError, errors.InputError) as e:
                    tqdm.write(f"warning: {path.name}: no armature ({e})", file=sys.stderr)
    if args.blend:
        args.blend.parent.mkdir(parents=True, exist_ok=True)
        bpy.ops.wm.save_as_mainfile(filepath=str(args.blend.resolve()))
    print(f"{len(files) - len(failed)} of {len(files)} files skeletonized into {args.output}")
    if failed:
        print(f"failed: {', '.join(failed)}", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    argv = sys.argv[sys.argv.index("--") + 1 :] if "--" in sys.argv else sys.argv[1:]
    code = main(argv)
    sys.stdout.flush()
    sys.exit(code)
