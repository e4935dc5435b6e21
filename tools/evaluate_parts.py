"""Structural decomposition against part-labelled shapes: the Rand Index error of ``core.parts.segment``.

Each shape is a union of primitives (manifold3d keeps every triangle's original id through the
union), each face labelled by the primitive it came from: a table, a chair, a figure, an animal,
a tree, a lamp, a mug and a plane. They are segmented as meshes and as bare clouds of 4000
surface samples. The error is 1 - RI, area-weighted over the surface (two random surface points:
the chance the parts and the truth disagree on whether they are together), as segmentation
benchmarks report it; the labels' coherence on the surface (``coherence``: the share of
samples whose label their 8 nearest outvote, and the most patches one part has); beside it the
calibration of k-means on positions given the true part count and of one label for everything.
Run: ``.venv/bin/python -m tools.evaluate_parts [--write-docs]``.
"""

from __future__ import annotations

import argparse
import time

import manifold3d as m3
import numpy as np
import trimesh

from tools import docs_page

CLOUD_POINTS = 4000


def _cyl(r: float, a, b, segments: int = 24) -> m3.Manifold:
    """A solid cylinder of radius ``r`` from point ``a`` to point ``b``."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    d = b - a
    h = float(np.linalg.norm(d))
    tilt = np.degrees(np.arccos(np.clip(d[2] / h, -1, 1)))
    turn = np.degrees(np.arctan2(d[1], d[0]))
    return m3.Manifold.cylinder(h, r, r, segments).rotate((0, tilt, 0)).rotate((0, 0, turn)).translate(tuple(a))


def _box(size, at) -> m3.Manifold:
    return m3.Manifold.cube(tuple(size), center=True).translate(tuple(at))


def _ball(r: float, at) -> m3.Manifold:
    return m3.Manifold.sphere(r, 32).translate(tuple(at))


def _table() -> list[m3.Manifold]:
    legs = [_cyl(0.06, (x, y, 0), (x, y, 1.0)) for x in (-0.85, 0.85) for y in (-0.45, 0.45)]
    return [_box((2.0, 1.2, 0.08), (0, 0, 1.0)), *legs]


def _chair() -> list[m3.Manifold]:
    legs = [_cyl(0.04, (x, y, 0), (x, y, 0.5)) for x in (-0.25, 0.25) for y in (-0.25, 0.25)]
    return [_box((0.62, 0.62, 0.06), (0, 0, 0.5)), _box((0.62, 0.06, 0.7), (0, 0.28, 0.85)), *legs]


def _figure() -> list[m3.Manifold]:
    return [
        _cyl(0.16, (0, 0, 0.9), (0, 0, 1.45)),
        _ball(0.13, (0, 0, 1.62)),
        _cyl(0.05, (0.12, 0, 1.4), (0.75, 0, 1.0)),
        _cyl(0.05, (-0.12, 0, 1.4), (-0.75, 0, 1.0)),
        _cyl(0.07, (0.08, 0, 0.95), (0.15, 0, 0.0)),
        _cyl(0.07, (-0.08, 0, 0.95), (-0.15, 0, 0.0)),
    ]


def _animal() -> list[m3.Manifold]:
    legs = [_cyl(0.06, (x, y, 0.0), (x, y, 0.55)) for x in (-0.45, 0.45) for y in (-0.15, 0.15)]
    return [
        _cyl(0.2, (-0.6, 0, 0.6), (0.6, 0, 0.6)),
        *legs,
        _cyl(0.07, (0.55, 0, 0.7), (0.85, 0, 1.05)),
        _cyl(0.03, (-0.55, 0, 0.65), (-1.05, 0, 0.8)),
    ]


def _tree() -> list[m3.Manifold]:
    top = (0, 0, 1.2)
    return [
        _cyl(0.08, (0, 0, 0), top),
        _cyl(0.045, (0, 0, 1.1), (0.6, 0.0, 1.7)),
        _cyl(0.045, (0, 0, 1.1), (-0.3, 0.52, 1.7)),
        _cyl(0.045, (0, 0, 1.1), (-0.3, -0.52, 1.7)),
    ]


def _lamp() -> list[m3.Manifold]:
    shade = m3.Manifold.cylinder(0.35, 0.35, 0.15, 32).translate((0, 0, 1.0))
    return [m3.Manifold.cylinder(0.04, 0.3, 0.3, 32), _cyl(0.025, (0, 0, 0.02), (0, 0, 1.05)), shade]


def _mug() -> list[m3.Manifold]:
    ring = m3.Manifold.revolve(m3.CrossSection.circle(0.035, 16).translate((0.2, 0)), 32, 180)
    handle = ring.rotate((90, 0, 0)).rotate((0, 0, 0)).rotate((0, 90, 0)).translate((0.28, 0, 0.4))
    return [m3.Manifold.cylinder(0.8, 0.3, 0.3, 48), handle]


def _plane() -> list[m3.Manifold]:
    return [
        _cyl(0.12, (-1.0, 0, 0), (1.0, 0, 0)),
        _box((0.45, 2.4, 0.05), (0.1, 0, 0)),
        _box((0.25, 0.9, 0.04), (-0.88, 0, 0.02)),
        _box((0.3, 0.04, 0.45), (-0.88, 0, 0.25)),
    ]


SHAPES = {
    "table": _table,
    "chair": _chair,
    "figure": _figure,
    "animal": _animal,
    "tree": _tree,
    "lamp": _lamp,
    "mug": _mug,
    "plane": _plane,
}


def labelled_union(name: str) -> tuple[trimesh.Trimesh, np.ndarray]:
    """The union of shape ``name``'s primitives and each face's primitive ``(F,)`` int64 (0..K-1)."""
    prims = [p.as_original() for p in SHAPES[name]()]
    ids = [p.original_id() for p in prims]
    union = prims[0]
    for p in prims[1:]:
        union = union + p
    mesh = union.to_mesh()
    runs = np.asarray(mesh.run_index, np.int64) // 3  # run_index counts triangle corners
    run_ids = np.asarray(mesh.run_original_id, np.int64)
    face_run = np.repeat(np.arange(len(run_ids)), np.diff(runs))
    label = np.searchsorted(np.sort(ids), run_ids)[face_run]
    out = trimesh.Trimesh(np.asarray(mesh.vert_properties)[:, :3], np.asarray(mesh.tri_verts), process=False)
    return out, np.argsort(np.argsort(ids))[label] if len(ids) else label


def labelled_cloud(name: str, n: int = CLOUD_POINTS, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """``n`` area-uniform surface samples ``(n, 3)`` of ``labelled_union(name)`` and their labels ``(n,)``."""
    mesh, label = labelled_union(name)
    pts, face = trimesh.sample.sample_surface(mesh, n, seed=seed)[:2]
    return np.asarray(pts), label[face]


def rand_error(truth: np.ndarray, found: np.ndarray, weight: np.ndarray | None = None) -> float:
    """1 - Rand Index of two labellings ``(M,)``, weighted by ``weight`` ``(M,)`` (a face's area):
    the chance that two weighted random picks are together in one and apart in the other."""
    w = np.ones(len(truth)) if weight is None else np.asarray(weight, float)
    w = w / w.sum()
    _, t = np.unique(truth, return_inverse=True)
    _, f = np.unique(found, return_inverse=True)
    joint = np.zeros((t.max() + 1, f.max() + 1))
    np.add.at(joint, (t, f), w)
    return float((joint.sum(1) ** 2).sum() + (joint.sum(0) ** 2).sum() - 2 * (joint**2).sum())


def coherence(points: np.ndarray, labels: np.ndarray, k: int = 8, links=None) -> tuple[float, int]:
    """How coherent a labelling ``(M,)`` of surface samples ``points`` ``(M, 3)`` is on the
    surface: the share of samples whose label differs from the majority of their ``k`` nearest
    (a speckle), and the most connected patches one label has over the symmetric ``k``-nearest
    graph (1: every part is one patch), or over ``links`` ``(M, M)`` when given (a mesh's face
    adjacency, ``points`` its face centers: a coarse mesh's centers are no even sample)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree  # pyright: ignore[reportAttributeAccessIssue]

    labels = np.asarray(labels, np.int64)
    m = len(labels)
    k = min(k, m - 1)
    if k < 1:
        return 0.0, 1
    near = np.asarray(cKDTree(points).query(points, k + 1)[1], np.int64)[:, 1:]
    p = int(labels.max()) + 1
    votes = np.zeros((m, p))
    np.add.at(votes, (np.repeat(np.arange(m), k), labels[near].ravel()), 1.0)
    speckle = float(np.mean(votes.argmax(1) != labels))
    rows, cols = np.repeat(np.arange(m), k), near.ravel()
    if links is not None:
        g = links.tocoo()
        rows, cols = g.row, g.col
    same = labels[rows] == labels[cols]
    graph = coo_matrix((np.ones(int(same.sum())), (rows[same], cols[same])), shape=(m, m))
    _, patch = connected_components(graph, directed=False)
    pairs = np.unique(np.column_stack([labels, patch]), axis=0)
    return speckle, int(np.bincount(pairs[:, 0]).max())


def kmeans_labels(points: np.ndarray, k: int, seed: int = 0) -> np.ndarray:
    """k-means on positions (scipy's ``kmeans2``, k-means++), the calibration's baseline."""
    from scipy.cluster.vq import kmeans2

    return kmeans2(np.asarray(points, float), k, seed=seed, minit="++")[1]  # pyright: ignore[reportCallIssue]


def evaluate(names: list[str]) -> list[dict]:
    """One row per shape and input: the error, the part counts and the seconds."""
    from point2skeleton_addon.core.parts import segment
    from point2skeleton_addon.core.parts.surface import mesh_graph

    rows = []
    for name in names:
        mesh, truth = labelled_union(name)
        area = np.asarray(mesh.area_faces)
        t = time.perf_counter()
        parts = segment(mesh)
        took = time.perf_counter() - t
        assert parts.face_labels is not None
        centers = np.asarray(mesh.triangles_center)
        k = int(truth.max()) + 1
        samples, face = trimesh.sample.sample_surface(mesh, CLOUD_POINTS, seed=1)[:2]
        speckle = coherence(np.asarray(samples), parts.face_labels[face])[0]
        patches = coherence(centers, parts.face_labels, links=mesh_graph(mesh)[1])[1]
        rows.append(
            {
                "shape": name,
                "input": "mesh",
                "error": rand_error(truth, parts.face_labels, area),
                "kmeans": rand_error(truth, kmeans_labels(centers, k), area),
                "one": rand_error(truth, np.zeros_like(truth), area),
                "truth": k,
                "found": len(np.unique(parts.face_labels)),
                "kinds": "/".join(sorted(parts.kinds)),
                "speckle": speckle,
                "patches": patches,
                "seconds": took,
            }
        )
        pts, truth_p = labelled_cloud(name)
        t = time.perf_counter()
        parts = segment(pts)
        took = time.perf_counter() - t
        assert parts.point_labels is not None
        rows.append(
            {
                "shape": name,
                "input": "cloud",
                "error": rand_error(truth_p, parts.point_labels),
                "kmeans": rand_error(truth_p, kmeans_labels(pts, k)),
                "one": rand_error(truth_p, np.zeros_like(truth_p)),
                "truth": k,
                "found": len(np.unique(parts.point_labels)),
                "kinds": "/".join(sorted(parts.kinds)),
                "speckle": coherence(pts, parts.point_labels)[0],
                "patches": coherence(pts, parts.point_labels)[1],
                "seconds": took,
            }
        )
    return rows


def _table_text(rows: list[dict]) -> str:
    lines = [
        "| shape | input | 1 - RI | k-means (true count) | one label | parts (true) | kinds | speckle | patches | "
        "s (with skeletonize) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        kinds = ", ".join(
            f"{r['kinds'].split('/').count(k)} {k}" for k in ("curve", "sheet", "blob") if k in r["kinds"]
        )
        lines.append(
            f"| {r['shape']} | {r['input']} | {r['error']:.3f} | {r['kmeans']:.3f} | {r['one']:.3f} | "
            f"{r['found']} ({r['truth']}) | {kinds} | {100 * r['speckle']:.1f} % | {r['patches']} | "
            f"{r['seconds']:.2f} |"
        )
    for kind in ("mesh", "cloud"):
        sel = [r for r in rows if r["input"] == kind]
        within = sum(abs(r["found"] - r["truth"]) <= 1 for r in sel)
        lines.append(
            f"| **mean** | {kind} | **{np.mean([r['error'] for r in sel]):.3f}** | "
            f"{np.mean([r['kmeans'] for r in sel]):.3f} | {np.mean([r['one'] for r in sel]):.3f} | "
            f"{within}/{len(sel)} within one | | {100 * np.mean([r['speckle'] for r in sel]):.1f} % | "
            f"{max(r['patches'] for r in sel)} | |"
        )
    return "\n".join(lines)


def main() -> None:
    p = argparse.ArgumentParser(description="Structural decomposition against part-labelled shapes.")
    p.add_argument("--only", nargs="+", choices=list(SHAPES), help="these shapes only")
    docs_page.add_options(p, "quality.md")
    args = p.parse_args()
    with docs_page.capture() as out:
        print(_table_text(evaluate(args.only or list(SHAPES))))
    docs_page.publish(
        args,
        "evaluate_parts",
        docs_page.slug("parts", args.only and "+".join(args.only)),
        out.getvalue(),
        "2 CPU cores",
    )


if __name__ == "__main__":
    main()
