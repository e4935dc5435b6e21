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
import time
from pathlib import Path

import bpy

EXTENSION_MODULE = "bl_ext.user_default.point2skeleton"
SUFFIXES = {"ply": ".ply", "envelope": "_envelope.ply", "skeleton": ".npz"}  # each input's outputs: NAME<suffix>
IMPORTERS = {
    ".ply": lambda p: bpy.ops.wm.ply_import(filepath=p),
    ".obj": lambda p: bpy.ops.wm.obj_import(filepath=p),
    ".stl": lambda p: bpy.ops.wm.stl_import(filepath=p),
    ".glb": lambda p: bpy.ops.import_scene.gltf(filepath=p),
}


def _args(argv: list[str], options, rig_options, batch_options) -> argparse.Namespace:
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
    batch_options.add_batch_arguments(p)
    return p.parse_args(argv)


def _extension() -> str:
    """Package name of ``point2skeleton_addon``: the installed extension's if Blender has it
    installed (enabled here; a failure to enable is Blender's report), else the project's own
    (``pip install -e .``; ``main`` registers its Blender layer once the arguments are read)."""
    import addon_utils

    installed = any(m.__name__ == EXTENSION_MODULE for m in addon_utils.modules())
    if installed and addon_utils.enable(EXTENSION_MODULE, default_set=False) is not None:
        return f"{EXTENSION_MODULE}.point2skeleton_addon"
    return "point2skeleton_addon"


def main(argv: list[str]) -> int:
    package = _extension()
    if package != "point2skeleton_addon":
        return _main(argv, package)
    # this checkout's Blender layer, registered for the run and unregistered before any exit (an
    # exit with it registered, as after --help, crashes bpy 4.2 at shutdown)
    blender = importlib.import_module("point2skeleton_addon.blender")
    blender.register(package)
    try:
        return _main(argv, package)
    finally:
        blender.unregister()


def _main(argv: list[str], package: str) -> int:
    options_module = importlib.import_module(f"{package}.core.options")
    rig_options_module = importlib.import_module(f"{package}.core.rig.options")
    errors = importlib.import_module(f"{package}.core.errors")
    args = _args(argv, options_module, rig_options_module, importlib.import_module(f"{package}.core.batch.options"))
    try:  # every setting is checked before any file is read
        options = options_module.from_arguments(args)
        rig_options = rig_options_module.RigOptions.from_arguments(args)
    except errors.InputError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    batch_module = importlib.import_module(f"{package}.core.batch")
    batch_options = importlib.import_module(f"{package}.core.batch.options")
    try:
        batch = batch_options.from_batch_arguments(args)
        if batch.workers > 1 or batch.engine != "local":
            raise errors.InputError(
                "Blender's batch runs in this one Blender process: run several, each with --shard I/N, "
                "or the plain command line (python -m point2skeleton_addon skeletonize) for --workers and Ray"
            )
        kinds = ["ply", "envelope", "skeleton"] if args.envelope else ["ply", "skeleton"]
        outputs = {k: (str(args.output), SUFFIXES[k]) for k in kinds}  # the skeleton last: it marks an input done
        plan = batch_module.plan(args.input, tuple(IMPORTERS), outputs, batch, args.output)
    except errors.InputError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    for obj in list(bpy.data.objects):  # start from an empty scene (keeps the enabled extension)
        bpy.data.objects.remove(obj)
    work = Work(
        package,
        options,
        rig_options if args.armature else None,
        importlib.import_module(f"{package}.core.batch.manifest").Record,
        importlib.import_module(f"{package}.core.batch.outputs").write_atomic,
    )
    try:
        counts = batch_module.run(plan, work, None, batch)
    except errors.USER_ERRORS as e:  # the model or the engine, not one file: every file would fail
        print(f"error: {e}", file=sys.stderr)
        return 2
    if args.blend:
        args.blend.parent.mkdir(parents=True, exist_ok=True)
        bpy.ops.wm.save_as_mainfile(filepath=str(args.blend.resolve()))
    print(batch_module.summary(counts, plan, str(args.output)))
    return 1 if counts["failed"] or counts["failed before"] else 0


