"""Normal orientation accuracy on the validation split: per category, the share of points whose
estimated normal points to the same side as the data's (``metrics.orientation_agreement``),
mean and median over the shapes, and the share of shapes reaching 95 %.

The estimator is a function ``(M, 3) float points -> (M, 3) normals``, given as
``module:function`` (importable from the repository root or tools/), or one of the two
baselines here:

- ``hoppe``: PCA normals of the 16 nearest neighbours, signs propagated along the minimum
  spanning tree of the neighbour graph weighted by ``1 - |n_i . n_j|`` (Hoppe et al. 1992, what
  Open3D's ``orient_normals_consistent_tangent_plane`` does), the point of largest x facing +x;
- ``centroid``: PCA normals turned away from the centroid.

    python -m tools.evaluate_orientation --per-category 5
    python -m tools.evaluate_orientation --estimator point2skeleton_addon.core.normals:estimate
"""

from __future__ import annotations

import argparse
import importlib
import json
import time
from collections import defaultdict
from collections.abc import Callable
from pathlib import Path

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import breadth_first_order, minimum_spanning_tree, shortest_path
from scipy.spatial import cKDTree

from tools import metrics, shapenet

K = 16


def pca_normals(points: np.ndarray, k: int = K) -> tuple[np.ndarray, np.ndarray]:
    """Unoriented unit normals ``(M, 3)`` (smallest principal axis of the ``k`` nearest
    neighbours) and the neighbour indices ``(M, k)``."""
    p = np.asarray(points, np.float64)
    _, idx = cKDTree(p).query(p, min(k, len(p)))
    nb = p[idx] - p[idx].mean(1, keepdims=True)
    _, vec = np.linalg.eigh(np.einsum("mki,mkj->mij", nb, nb))
    return vec[:, :, 0], idx


def centroid_normals(points: np.ndarray) -> np.ndarray:
    """PCA normals turned away from the centroid."""
    n, _ = pca_normals(points)
    out = (points - points.mean(0)) * n
    return n * np.where(out.sum(1) < 0, -1.0, 1.0)[:, None]


def hoppe_normals(points: np.ndarray) -> np.ndarray:
    """PCA normals oriented along the minimum spanning tree of the neighbour graph."""
    n, idx = pca_normals(points)
    m = len(points)
    i = np.repeat(np.arange(m), idx.shape[1] - 1)
    j = idx[:, 1:].ravel()
    w = 1.0 - np.abs((n[i] * n[j]).sum(1)) + 1e-9
    tree = minimum_spanning_tree(coo_matrix((w, (i, j)), shape=(m, m)).tocsr())
    sym = tree + tree.T
    root = int(np.argmax(points[:, 0]))
    sign = np.zeros(m)
    sign[root] = 1.0 if n[root, 0] >= 0 else -1.0
    order, parent = breadth_first_order(sym, root, directed=False)
    # level by level from the root (a loop over tree depths): a child takes its parent's side
    depth = shortest_path(sym, indices=root, unweighted=True, directed=False)
    depth = np.where(np.isfinite(depth), depth, -1).astype(int)
    for level in range(1, depth.max() + 1):
        v = order[depth[order] == level]
        pv = parent[v]
        sign[v] = sign[pv] * np.where((n[v] * n[pv]).sum(1) < 0, -1.0, 1.0)
    sign[sign == 0] = 1.0  # points off the tree (a disconnected neighbour graph)
    return n * sign[:, None]


BASELINES: dict[str, Callable[[np.ndarray], np.ndarray]] = {"hoppe": hoppe_normals, "centroid": centroid_normals}


def load_estimator(spec: str) -> Callable[[np.ndarray], np.ndarray]:
    if spec in BASELINES:
        return BASELINES[spec]
    module, _, name = spec.partition(":")
    if not name:
        raise SystemExit(f"error: --estimator wants module:function or one of {list(BASELINES)}, got {spec!r}")
    return getattr(importlib.import_module(module), name)


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", type=Path, default=shapenet.DEFAULT_DATA)
    p.add_argument("--per-category", type=int, help="the first S validation shapes of each category")
    p.add_argument("--estimator", default="hoppe")
    p.add_argument("--json", type=Path)
    args = p.parse_args(argv)
    estimate = load_estimator(args.estimator)

    data = shapenet.load(args.data, "val")
    idx = shapenet.first_per_category(data.categories, args.per_category)
    rows: dict[str, list[float]] = defaultdict(list)
    seconds = []
    for i in idx:
        start = time.perf_counter()
        est = estimate(data.points[i])
        seconds.append(time.perf_counter() - start)
        rows[str(data.categories[i])].append(metrics.orientation_agreement(est, data.normals[i]))

    table = {
        c: {
            "shapes": len(v),
            "mean": float(np.mean(v)),
            "median": float(np.median(v)),
            "reach_95": float(np.mean(np.asarray(v) >= 0.95)),
        }
        for c, v in sorted(rows.items())
    }
    every = [x for v in rows.values() for x in v]
    table["all shapes"] = {
        "shapes": len(every),
        "mean": float(np.mean(every)),
        "median": float(np.median(every)),
        "reach_95": float(np.mean(np.asarray(every) >= 0.95)),
    }
    print(f"estimator {args.estimator}: {np.median(seconds) * 1000:.0f} ms median per shape\n")
    print("| category | shapes | oriented right (mean) | median | shapes >= 95 % |")
    print("| --- | --- | --- | --- | --- |")
    for c, t in table.items():
        print(f"| {c} | {t['shapes']} | {t['mean']:.1%} | {t['median']:.1%} | {t['reach_95']:.0%} |")
    if args.json:
        args.json.write_text(json.dumps({"estimator": args.estimator, "table": table, "per_shape": rows}, indent=1))


if __name__ == "__main__":
    main()
