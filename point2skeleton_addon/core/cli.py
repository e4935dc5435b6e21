"""Command line: ``python -m point2skeleton_addon {skeletonize,envelope,sequence,segment} ...``.

User errors print one line ``error: ...`` to stderr and exit with status 2; a batch exits
with status 1 when any file failed.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

import numpy as np

from .batch.options import add_batch_arguments
from .completion.fill import MESH_FORMATS, POINT_FORMATS, fill_missing, write_fill
from .engine import skeletonize
from .envelope.build import envelope
from .errors import USER_ERRORS, InputError
from .options import SkeletonizeOptions, add_arguments, from_arguments, surface_points_hint
from .parts.options import SegmentOptions
from .rig.options import RigOptions
from .sequence.options import SequenceOptions
from .skeleton.skeletal_mesh import SKELETON_FORMATS, SkeletalMesh
from .surface.io import ENVELOPE_FORMATS, INPUT_FORMATS, read_geometry, write_envelope


def _target(text: str) -> Path | str:
    """An output: a path, or an fsspec URL kept as text (a ``Path`` would fold its ``//``)."""
    return text if "://" in text else Path(text)


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m point2skeleton_addon", description="Point2Skeleton skeletal meshes.")
    sub = p.add_subparsers(dest="command", required=True)

    s = sub.add_parser("skeletonize", help="point cloud or mesh -> skeletal mesh")
    s.add_argument("input", type=Path, help=f"a file ({', '.join(INPUT_FORMATS)}) or a folder of them (batch)")
    s.add_argument(
        "--output",
        "-o",
        type=_target,
        required=True,
        help=f"skeletal mesh file ({', '.join(SKELETON_FORMATS)}); a folder for a batch, or an fsspec URL "
        "(s3://bucket/skeletons) with the [cluster] extra",
    )
    s.add_argument(
        "--format", choices=[f[1:] for f in SKELETON_FORMATS], default="npz", help="batch output format (default npz)"
    )
    s.add_argument(
        "--envelope",
        type=_target,
        help=f"also write the envelope ({', '.join(ENVELOPE_FORMATS)}); a folder or fsspec URL for a batch (NAME.ply)",
    )
    s.add_argument(
        "--fill-missing",
        type=Path,
        help="also write the completed surface where the input has none (Fill Missing): its points and normals "
        f"for a table ({', '.join(POINT_FORMATS)}), the mesh patch for a mesh ({', '.join(MESH_FORMATS)}); one input",
    )
    s.add_argument("--device", default="cpu", help="torch device for the networks (default cpu)")
    s.add_argument("--model-file", type=Path, help="model file (default: the bundled one)")
    s.add_argument("--manifest", type=Path, help="a batch's manifest folder (default: the output folder)")
    add_arguments(s)
    add_batch_arguments(s)

    e = sub.add_parser("envelope", help="skeletal mesh -> interpolated sphere/cone/slab surface")
    e.add_argument("skeleton", type=Path, help=f"skeletal mesh ({', '.join(SKELETON_FORMATS)})")
    e.add_argument("--output", "-o", type=Path, required=True, help=f"mesh file ({', '.join(ENVELOPE_FORMATS)})")
    add_arguments(e, "envelope")

    q = sub.add_parser("sequence", help="poses of one mesh -> one skeletal mesh across them (and a rig)")
    q.add_argument("poses", type=Path, nargs="+", help=f"the poses' files ({', '.join(INPUT_FORMATS)}), in order")
    q.add_argument("--output", "-o", type=Path, required=True, help="the sequence's .npz (centers, radii)")
    add_arguments(q, "skeleton")
    SequenceOptions.add_arguments(q)
    RigOptions.add_arguments(q)

    g = sub.add_parser("segment", help="point cloud or mesh -> parts (labels per face and vertex, or per point)")
    g.add_argument("input", type=Path, help=f"a file ({', '.join(INPUT_FORMATS)}) or a folder of them (batch)")
    g.add_argument(
        "--output",
        "-o",
        type=_target,
        required=True,
        help="the labels' .npz; a folder for a batch (NAME.npz), or an fsspec URL with the [cluster] extra",
    )
    g.add_argument(
        "--skeleton",
        type=Path,
        help=f"the input's skeletal mesh ({', '.join(SKELETON_FORMATS)}); for a folder input, a folder of them by "
        "name, as skeletonize writes a batch (input a/b.obj: a/b.npz, .obj or .ply; an input without one "
        "fails); default: skeletonize",
    )
    g.add_argument(
        "--colored", type=_target, help="also write the input coloured by part (.ply); a folder for a batch (NAME.ply)"
    )
    g.add_argument("--model-file", type=Path, help="model file (default: the bundled one)")
    g.add_argument("--manifest", type=Path, help="a batch's manifest folder (default: the output folder)")
    add_arguments(g, "skeleton")
    SegmentOptions.add_arguments(g)
    add_batch_arguments(g)
    return p


def _check_suffix(path: Path, allowed: tuple[str, ...], what: str) -> None:
    if path.suffix.lower() not in allowed:
        raise InputError(f"{what} '{path}' must end in one of {', '.join(allowed)}")


def _skeletonize_file(
    src: Path,
    out: Path,
    env: Path | None,
    options: SkeletonizeOptions,
    args: argparse.Namespace,
    fill: Path | None = None,
) -> SkeletalMesh:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        data, normals = read_geometry(src)
        skel = skeletonize(data, normals, options, device=args.device, model_file=args.model_file)
    for w in caught:
        print(f"warning: {src.name}: {w.message}", file=sys.stderr)
    hint = surface_points_hint(len(data), options.surface_points) if isinstance(data, np.ndarray) else None
    if hint is not None and options.refine:  # a point cloud (a mesh is sampled as finely as asked)
        print(f"note: {src.name}: {hint}", file=sys.stderr)
    if env is not None:
        write_envelope(envelope(skel, **options.envelope_arguments()), env)
    if fill is not None:
        found = fill_missing(data, skel, options)
        write_fill(found, fill)
        print(f"{src.name}: filled {len(found.points)} points, {len(found.faces)} faces -> {fill}", file=sys.stderr)
    skel.save(out)
    return skel


def _run_skeletonize(args: argparse.Namespace) -> int:
    options = from_arguments(args, envelope=args.envelope is not None, fill_missing=args.fill_missing is not None)
    if args.fill_missing is not None and args.input.is_dir():
        raise InputError("--fill-missing is for one input file, not a folder")
    if not args.input.is_dir():
        if isinstance(args.output, str) or isinstance(args.envelope, str):
            raise InputError("an fsspec URL output is for a folder input (a batch); give a file path here")
        _check_suffix(args.output, SKELETON_FORMATS, "output")
        if args.envelope is not None:
            _check_suffix(args.envelope, ENVELOPE_FORMATS, "envelope")
        if args.fill_missing is not None:
            _check_suffix(args.fill_missing, POINT_FORMATS + MESH_FORMATS, "fill")
        skel = _skeletonize_file(args.input, args.output, args.envelope, options, args, args.fill_missing)
        print(
            f"{args.input.name}: {skel.num_vertices} spheres, {len(skel.edges)} edges, "
            f"{len(skel.faces)} faces -> {args.output}"
        )
        return 0

    return _run_batch(args, options)


def _run_batch(args: argparse.Namespace, options: SkeletonizeOptions) -> int:
    """A folder (and its subfolders) in: one output per input, resumable, sharded, on worker
    processes or Ray (``core.batch``). Exit status 1 when any input failed."""
    from .batch import plan, run, summary
    from .batch.files import SkeletonizeSettings, skeletonize_job
    from .batch.options import from_batch_arguments
    from .batch.outputs import is_url

    batch = from_batch_arguments(args)
    output = str(args.output)
    if Path(output).suffix.lower() in SKELETON_FORMATS:
        raise InputError(f"for a folder input, --output must be a folder, not '{output}'")
    outputs = {"skeleton": (output, f".{args.format}")}
    if args.envelope is not None:
        outputs = {"envelope": (str(args.envelope), ".ply"), **outputs}  # the skeleton last: it marks a job done
    manifest_dir = args.manifest if args.manifest is not None else Path("." if is_url(output) else output)
    todo = plan(args.input, INPUT_FORMATS, outputs, batch, manifest_dir)
    settings = SkeletonizeSettings(options, device=args.device, model_file=args.model_file)
    counts = run(todo, skeletonize_job, settings, batch)
    print(summary(counts, todo, output))
    failed = counts["failed"] + counts["failed before"]
    return 1 if failed else 0


def _run_envelope(args: argparse.Namespace) -> int:
    _check_suffix(args.output, ENVELOPE_FORMATS, "output")
    mesh = envelope(SkeletalMesh.load(args.skeleton), **from_arguments(args).envelope_arguments())
    write_envelope(mesh, args.output)
    print(
        f"{args.skeleton.name}: envelope with {len(mesh.vertices)} vertices, {len(mesh.faces)} faces, "
        f"watertight={mesh.is_watertight} -> {args.output}"
    )
    return 0


def _run_sequence(args: argparse.Namespace) -> int:
    """The ``sequence`` subcommand: every pose read, one skeleton across them written as .npz."""
    from .sequence import skeletonize_sequence

    _check_suffix(args.output, (".npz",), "output")
    poses = [read_geometry(path)[0] for path in args.poses]
    seq = skeletonize_sequence(
        poses, SequenceOptions.from_arguments(args), from_arguments(args), RigOptions.from_arguments(args)
    )
    seq.save(args.output)
    rig = "" if seq.rig is None else f", rig of {len(seq.rig.names)} bones (mean error {seq.rig.errors.mean():.2%})"
    print(
        f"{len(poses)} poses: {seq.centers.shape[1]} spheres, {len(seq.edges)} edges, {len(seq.faces)} faces, "
        f"reference pose {seq.reference}, by {seq.correspondence}{rig} -> {args.output}"
    )
    return 0


def _run_segment(args: argparse.Namespace) -> int:
    """The ``segment`` subcommand: the input's parts written as .npz (and a coloured .ply); a
    folder is a batch like ``skeletonize``'s (one .npz per input, resumable, with a manifest)."""
    from .parts import segment, write_colored

    if args.input.is_dir():
        return _run_segment_batch(args)
    if isinstance(args.output, str) or isinstance(args.colored, str):
        raise InputError("an fsspec URL output is for a folder input (a batch); give a file path here")
    _check_suffix(args.output, (".npz",), "output")
    if args.colored is not None:
        _check_suffix(args.colored, (".ply",), "colored")
    if args.skeleton is not None and args.skeleton.is_dir():
        raise InputError(
            f"for a file input, --skeleton must be its skeletal mesh file, not the folder '{args.skeleton}'"
        )
    data, normals = read_geometry(args.input)
    skel = SkeletalMesh.load(args.skeleton) if args.skeleton is not None else None
    parts = segment(
        data,
        skel,
        SegmentOptions.from_arguments(args),
        from_arguments(args),
        normals=normals,
        model_file=args.model_file,
    )
    parts.save(args.output)
    if args.colored is not None:
        write_colored(data, parts, args.colored)
    kinds = ", ".join(f"{parts.kinds.count(k)} {k}" for k in ("curve", "sheet", "blob") if k in parts.kinds)
    print(f"{args.input.name}: {parts.count} parts ({kinds}) -> {args.output}")
    return 0


def _run_segment_batch(args: argparse.Namespace) -> int:
    """A folder of inputs segmented by ``core.batch``: ``OUT/NAME.npz`` per input (and
    ``COLORED/NAME.ply``). Exit status 1 when any input failed."""
    from .batch import plan, run, summary
    from .batch.files import SegmentSettings, segment_job
    from .batch.options import from_batch_arguments
    from .batch.outputs import is_url

    if args.skeleton is not None and not args.skeleton.is_dir():
        raise InputError(f"for a folder input, --skeleton must be a folder of skeletons by name, not '{args.skeleton}'")
    batch = from_batch_arguments(args)
    output = str(args.output)
    if Path(output).suffix.lower() == ".npz":
        raise InputError(f"for a folder input, --output must be a folder, not '{output}'")
    outputs = {"parts": (output, ".npz")}
    if args.colored is not None:
        if Path(str(args.colored)).suffix.lower() == ".ply":
            raise InputError(f"for a folder input, --colored must be a folder, not '{args.colored}'")
        outputs = {"colored": (str(args.colored), ".ply"), **outputs}  # the labels last: they mark a job done
    manifest_dir = args.manifest if args.manifest is not None else Path("." if is_url(output) else output)
    todo = plan(args.input, INPUT_FORMATS, outputs, batch, manifest_dir)
    settings = SegmentSettings(
        from_arguments(args), SegmentOptions.from_arguments(args), model_file=args.model_file, skeletons=args.skeleton
    )
    counts = run(todo, segment_job, settings, batch, desc="segment")
    print(summary(counts, todo, output))
    return 1 if counts["failed"] + counts["failed before"] else 0


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        if args.command == "sequence":
            return _run_sequence(args)
        if args.command == "segment":
            return _run_segment(args)
        return _run_skeletonize(args) if args.command == "skeletonize" else _run_envelope(args)
    except USER_ERRORS as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
