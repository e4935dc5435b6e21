"""Evaluate the bundled model on the held-out validation split (1/6 of each category).

Per category, laid out like the paper's Table 1, two reconstruction metrics side by side
(normalized frame, longest side [-1, 1]):

- envelope: CD-Recon (mean of the two mean nearest distances) and HD-Recon between 2000 points
  sampled on the watertight envelope and the 2000 input points;
- authors: the Point2Skeleton authors' protocol (``metrics.authors_recon``): point-to-sphere
  and sphere-to-point on 10000 dense sample spheres of the skeletal mesh plus its vertices
  (isolated spheres count), CD the sum of the two means, HD the larger maximum.

Then the defects a user sees (``metrics``): connected pieces, isolated spheres, free ends
(spheres with one link: hairs along a spine add them), share of
spheres poking out of the surface by more than 2 % of the diagonal, median r / dist(center,
surface) (1.0: maximal inscribed ball), centers inside the surface (``centers_inside``: the
generalized winding number of the oriented input points, or behind each of the 8 nearest points in
a part thinner than the spacing; the winding number alone is printed too, and the share inside of
the centers not beside a sheet modelled with zero thickness, ``decidable``, and the share outside by
more than a quarter spacing, ``front_offset``), curve-edge share,
shapes with crossing triangles, holes in the sheets (``metrics.sheet_holes``), loops of links no
triangle fills (``metrics.open_loops``) and their share of all the links' loops
(``metrics.unfilled_share``), triangles folded onto a neighbour (``metrics.folded_pairs``); and the sanity
checks: centers inside the bounding box, positive radii, valid indices, determinism, and
the envelope's watertight pass rate. The surface is the data's points and normals.

The engine is given the data's normals, as a mesh's face normals would be, so the medial
refinement runs; ``--bare`` withholds them (``skeletonize(points)``, the normals only score);
``--no-refine`` turns the medial refinement off.

    python -m tools.evaluate                    # every validation shape (~984)
    python -m tools.evaluate --per-category 10  # a quick look
    python -m tools.evaluate --bare             # a bare point cloud, as a scan gives it
    python -m tools.evaluate --no-refine        # without the medial refinement
    python -m tools.evaluate --baseline trivial # the trivial skeleton of tools/baselines.py
    python -m tools.evaluate --bare --noise 0.005  # a scan's scatter (the clean points score)
    python -m tools.evaluate --per-category 10 --write-docs  # also write the tables into docs/quality.md
"""

from __future__ import annotations

import argparse
import json
import time
from collections import defaultdict
from pathlib import Path

import numpy as np
import trimesh
from tqdm import tqdm

from point2skeleton_addon.core import SkeletonizeOptions, envelope, skeletonize
from point2skeleton_addon.core.geometry.measure import chamfer_hausdorff, winding_number
from point2skeleton_addon.core.surface.cloud import OrientedCloud
from tools import baselines, docs_page, metrics, shapenet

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


THIN_NEAREST = 8  # a center behind every one of its 8 nearest samples is inside, whatever the winding number


