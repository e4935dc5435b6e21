"""Evaluate the bundled model on the held-out validation split (1/6 of each category).

Per category, laid out like the paper's Table 1: CD-Recon and HD-Recon between 2000 points
sampled on the watertight envelope and the 2000 input points (normalized frame, longest side
[-1, 1]); plus the checks of issue 2/3: centers inside the bounding box, centers inside the
surface (generalized winding number of the oriented input points), positive radii, valid indices, determinism, and the
envelope's watertight pass rate.

The engine is given the data's normals, as a mesh's face normals would be, so the medial
refinement runs; ``--no-refine`` measures the network's spheres alone.

    python tools/evaluate.py                    # every validation shape (~984)
    python tools/evaluate.py --per-category 10  # a quick look
    python tools/evaluate.py --no-refine        # without the medial refinement
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict
from pathlib import Path

import numpy as np
import shapenet
import trimesh
from tqdm import tqdm

from point2skeleton_addon.core import SkeletonizeOptions, envelope, skeletonize
from point2skeleton_addon.core.geometry import chamfer_hausdorff, winding_number

PAPER = {  # Table 1, "Ours"
    "airplane": (0.0363, 0.1266),
    "chair": (0.0441, 0.1618),
    "table": (0.0424, 0.1745),
    "lamp": (0.0335, 0.1382),
    "guitar": (0.0179, 0.0625),
    "earphone": (0.0399, 0.1125),
    "mug": (0.0417, 0.1419),
    "rifle": (0.0213, 0.0767),
    "average": (0.0372, 0.1424),
}


def inside_fraction(centers: np.ndarray, points: np.ndarray, normals: np.ndarray) -> float:
    """Fraction of centers inside the oriented point cloud: generalized winding number > 0.5.

    On the validation shapes this test calls 97.5 % of points 0.01 inside the surface (along the
    data's normals) inside and 99.9 % of points 0.01 outside it outside; a vote of the 8 nearest
    normals gets only 95 % of the inside ones right on thin parts.
    """
    return float((winding_number(centers, points, normals) > 0.5).mean())


def evaluate_shape(
    points: np.ndarray, normals: np.ndarray, seed: int, samples: int, model_file=None, refine: bool = True
) -> dict:
    """Metrics of one validation shape; the engine sees the data's normals when ``refine``."""
    given = normals if refine else None
    options = SkeletonizeOptions(seed=seed)
    skel = skeletonize(points, given, options, model_file=model_file)
    again = skeletonize(points, given, options, model_file=model_file)
    env = envelope(skel, watertight=True)
    lo, hi = points.min(0), points.max(0)
    surf = np.asarray(trimesh.sample.sample_surface(env, samples, seed=seed)[0])
    cd, hd = chamfer_hausdorff(surf, points)
    n = skel.num_vertices
    return {
        "cd": cd,
        "hd": hd,
        "in_bbox": float(((skel.centers >= lo - 1e-6) & (skel.centers <= hi + 1e-6)).all(1).mean()),
        "inside": inside_fraction(skel.centers, points, normals),
        "radii_positive": bool((skel.radii > 0).all()),
        "indices_valid": bool(all(a.size == 0 or (a.min() >= 0 and a.max() < n) for a in (skel.edges, skel.faces))),
        "deterministic": bool(
            np.array_equal(skel.centers, again.centers)
            and np.array_equal(skel.faces, again.faces)
            and np.array_equal(skel.edges, again.edges)
            and np.array_equal(skel.radii, again.radii)
        ),
        "watertight": bool(env.is_watertight and env.is_winding_consistent and env.volume > 0),
        "edges": len(skel.edges),
        "faces": len(skel.faces),
    }


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", type=Path, default=shapenet.DEFAULT_DATA)
    p.add_argument("--per-category", type=int, help="evaluate the first S validation shapes of each category")
    p.add_argument("--samples", type=int, default=2000, help="points sampled on the envelope")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", type=Path, help="also write the per-category results here")
    p.add_argument("--model-file", type=Path, help="model file (default: the bundled model)")
    p.add_argument(
        "--no-refine",
        action="store_true",
        help="do not give the engine the data's normals: the network's spheres, unrefined",
    )
    args = p.parse_args(argv)

    data = shapenet.load(args.data, "val")
    idx = np.arange(len(data.points))
    if args.per_category:
        idx = np.concatenate(
            [np.flatnonzero(data.categories == c)[: args.per_category] for c in sorted(set(data.categories))]
        )
    rows: dict[str, list[dict]] = defaultdict(list)
    for i in tqdm(idx, desc="evaluate", unit="shape"):
        rows[str(data.categories[i])].append(
            evaluate_shape(
                data.points[i], data.normals[i], args.seed, args.samples, args.model_file, not args.no_refine
            )
        )

    table = {}
    for cat in sorted(rows):
        r = rows[cat]
        table[cat] = {k: float(np.mean([x[k] for x in r])) for k in r[0]} | {"shapes": len(r)}
    everything = [x for r in rows.values() for x in r]
    table["average"] = {k: float(np.mean([table[c][k] for c in rows])) for k in ("cd", "hd")}
    table["all shapes"] = {k: float(np.mean([x[k] for x in everything])) for k in everything[0]}
    table["all shapes"]["shapes"] = len(everything)
    table["all shapes"]["min_inside"] = float(min(x["inside"] for x in everything))

    print("| category | shapes | CD-Recon | paper | HD-Recon | paper | centers inside | watertight |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for cat in [*sorted(rows), "average"]:
        t = table[cat]
        pc, ph = PAPER[cat]
        shapes = t.get("shapes", len(everything))
        inside = t.get("inside", table["all shapes"]["inside"])
        wt = t.get("watertight", table["all shapes"]["watertight"])
        print(f"| {cat} | {shapes} | {t['cd']:.4f} | {pc:.4f} | {t['hd']:.4f} | {ph:.4f} | {inside:.1%} | {wt:.1%} |")
    a = table["all shapes"]
    print(
        f"\nall {a['shapes']} shapes: centers in bbox {a['in_bbox']:.2%}, inside surface {a['inside']:.2%} "
        f"(worst shape {a['min_inside']:.0%}), radii positive {a['radii_positive']:.0%}, indices valid "
        f"{a['indices_valid']:.0%}, deterministic {a['deterministic']:.0%}, envelope watertight "
        f"{a['watertight']:.1%}; mean {a['edges']:.1f} curve edges and {a['faces']:.1f} faces"
    )
    if args.json:
        args.json.write_text(json.dumps(table, indent=1))


if __name__ == "__main__":
    main()
