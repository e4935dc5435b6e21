"""Seconds for one skeleton across a 10-pose sequence (``core.sequence.skeletonize_sequence``),
the model loaded and warm; the rig's fit timed apart.

Usage:
    .venv/bin/python -m tools.bench_sequence [--character wolf|crane] [--poses 10] [--rig] [--write-docs]

The poses are the character's own, with poses linearly interpolated between consecutive ones
until there are ``--poses`` of them (the wolf: 5075 vertices, 10k faces; the crane: 10002
vertices, 20k faces). The best of ``--repeat`` runs is reported, with each stage's share.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import trimesh

from point2skeleton_addon.core.engine import skeletonize
from point2skeleton_addon.core.sequence import SequenceOptions, skeletonize_sequence
from point2skeleton_addon.core.sequence.rig import fit_rig
from tools import docs_page
from tools.evaluate_sequence import load


def sequence(character: str, poses: int) -> list[trimesh.Trimesh]:
    """``poses`` meshes: the character's poses, interpolated in between (same vertices in all)."""
    meshes = load(character)
    v = np.stack([m.vertices for m in meshes])
    at = np.linspace(0, len(v) - 1, poses)
    lo = np.minimum(at.astype(int), len(v) - 2)
    t = (at - lo)[:, None, None]
    return [trimesh.Trimesh(x, meshes[0].faces, process=False) for x in (1 - t) * v[lo] + t * v[lo + 1]]


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--character", choices=["wolf", "crane"], default="wolf")
    p.add_argument("--poses", type=int, default=10)
    p.add_argument("--repeat", type=int, default=2)
    p.add_argument("--rig", action="store_true", help="also time the rig's fit (8 iterations)")
    docs_page.add_options(p, "performance.md")
    args = p.parse_args(argv)
    meshes = sequence(args.character, args.poses)
    skeletonize(meshes[0])  # the model loaded and warm
    best = np.inf
    seq = None
    for _ in range(args.repeat):
        start = time.perf_counter()
        seq = skeletonize_sequence(meshes, SequenceOptions(correspondence="vertices"))
        best = min(best, time.perf_counter() - start)
    assert seq is not None
    ref = time.perf_counter()
    skeletonize(meshes[seq.reference])
    reference = time.perf_counter() - ref
    rig = None
    if args.rig:
        start = time.perf_counter()
        fitted = fit_rig(np.stack([m.vertices for m in meshes]), seq.reference, meshes[0].faces, iterations=8)
        rig = (time.perf_counter() - start, 100 * fitted.errors.max())
    with docs_page.capture() as out:
        print("| sequence | poses | vertices | spheres | seconds (best) | of which the reference skeleton | rig |")
        print("| --- | --- | --- | --- | --- | --- | --- |")
        rig_cell = "not timed" if rig is None else f"{rig[0]:.1f} s, max error {rig[1]:.2f} % of the diagonal"
        print(
            f"| {args.character} | {len(meshes)} | {len(meshes[0].vertices)} | {seq.centers.shape[1]} | {best:.2f} "
            f"| {reference:.2f} | {rig_cell} |"
        )
    name = docs_page.slug("sequence", args.character, args.poses != 10 and f"poses-{args.poses}")
    docs_page.publish(args, "bench_sequence", name, out.getvalue(), "2 CPU cores, numpy")


if __name__ == "__main__":
    main()
