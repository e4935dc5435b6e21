"""Shape completion of partial clouds: ShapeNet validation shapes with regions removed the way
scanners lose them, skeletonized bare, scored on the watertight envelope against the full shape.

Partial inputs (each a boolean mask of the points kept, seeded):

- ``holes``: three balls around surface points, 20 % of the points in all;
- ``side``: one side cut away by a plane, 25 % of the points (a scan from one side);
- ``view``: single-view visibility, the points a virtual camera sees (hidden-point removal,
  Katz et al. 2007);
- ``band``: a band of missing rows, 12 % of the points in a slab across the shape.

Scores, in the normalized frame (bounding box centered, longest side [-1, 1]):

- **ratio**: the mean distance of the removed points to the envelope over their mean distance to
  the nearest kept point (1.0: nothing completed; 0: the envelope passes through them); with
  holes, also each hole's own (``hole_ratios``, printed per shape: which holes stay open);
- **envelope to full**: the mean distance of the envelope's samples to the full shape, as a
  fraction of its bounding-box diagonal;
- **CD-L1**: the PCN-style symmetric Chamfer distance between the envelope's samples and the full
  shape's points, the mean of the two mean nearest distances (unsquared).
"""

from __future__ import annotations

import argparse
import json
import time
from collections import defaultdict
from pathlib import Path

import numpy as np
import trimesh
from scipy.spatial import ConvexHull, cKDTree  # pyright: ignore[reportAttributeAccessIssue]

from point2skeleton_addon.core import SkeletonizeOptions, envelope, skeletonize
from point2skeleton_addon.core.skeleton.medial import RefineOptions

from . import docs_page, shapenet

KINDS = ("holes", "side", "view", "band")
HOLE_SHARE, HOLES = 0.2, 3
SIDE_SHARE = 0.25
BAND_SHARE = 0.12
HOLE_LINK = 0.03  # of the diagonal: removed points this near each other are one removed region (hole_ratios)
HOLE_POINTS = 20  # removed points: a smaller region is not scored on its own
HPR_RADIUS = 3.0  # log10 of the spherical flip's radius over the farthest point (Katz et al.: larger sees more)


def ball_holes(points: np.ndarray, rng: np.random.Generator, share: float = HOLE_SHARE, holes: int = HOLES):
    """Kept mask ``(M,)`` bool: ``holes`` balls, each around a random point and holding its
    ``share / holes`` of the points nearest it, removed."""
    tree = cKDTree(points)
    keep = np.ones(len(points), dtype=bool)
    each = max(1, round(share * len(points) / holes))
    for c in rng.choice(len(points), holes, replace=False):
        keep[np.asarray(tree.query(points[c], k=each)[1]).ravel()] = False
    return keep


def cut_side(points: np.ndarray, rng: np.random.Generator, share: float = SIDE_SHARE) -> np.ndarray:
    """Kept mask ``(M,)``: the ``share`` of the points farthest along a random direction removed."""
    d = rng.normal(size=3)
    along = points @ (d / np.linalg.norm(d))
    return along < np.quantile(along, 1 - share)


def band(points: np.ndarray, rng: np.random.Generator, share: float = BAND_SHARE) -> np.ndarray:
    """Kept mask ``(M,)``: a slab across the shape, perpendicular to a random axis, holding ``share``
    of the points about a random middle quantile, removed (a scanner's missing rows)."""
    along = points[:, int(rng.integers(3))]
    mid = rng.uniform(0.3, 0.7)
    lo, hi = np.quantile(along, [mid - share / 2, mid + share / 2])
    return (along < lo) | (along > hi)


def visible(points: np.ndarray, camera: np.ndarray, radius: float = HPR_RADIUS) -> np.ndarray:
    """Kept mask ``(M,)``: the points seen from ``camera`` ``(3,)`` by hidden-point removal (Katz,
    Tal and Basri 2007): spherical flipping about the camera, then the convex hull's vertices."""
    q = points - camera
    norm = np.linalg.norm(q, axis=1, keepdims=True)
    big = norm.max() * 10**radius
    flipped = q + 2 * (big - norm) * q / np.maximum(norm, 1e-12)
    hull = ConvexHull(np.vstack([flipped, np.zeros(3)]))
    keep = np.zeros(len(points), dtype=bool)
    keep[hull.vertices[hull.vertices < len(points)]] = True
    return keep


