"""Unfilled loops and the envelope's volume: is the skeletal mesh readable, and does it keep the shape?

For each input, the default ``skeletonize`` and three numbers an artist reads off the result:

- **b1**, the skeletal mesh's unfilled loops: its first Betti number over GF(2),
  ``(E - V + C) - rank(boundary of the faces)`` (``core.skeleton.loops``), beside the shape's
  genus (0 for the characters and every part-labelled shape but the mug, whose handle makes 1);
- **pieces**, its connected pieces (1 for a shape in one piece);
- **volume**, the watertight envelope's volume over the source mesh's, where the source is
  watertight (the captured dancer and the part-labelled unions; the other characters' meshes are
  open, so theirs is not defined).

The inputs: the real characters of ``../shared/data/characters`` (alligator, beast, the dancer's
and the wolf's first poses) as meshes and as bare clouds of 20000 surface samples, and the
part-labelled unions of ``tools/evaluate_parts.py`` (table, chair, figure, animal, tree, lamp,
mug, plane) as meshes and as bare clouds of 4000. Run:
``.venv/bin/python -m tools.evaluate_loops [--only NAME ...] [--write-docs]``.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np
import trimesh

from tools import docs_page, evaluate_parts, shapenet

CHARACTERS = shapenet.DEFAULT_DATA.parent / "characters"
REAL = {"alligator": "alligator.obj", "beast": "beast.obj", "crane": "crane/mesh_0000.obj", "wolf": "wolf/wolf-1.obj"}
REAL_POINTS = 20000
GENUS = {"mug": 1}  # every other shape here has genus 0


def inputs(names: list[str] | None = None) -> list[tuple[str, trimesh.Trimesh, int]]:
    """``(name, mesh, bare cloud size)`` for the real characters found and the part-labelled
    shapes, those in ``names`` only when given."""
    out = []
    for name, path in REAL.items():
        if (names is None or name in names) and (CHARACTERS / path).exists():
            out.append((name, trimesh.load_mesh(CHARACTERS / path, process=False), REAL_POINTS))
    for name in evaluate_parts.SHAPES:
        if names is None or name in names:
            out.append((name, evaluate_parts.labelled_union(name)[0], evaluate_parts.CLOUD_POINTS))
    return out


def measure(mesh: trimesh.Trimesh, data, with_envelope: bool = True) -> dict:
    """The loops, pieces and envelope volume ratio of ``skeletonize(data)`` (``data``: the mesh or
    its bare cloud); the ratio is NaN where ``mesh`` is not watertight."""
    from point2skeleton_addon.core.engine import skeletonize
    from point2skeleton_addon.core.envelope import envelope
    from point2skeleton_addon.core.skeleton.loops import unfilled_loops

    t = time.perf_counter()
    skel = skeletonize(data)
    took = time.perf_counter() - t
    loops = unfilled_loops(skel.centers, skel.edges, skel.faces)
    ratio = float("nan")
    watertight = trimesh.Trimesh(mesh.vertices, mesh.faces).is_watertight  # merged vertices
    if with_envelope and watertight:
        source = trimesh.Trimesh(mesh.vertices, mesh.faces)
        ratio = float(envelope(skel).volume / abs(source.volume))
    return {"spheres": len(skel.centers), "b1": loops.b1, "pieces": loops.pieces, "volume": ratio, "seconds": took}


def evaluate(names: list[str] | None = None, with_envelope: bool = True) -> list[dict]:
    """One row per shape and input (mesh, bare cloud)."""
    rows = []
    for name, mesh, count in inputs(names):
        pts = np.asarray(trimesh.sample.sample_surface(mesh, count, seed=0)[0])
        group = "character" if name in REAL else "parts"
        for kind, data in (("mesh", mesh), (f"cloud {count}", pts)):
            row = {"shape": name, "group": group, "input": kind, "genus": GENUS.get(name, 0)}
            row.update(measure(mesh, data, with_envelope))
            rows.append(row)
            print(f"  {name} {kind}: b1 {row['b1']}, volume {row['volume']:.3f}", flush=True, file=sys.stderr)
    return rows


def _table_text(rows: list[dict]) -> str:
    lines = [
        "| shape | input | spheres | unfilled loops b1 (genus) | pieces | envelope volume / source | s |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        vol = f"{r['volume']:.3f}" if np.isfinite(r["volume"]) else "(open source)"
        lines.append(
            f"| {r['shape']} | {r['input']} | {r['spheres']} | {r['b1']} ({r['genus']}) | {r['pieces']} | "
            f"{vol} | {r['seconds']:.2f} |"
        )
    for group, label in (("character", "characters"), ("parts", "part-labelled")):
        for kind in ("mesh", "cloud"):
            sel = [r for r in rows if r["group"] == group and r["input"].startswith(kind)]
            if not sel:
                continue
            extra = np.array([r["b1"] - r["genus"] for r in sel])
            vols = np.array([r["volume"] for r in sel if np.isfinite(r["volume"])])
            vol = f"{vols.mean():.3f} (least {vols.min():.3f})" if len(vols) else ""
            lines.append(
                f"| **{label}** | {kind} | | mean {np.mean([r['b1'] for r in sel]):.2f}, "
                f"beyond the genus: mean {extra.mean():.2f}, most {extra.max()} | "
                f"{sum(r['pieces'] == 1 for r in sel)}/{len(sel)} in one | {vol} | |"
            )
    return "\n".join(lines)


def main() -> None:
    p = argparse.ArgumentParser(description="Unfilled loops, pieces and envelope volume of the default skeletons.")
    p.add_argument("--only", nargs="+", choices=[*REAL, *evaluate_parts.SHAPES], help="these shapes only")
    p.add_argument("--no-envelope", action="store_true", help="skip the envelope volume")
    docs_page.add_options(p, "quality.md")
    args = p.parse_args()
    with docs_page.capture() as out:
        print(_table_text(evaluate(args.only, not args.no_envelope)))
    docs_page.publish(
        args,
        "evaluate_loops",
        docs_page.slug("loops", args.only and "+".join(args.only)),
        out.getvalue(),
        "2 CPU cores",
    )


if __name__ == "__main__":
    main()