def _numbered(path: str, suffix: str, i: int) -> str:
    """``path`` (ending in ``suffix``) for a file's ``i``-th object: ``NAME_i<suffix>``, the first one's as it is."""
    return f"{path[: -len(suffix)]}_{i}{suffix}" if i else path


class Work:
    """One file's work in this Blender: import it, skeletonize what it holds, write NAME.npz and
    NAME.ply (and NAME_envelope.ply, and an armature with ``rig_options``), each atomically; a
    file that cannot be imported or skeletonized is the record's error. The extension's modules
    come from ``package`` (the installed extension's or this checkout's)."""

    def __init__(self, package: str, options, rig_options, record, write_atomic) -> None:
        self.options, self.rig_options = options, rig_options
        self.run = importlib.import_module(f"{package}.blender.run")
        self.objects = importlib.import_module(f"{package}.blender.objects")
        self.rig = importlib.import_module(f"{package}.blender.rigging") if rig_options is not None else None
        self.errors = importlib.import_module(f"{package}.core.errors")
        self.record, self.write_atomic = record, write_atomic

    def __call__(self, job, _settings):
        path, start = job.source, time.perf_counter()
        before = set(bpy.data.objects)

        def failed(message: str):
            return self.record(job.name, "failed", seconds=round(time.perf_counter() - start, 3), error=message)

        try:
            IMPORTERS[path.suffix.lower()](str(path))
        except RuntimeError as e:  # an importer's error carries Blender's message
            for obj in set(bpy.data.objects) - before:
                bpy.data.objects.remove(obj)
            return failed(f"cannot import ({str(e).strip().splitlines()[-1]})")
        sources = [o for o in set(bpy.data.objects) - before if o.type in {"MESH", "POINTCLOUD"}]
        if not sources:
            return failed("the file holds no mesh or points")
        outcome = self.run.skeletonize_objects(bpy.context, sources, self.options)
        if outcome.failed or not outcome.created:
            return failed("; ".join(outcome.failed.values()) or "nothing was skeletonized")
        warned, counts = list(outcome.warned.values()), [0, 0, 0]
        for i, (source_name, made) in enumerate(outcome.created.items()):
            skel = self.objects.skeleton_from_object(made[0])
            counts = [a + b for a, b in zip(counts, (skel.num_vertices, len(skel.edges), len(skel.faces)), strict=True)]
            target = {k: _numbered(v, SUFFIXES[k], i) for k, v in job.outputs.items()}  # a file's later objects: NAME_i
            try:
                self.write_atomic(target["ply"], skel.save)
                if len(made) > 1 and "envelope" in target:
                    self.write_atomic(
                        target["envelope"], lambda p, obj=made[1]: self.objects.export_mesh_object(obj, p)
                    )
                if self.rig is not None:
                    try:
                        self.rig.rig_from_skeleton(
                            bpy.context,
                            made[0],
                            bpy.data.objects[source_name],
                            made[1] if len(made) > 1 else None,
                            self.rig_options,
                        )
                    except (RuntimeError, self.errors.InputError) as e:
                        warned.append(f"no armature ({e})")
                self.write_atomic(target["skeleton"], skel.save)
            except OSError as e:  # a full or read-only disk
                return failed(str(e))
        return self.record(
            job.name,
            "done",
            seconds=round(time.perf_counter() - start, 3),
            spheres=counts[0],
            edges=counts[1],
            faces=counts[2],
            warnings=warned,
        )


if __name__ == "__main__":
    argv = sys.argv[sys.argv.index("--") + 1 :] if "--" in sys.argv else sys.argv[1:]
    code = main(argv)
    sys.stdout.flush()
    sys.exit(code)