def single_view(points: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Kept mask ``(M,)``: the points a camera at 3 diagonals' distance, from a random direction
    above the horizon, sees."""
    d = rng.normal(size=3)
    d[1] = abs(d[1])
    diag = float(np.linalg.norm(np.ptp(points, axis=0)))
    return visible(points, points.mean(0) + 3 * diag * d / np.linalg.norm(d))


PARTIAL = {"holes": ball_holes, "side": cut_side, "view": single_view, "band": band}


def completion_scores(points: np.ndarray, keep: np.ndarray, env: trimesh.Trimesh, samples: int, seed: int) -> dict:
    """The scores of an envelope ``env`` of the kept points ``points[keep]`` against the full
    ``points`` ``(M, 3)`` (the module's docstring)."""
    diag = float(np.linalg.norm(np.ptp(points, axis=0)))
    surf = np.asarray(trimesh.sample.sample_surface(env, samples, seed=seed)[0])
    removed = points[~keep]
    to_env = np.asarray(cKDTree(surf).query(removed)[0])
    to_kept = np.asarray(cKDTree(points[keep]).query(removed)[0])
    env_full = np.asarray(cKDTree(points).query(surf)[0])
    full_env = np.asarray(cKDTree(surf).query(points)[0])
    return {
        "ratio": float(to_env.mean() / max(to_kept.mean(), 1e-12)),
        "env_full": float(env_full.mean() / diag),
        "cd": float((env_full.mean() + full_env.mean()) / 2),
        "removed": float((~keep).mean()),
    }


def hole_ratios(points: np.ndarray, keep: np.ndarray, env: trimesh.Trimesh, samples: int, seed: int) -> list[float]:
    """The ratio (``completion_scores``) of each region removed from ``points`` ``(M, 3)`` alone,
    largest first: the removed points ``points[~keep]`` linked within ``HOLE_LINK`` of the
    diagonal are one region (a ball hole; holes that overlap are one)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    removed = points[~keep]
    diag = float(np.linalg.norm(np.ptp(points, axis=0)))
    pairs = cKDTree(removed).query_pairs(HOLE_LINK * diag, output_type="ndarray")
    links = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(len(removed),) * 2)
    _, region = connected_components(links, directed=False)
    surf = np.asarray(trimesh.sample.sample_surface(env, samples, seed=seed)[0])
    size = np.bincount(region)
    big = np.flatnonzero(size >= HOLE_POINTS)
    big = big[np.argsort(-size[big], kind="stable")]
    to_env = np.bincount(region, np.asarray(cKDTree(surf).query(removed)[0]))[big]
    to_kept = np.bincount(region, np.asarray(cKDTree(points[keep]).query(removed)[0]))[big]
    return [float(x) for x in to_env / np.maximum(to_kept, 1e-12)]


def evaluate(
    points: np.ndarray, kind: str, seed: int, samples: int, refine: bool = True, complete: bool = True
) -> dict:
    """Scores of one shape ``(M, 3)`` with region ``kind`` removed, skeletonized bare (``complete``:
    with the completion of partial scans, as Fill Missing runs it), and ``floor``: the ratio that the full shape's own
    envelope gets for the same removed points (what the envelope's fit allows)."""
    rng = np.random.default_rng(seed)
    keep = PARTIAL[kind](points, rng) if kind != "full" else np.ones(len(points), dtype=bool)
    options = SkeletonizeOptions(seed=seed, refine=refine)
    start = time.perf_counter()
    skel = skeletonize(points[keep], None, options, refinement=RefineOptions(complete=complete))
    seconds = time.perf_counter() - start
    env = envelope(skel, watertight=True)
    if kind == "full":
        keep = keep.copy()
        keep[::10] = False  # scores a tenth of the points as removed: the full cloud's own distances
        full = env
    else:
        full = envelope(skeletonize(points, None, options), watertight=True)
    floor = completion_scores(points, keep, full, samples, seed)["ratio"]
    holes = hole_ratios(points, keep, env, samples, seed) if kind == "holes" else []
    return completion_scores(points, keep, env, samples, seed) | {"floor": floor, "seconds": seconds, "holes": holes}


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", type=Path, default=shapenet.DEFAULT_DATA)
    p.add_argument("--per-category", type=int, default=2, help="the first S validation shapes of each category")
    p.add_argument("--kinds", nargs="+", default=list(KINDS), choices=[*KINDS, "full"])
    p.add_argument("--samples", type=int, default=4000, help="points sampled on the envelope")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--no-refine", action="store_true", help="the network's spheres alone")
    p.add_argument(
        "--no-complete", action="store_true", help="refine without completing partial scans (the default settings)"
    )
    p.add_argument("--json", type=Path, help="also write the per-shape results here")
    docs_page.add_options(p, "quality.md")
    args = p.parse_args(argv)

    data = shapenet.load(args.data, "val")
    idx = shapenet.first_per_category(data.categories, args.per_category)
    rows: dict[str, dict[str, list[dict]]] = defaultdict(lambda: defaultdict(list))
    for kind in args.kinds:
        for i in idx:
            r = evaluate(
                data.points[i], kind, args.seed + int(i), args.samples, not args.no_refine, not args.no_complete
            )
            rows[kind][str(data.categories[i])].append(r)
            shown = {k: round(v, 4) for k, v in r.items() if k != "holes"}
            each = [round(h, 2) for h in r["holes"]]
            print(kind, data.categories[i], int(i), shown, *(["holes' own ratios", each] if each else []), flush=True)

    with docs_page.capture() as out:
        if args.no_refine:
            mode = "network alone (no refinement)"
        else:
            mode = "default settings (no completion)" if args.no_complete else "Fill Missing (the completion on)"
        print(f"bare clouds, {mode}; median over the shapes of each category\n")
        print("| input | category | shapes | ratio | full shape's ratio | envelope to full (diagonals) | CD-L1 |")
        print("| --- | --- | --- | --- | --- | --- | --- |")
        for kind in args.kinds:
            cats = rows[kind]
            every = [x for r in cats.values() for x in r]
            for cat in [*sorted(cats), "all"]:
                r = every if cat == "all" else cats[cat]
                med = {k: float(np.median([x[k] for x in r])) for k in ("ratio", "floor", "env_full", "cd")}
                name = f"**{cat}**" if cat == "all" else cat
                print(
                    f"| {kind} | {name} | {len(r)} | {med['ratio']:.2f} | {med['floor']:.2f} | {med['env_full']:.4f} | "
                    f"{med['cd']:.4f} |"
                )
    name = docs_page.slug(
        f"per-category-{args.per_category}",
        "-".join(args.kinds),
        args.no_refine and "no-refine",
        args.no_complete and "no-complete",
    )
    docs_page.publish(args, "evaluate_completion", name, out.getvalue(), f"{len(idx)} validation shapes")
    if args.json:
        args.json.write_text(json.dumps({k: dict(v) for k, v in rows.items()}, indent=1))


if __name__ == "__main__":
    main()