def winding_inside(centers: np.ndarray, points: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """``(N,)`` True where the generalized winding number of the oriented points exceeds 0.5: the
    test of a closed surface, blind in parts thinner than the point spacing (there the dipole sum
    of a sparse sample stays well below 1: ``tools/validate_inside_test.py``)."""
    return winding_number(centers, points, normals) > 0.5


def behind_nearest(
    centers: np.ndarray, points: np.ndarray, normals: np.ndarray, k: int = THIN_NEAREST, votes: int | None = None
) -> np.ndarray:
    """``(N,)`` True for centers behind (against the normal) every one of their ``k`` nearest
    points (at least ``votes`` of them, if given): between the two sampled faces of a thin part,
    and deep in a thick one."""
    from scipy.spatial import cKDTree

    _, near = cKDTree(points).query(centers, k=min(k, len(points)))
    near = np.asarray(near).reshape(len(centers), -1)
    behind = ((np.asarray(centers)[:, None] - points[near]) * normals[near]).sum(-1) < 0
    return behind.sum(1) >= (near.shape[1] if votes is None else min(votes, near.shape[1]))


def centers_inside(centers: np.ndarray, points: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """``(N,)`` True for centers inside the surface sampled by the oriented points: winding
    number > 0.5 (``winding_inside``) or behind each of the 8 nearest points (``behind_nearest``).

    Checked on shapes whose inside is exact (``tools/validate_inside_test.py``: plates and
    ellipsoids 0.1 to 3 spacings thick, rods, a sphere, a torus, sheets 0.15-0.5 spacings thick
    joined to thicker parts; 2000 samples): it calls 99.7 % of their medial points inside (96 %
    on the worst shape, a T of two sheets, whose points near the joint lie in front of the other
    sheet's samples) and 99.6 % of points a quarter to one spacing outside a thin part outside
    (98 % worst); the winding number alone calls 70 % of the medial points inside (14 % in a
    plate a tenth of a spacing thick), the old vote of 4 of the 6 nearest normals 88 % of the
    outside points outside (66 % worst).
    """
    return winding_inside(centers, points, normals) | behind_nearest(centers, points, normals)


ZERO_OFFSET = 0.02  # spacings: a neighbour facing the other way this close along the normal is the same place
ZERO_SHARE = 0.25  # a center with more of its nearest points on zero-thickness sheets has no inside to be in


def zero_thickness(points: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """``(P,)`` True for points of a sheet modelled with zero thickness: one of their 8 nearest,
    within their 8th-nearest distance, faces the other way (normals' cosine below -0.5) at
    the same place along the normal (within ``ZERO_OFFSET`` of that distance). ShapeNet's
    one-polygon table tops, lamp shades and fins are scanned from both sides, so their samples
    carry either side's normal at random: there is no inside there to put a center in."""
    from scipy.spatial import cKDTree

    n = normals / np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
    d, j = cKDTree(points).query(points, k=9)
    spacing = d[:, -1:]
    facing = (n[j[:, 1:]] * n[:, None]).sum(-1) < -0.5
    level = np.abs(((points[j[:, 1:]] - points[:, None]) * n[:, None]).sum(-1)) < ZERO_OFFSET * spacing
    return (facing & level & (d[:, 1:] <= spacing)).any(1)


def decidable(centers: np.ndarray, points: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """``(N,)`` True for centers that the data can call inside or outside: at most
    ``ZERO_SHARE`` of their ``THIN_NEAREST`` nearest points lie on zero-thickness sheets
    (``zero_thickness``)."""
    from scipy.spatial import cKDTree

    _, j = cKDTree(points).query(centers, k=THIN_NEAREST)
    return zero_thickness(points, normals)[np.asarray(j).reshape(len(centers), -1)].mean(1) <= ZERO_SHARE


FAR_OUTSIDE = 0.25  # spacings: an outside center further than this in front of its nearest sample is clearly out


def front_offset(centers: np.ndarray, points: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """``(N,)`` how far each center lies in front of (along the normal of) the tangent plane of
    its nearest point, in median point spacings (the distance to the 8th nearest); negative
    behind it. For a center outside the surface, about its distance out. An outside center less
    than ``FAR_OUTSIDE`` in front lies within the sampling's resolution of the surface:
    ``tools/validate_inside_test.py`` checks that points a quarter to one spacing out of a thin
    part are called outside."""
    from scipy.spatial import cKDTree

    tree = cKDTree(points)
    spacing = float(np.median(tree.query(points, k=min(9, len(points)))[0][:, -1]))
    _, j = tree.query(centers)
    n = normals[j] / np.maximum(np.linalg.norm(normals[j], axis=1, keepdims=True), 1e-12)
    return ((np.asarray(centers) - points[j]) * n).sum(-1) / max(spacing, 1e-12)


THICKNESS_BINS = (0.25, 0.5, 1.0)  # spacings: the edges of the part-thickness classes of the inside share
THICKNESS_LABELS = ("< 0.25", "0.25-0.5", "0.5-1", ">= 1 or no wall in reach")
THICKNESS_FEET = 4  # nearest samples whose opposite wall gives a center's part thickness


def part_thickness(centers: np.ndarray, points: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """``(N,)`` the thickness, in median point spacings, of the part each center lies in, by the
    data's normals: the nearest opposite wall (``OrientedCloud.opposite_offset``, a sample facing
    the other way within 1.5 spacings of the inward ray) of any of its ``THICKNESS_FEET`` nearest
    samples; inf where none has one in reach (a part thicker than a few spacings)."""
    cloud = OrientedCloud.from_arrays(points, normals)
    wall = np.full(len(points), np.inf)
    wall[cloud.known] = cloud.opposite_offset() / cloud.spacing
    assert cloud.neighbours is not None  # from_arrays makes the points' search
    _, j = cloud.neighbours.tree.query(centers, k=min(THICKNESS_FEET, len(points)))
    return wall[np.asarray(j).reshape(len(centers), -1)].min(1)


def evaluate_shape(
    points: np.ndarray,
    normals: np.ndarray,
    seed: int,
    samples: int,
    model_file=None,
    refine: bool = True,
    bare: bool = False,
    baseline: str | None = None,
    noise: float = 0.0,
) -> dict:
    """Metrics of one validation shape. The engine sees the data's normals unless ``bare``; it
    refines when ``refine``; a ``baseline`` (``baselines.BASELINES``) replaces it. The normals
    always score (inside, poking out, r / d). ``noise``: the engine's points are scattered as a
    scan's (Gaussian, this share of the bounding box's diagonal); the clean ones score."""
    options = SkeletonizeOptions(seed=seed, refine=refine)
    given = None if bare else normals
    scanned = metrics.scatter(points, noise, float(np.linalg.norm(np.ptp(points, axis=0))), seed)

    def run():
        return (
            baselines.BASELINES[baseline](scanned)
            if baseline
            else skeletonize(scanned, given, options, model_file=model_file)
        )

    start = time.perf_counter()
    skel = run()
    seconds = time.perf_counter() - start
    again = run()
    env = envelope(skel, watertight=True)
    lo, hi = points.min(0), points.max(0)
    surf = np.asarray(trimesh.sample.sample_surface(env, samples, seed=seed)[0])
    cd, hd = chamfer_hausdorff(surf, points)
    acd, ahd = metrics.authors_recon(points, skel, seed=seed)
    n = skel.num_vertices
    count, isolated = metrics.pieces(skel)
    inside = centers_inside(skel.centers, points, normals)
    known = decidable(skel.centers, points, normals)
    thin_class = np.digitize(part_thickness(skel.centers, points, normals), THICKNESS_BINS)
    crossing = metrics.crossing_triangles(skel.centers, skel.faces)
    fit = metrics.sphere_fit(
        skel.centers,
        skel.radii,
        metrics.cloud_surface_distance(skel.centers, points, normals),
        inside,
        float(np.linalg.norm(hi - lo)),
    )
    return {
        "cd": cd,
        "hd": hd,
        "authors_cd": acd,
        "authors_hd": ahd,
        "pieces": count,
        "isolated": isolated,
        "ends": metrics.free_ends(skel),
        "poke": fit["poke"],
        "ratio": fit["ratio"],
        "inside": fit["inside"],
        "winding_inside": float(winding_inside(skel.centers, points, normals).mean()),
        "decidable": int(known.sum()),  # centers the data can score (``decidable``), and of them inside
        "decidable_inside": int((inside & known).sum()),
        # decidable centers by the thickness of their part (THICKNESS_LABELS), and of them inside
        **{f"thick{k}": int((known & (thin_class == k)).sum()) for k in range(len(THICKNESS_LABELS))},
        **{f"thick{k}_inside": int((known & inside & (thin_class == k)).sum()) for k in range(len(THICKNESS_LABELS))},
        "far_outside": float((~inside & (front_offset(skel.centers, points, normals) > FAR_OUTSIDE)).mean()),
        "curve_share": metrics.curve_share(skel),
        "crossing": bool(len(crossing)),
        "crossing_pairs": len(crossing),
        "holes": metrics.sheet_holes(skel),
        "open_loops": metrics.open_loops(skel),
        "unfilled": metrics.unfilled_share(skel),
        "folds": metrics.folded_pairs(skel.centers, skel.faces),
        "in_bbox": float(((skel.centers >= lo - 1e-6) & (skel.centers <= hi + 1e-6)).all(1).mean()),
        "radii_positive": bool((skel.radii > 0).all()),
        "indices_valid": bool(all(a.size == 0 or (a.min() >= 0 and a.max() < n) for a in (skel.edges, skel.faces))),
        "deterministic": bool(
            np.array_equal(skel.centers, again.centers)
            and np.array_equal(skel.faces, again.faces)
            and np.array_equal(skel.edges, again.edges)
            and np.array_equal(skel.radii, again.radii)
        ),
        "watertight": bool(env.is_watertight and env.is_winding_consistent and env.volume > 0),
        "spheres": n,
        "edges": len(skel.edges),
        "faces": len(skel.faces),
        "seconds": seconds,
    }


def _decidable_share(t: dict) -> float:
    """The share of the decidable centers that are inside, pooled (a ratio of the mean counts)."""
    return t["decidable_inside"] / max(t["decidable"], 1e-12)


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", type=Path, default=shapenet.DEFAULT_DATA)
    p.add_argument("--per-category", type=int, help="evaluate the first S validation shapes of each category")
    p.add_argument("--samples", type=int, default=2000, help="points sampled on the envelope")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", type=Path, help="also write the per-category results here")
    p.add_argument("--model-file", type=Path, help="model file (default: the bundled model)")
    p.add_argument("--no-refine", action="store_true", help="turn the engine's medial refinement off")
    p.add_argument(
        "--baseline",
        choices=sorted(baselines.BASELINES),
        help="score a trivial skeleton (tools/baselines.py) instead of the engine",
    )
    p.add_argument(
        "--bare",
        action="store_true",
        help="withhold the data's normals from the engine (they only score), as for a scan",
    )
    p.add_argument(
        "--noise", type=float, default=0.0, help="scatter the engine's points as a scan's (share of the diagonal)"
    )
    docs_page.add_options(p, "quality.md")
    args = p.parse_args(argv)

    data = shapenet.load(args.data, "val")
    idx = shapenet.first_per_category(data.categories, args.per_category)
    rows: dict[str, list[dict]] = defaultdict(list)
    for i in tqdm(idx, desc="evaluate", unit="shape"):
        rows[str(data.categories[i])].append(
            evaluate_shape(
                data.points[i],
                data.normals[i],
                args.seed,
                args.samples,
                args.model_file,
                not args.no_refine,
                args.bare,
                args.baseline,
                args.noise,
            )
        )

    table = {}
    for cat in sorted(rows):
        r = rows[cat]
        table[cat] = {k: float(np.mean([x[k] for x in r])) for k in r[0]} | {"shapes": len(r)}
        table[cat]["median_ratio"] = float(np.median([x["ratio"] for x in r]))
    everything = [x for r in rows.values() for x in r]
    table["average"] = {k: float(np.mean([table[c][k] for c in rows])) for k in everything[0]}
    # The median over all shapes: a mean of category medians explodes where an open shape (its spheres on
    # the surface, d = 0) is the median of a small category.
    table["average"]["median_ratio"] = float(np.median([x["ratio"] for x in everything]))
    table["all shapes"] = {k: float(np.mean([x[k] for x in everything])) for k in everything[0]}
    table["all shapes"]["shapes"] = len(everything)
    table["all shapes"]["min_inside"] = float(min(x["inside"] for x in everything))
    table["all shapes"]["median_ratio"] = float(np.median([x["ratio"] for x in everything]))
    table["all shapes"]["max_pieces"] = int(max(x["pieces"] for x in everything))
    mode = ("bare" if args.bare else "with normals") + (", no refinement" if args.no_refine else "")
    mode += f", scattered by {args.noise:.1%} of the diagonal" if args.noise else ""
    if args.baseline:
        mode = f"baseline {args.baseline} (no engine)"
    table["mode"] = mode

    with docs_page.capture() as out:
        print(f"engine {mode}; envelope metric and the authors' protocol (tools/metrics.py)\n")
        print("| category | shapes | CD-Recon envelope | CD authors | paper | HD-Recon envelope | HD authors | paper |")
        print("| --- | --- | --- | --- | --- | --- | --- | --- |")
        cats = [*sorted(rows), "average"]
        for cat in cats:
            t = table[cat]
            pc, ph = PAPER[cat]
            shapes = int(t.get("shapes", len(everything)))
            print(
                f"| {cat} | {shapes} | {t['cd']:.4f} | {t['authors_cd']:.4f} | {pc:.4f} | {t['hd']:.4f} | "
                f"{t['authors_hd']:.4f} | {ph:.4f} |"
            )
        print(
            "\n| category | pieces | isolated | free ends | poke out | r / d (median) | inside | winding only | "
            "decidable: inside | "
            "outside > 1/4 spacing | curve edges | "
            "crossing | crossing pairs | sheet holes | open loops | unfilled loops | folded pairs | watertight | "
            "s / shape |"
        )
        print("| --- |" + " --- |" * 18)
        for cat in cats:
            t = table[cat]
            print(
                f"| {cat} | {t['pieces']:.1f} | {t['isolated']:.1f} | {t['ends']:.1f} | {t['poke']:.1%} | "
                f"{t['median_ratio']:.2f} | "
                f"{t['inside']:.1%} | {t['winding_inside']:.1%} | {_decidable_share(t):.1%} | {t['far_outside']:.1%} | "
                f"{t['curve_share']:.1%} | "
                f"{t['crossing']:.0%} | "
                f"{t['crossing_pairs']:.1f} | {t['holes']:.1f} | {t['open_loops']:.1f} | {t['unfilled']:.1%} | "
                f"{t['folds']:.1f} | {t['watertight']:.1%} | {t['seconds']:.2f} |"
            )
        a = table["all shapes"]
        print(
            f"\nall {a['shapes']} shapes: centers in bbox {a['in_bbox']:.2%}, inside surface {a['inside']:.2%} "
            f"(worst shape {a['min_inside']:.0%}), radii positive {a['radii_positive']:.0%}, indices valid "
            f"{a['indices_valid']:.0%}, deterministic {a['deterministic']:.0%}, envelope watertight "
            f"{a['watertight']:.1%}; mean {a['spheres']:.1f} spheres, {a['edges']:.1f} curve edges and "
            f"{a['faces']:.1f} faces; {a['pieces']:.1f} pieces (worst {a['max_pieces']}), "
            f"{a['isolated']:.1f} isolated, "
            f"{a['ends']:.1f} free ends; "
            f"inside by the winding number alone {a['winding_inside']:.2%} (blind in parts thinner than the spacing); "
            f"{1 - a['decidable'] / a['spheres']:.1%} of the centers beside zero-thickness sheets, of the others "
            f"{_decidable_share(a):.2%} inside; outside by more than {FAR_OUTSIDE} spacings (in front of the nearest "
            f"point's tangent plane) {a['far_outside']:.2%}"
        )
        print(
            "\ndecidable centers by the thickness of their part (spacings; tools/evaluate.py part_thickness), "
            "pooled: share of the centers, inside"
        )
        print()
        print("| category | " + " | ".join(THICKNESS_LABELS) + " |")
        print("| --- |" + " --- |" * len(THICKNESS_LABELS))
        for cat in cats:
            t = table[cat]
            share = [t[f"thick{k}"] / max(t["decidable"], 1e-12) for k in range(len(THICKNESS_LABELS))]
            inside = [t[f"thick{k}_inside"] / max(t[f"thick{k}"], 1e-12) for k in range(len(THICKNESS_LABELS))]
            cells = [f"{a:.0%}: {b:.1%}" for a, b in zip(share, inside, strict=True)]
            print(f"| {cat} | " + " | ".join(cells) + " |")
    name = docs_page.slug(
        f"per-category-{args.per_category}" if args.per_category else "all",
        "bare" if args.bare else "normals",
        args.no_refine and "no-refine",
        args.noise and f"noise-{args.noise:g}",
        args.baseline and f"baseline-{args.baseline}",
    )
    docs_page.publish(args, "evaluate", name, out.getvalue(), f"{len(everything)} validation shapes")
    if args.json:
        args.json.write_text(json.dumps(table | {"per_shape": {c: rows[c] for c in sorted(rows)}}, indent=1))


if __name__ == "__main__":
    main()
