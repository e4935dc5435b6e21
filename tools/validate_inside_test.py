"""How well the inside tests of tools/evaluate.py score skeleton centers, on shapes whose inside is exact.

ShapeNet's clouds have no mesh to say what is inside, so ``evaluate.centers_inside`` scores the
centers against the data's oriented points. This checks each test on primitives sampled the same
way (2000 area-weighted surface samples with their face normals, normalized frame): plates and
flat ellipsoids from a tenth of a spacing to three spacings thick, rods, a sphere and a torus,
and thin parts joined to thicker ones (``evaluate_shapes.THIN_PARTS``: an airplane, a table, a
sheet-metal bracket), where a point between a sheet's faces near the joint lies in front of
the thick part's nearest samples.

- medial points (true inside): the mid-plane of the plates and ellipsoids, the rods' axes, random
  points inside the sphere and the torus: the share each test calls inside;
- outside points: the medial points moved a quarter, half and one spacing past the thin part's
  surface, random points outside the sphere and the torus: the share each test calls outside.
  For the joined shapes, both come from each part's own medial axis (inside the union, by the
  mesh's winding number) and its surface, kept where they are outside the union.

    python -m tools.validate_inside_test
"""

from __future__ import annotations

from collections.abc import Callable, Iterator

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from tools import evaluate, evaluate_shapes, metrics

Test = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]


TESTS: dict[str, Test] = {
    "centers_inside": evaluate.centers_inside,
    "winding only": evaluate.winding_inside,
    "4 of 6 nearest": lambda q, p, n: evaluate.behind_nearest(q, p, n, 6, votes=4),  # the vote used before
}


Parts = tuple[list, list]  # a joined shape's (boxes, capsules): evaluate_shapes.THIN_PARTS


def shapes() -> Iterator[tuple[str, trimesh.Trimesh, str, Callable[[np.ndarray], np.ndarray], Parts | None]]:
    """(name, mesh, kind, exact inside test, parts of a joined shape) of each checked shape, in the
    normalized frame."""
    for t in (0.005, 0.01, 0.02, 0.04, 0.08, 0.2):
        yield (
            f"plate {t}",
            trimesh.creation.box([2, 1.2, t]),
            "sheet",
            lambda x, t=t: (np.abs(x) < [1, 0.6, t / 2]).all(1),
            None,
        )
        yield (
            f"ellipsoid {t}",
            trimesh.creation.icosphere(5).apply_scale([1, 0.6, t / 2]),
            "sheet",
            lambda x, t=t: ((x / [1, 0.6, t / 2]) ** 2).sum(1) < 1,
            None,
        )
    for r in (0.005, 0.01, 0.03, 0.1):
        yield (
            f"rod {r}",
            trimesh.creation.cylinder(r, 2, sections=64),
            "rod",
            lambda x, r=r: (np.hypot(x[:, 0], x[:, 1]) < r) & (np.abs(x[:, 2]) < 1),
            None,
        )
    for name, parts in evaluate_shapes.THIN_PARTS.items():
        mesh = evaluate_shapes.parts_union(*parts)
        inside = lambda x, m=mesh: metrics.mesh_winding_number(x, m.vertices, m.faces) > 0.5  # noqa: E731
        yield name, mesh, "joined", inside, parts
    yield "sphere", trimesh.creation.icosphere(5), "solid", lambda x: (x**2).sum(1) < 1, None
    yield (
        "torus",
        trimesh.creation.torus(0.7, 0.25),
        "solid",
        lambda x: np.hypot(np.hypot(x[:, 0], x[:, 1]) - 0.7, x[:, 2]) < 0.25,
        None,
    )


def queries(
    mesh: trimesh.Trimesh, kind: str, inside, spacing: float, rng, parts: Parts | None = None
) -> tuple[np.ndarray, list[np.ndarray]]:
    """Medial points ``(Q, 3)`` and sets of outside points of one shape (``parts``: a joined
    shape's)."""
    if kind == "sheet":
        q = np.column_stack([rng.uniform(-0.9, 0.9, 2000), rng.uniform(-0.5, 0.5, 2000), np.zeros(2000)])
        q = q[((q[:, :2] / [1, 0.6]) ** 2).sum(1) < 0.8]  # away from the rim
        return q, [q + [0, 0, mesh.extents[2] / 2 + f * spacing] for f in (0.25, 0.5, 1.0)]
    if kind == "rod":
        q = np.column_stack([np.zeros(1000), np.zeros(1000), rng.uniform(-0.9, 0.9, 1000)])
        return q, [q + [mesh.extents[0] / 2 + f * spacing, 0, 0] for f in (0.25, 0.5, 1.0)]
    if parts is not None:
        return _joined_queries(*parts, inside, spacing, rng)
    x = rng.uniform(-1.1, 1.1, (20000, 3))
    ins = inside(x)
    return x[ins][:2000], [x[~ins][:2000]]


def _joined_queries(boxes, capsules, inside, spacing: float, rng) -> tuple[np.ndarray, list[np.ndarray]]:
    """Medial points of each part inside the union, and points a quarter, half and one spacing
    past each part's surface (a box's mid-plane points moved across its thinnest side, a
    capsule's axis points moved out radially) that are outside the union."""
    medial, outs = [], [[], [], []]
    for c, e in boxes:
        c, e = np.asarray(c, float), np.asarray(e, float)
        thin = int(np.argmin(e))
        m = c + rng.uniform(-0.5, 0.5, (600, 3)) * np.maximum(e - 2 * spacing, 0) * (np.arange(3) != thin)
        side = np.where(rng.random(600) < 0.5, -1.0, 1.0)[:, None] * np.eye(3)[thin]
        medial.append(m)
        for out, f in zip(outs, (0.25, 0.5, 1.0)):
            out.append(m + side * (e[thin] / 2 + f * spacing))
    for a, b, r in capsules:
        a, b = np.asarray(a, float), np.asarray(b, float)
        u = (b - a) / np.linalg.norm(b - a)
        m = a + rng.uniform(0, 1, (600, 1)) * (b - a)
        v = rng.normal(size=(600, 3))
        v -= (v @ u)[:, None] * u
        v /= np.linalg.norm(v, axis=1, keepdims=True)
        medial.append(m)
        for out, f in zip(outs, (0.25, 0.5, 1.0)):
            out.append(m + v * (r + f * spacing))
    q = np.vstack(medial)
    return q[inside(q)], [o[~inside(o)] for o in map(np.vstack, outs)]


def main() -> None:
    rng = np.random.default_rng(0)
    scores: dict[str, list[tuple[float, float]]] = {name: [] for name in TESTS}
    print("| shape | thickness (spacings) | " + " | ".join(f"{t}: medial in / outside out" for t in TESTS) + " |")
    print("| --- | --- |" + " --- |" * len(TESTS))
    for name, mesh, kind, inside, parts in shapes():
        p, face = trimesh.sample.sample_surface(mesh, 2000, seed=1)
        n = mesh.face_normals[face]
        spacing = float(np.median(cKDTree(p).query(p, k=9)[0][:, 8]))
        medial, outs = queries(mesh, kind, inside, spacing, rng, parts)
        row = []
        for test_name, test in TESTS.items():
            got_in = float(test(medial, p, n).mean())
            got_out = min(1 - float(test(o, p, n).mean()) for o in outs)
            scores[test_name].append((got_in, got_out))
            row.append(f"{got_in:.1%} / {got_out:.1%}")
        thickness = mesh.extents.min()
        if parts is not None:  # the thinnest part
            boxes, capsules = parts
            thickness = min([min(e) for _, e in boxes] + [2 * r for *_, r in capsules])
        print(f"| {name} | {thickness / spacing:.2f} | " + " | ".join(row) + " |")
    print()
    for test_name, v in scores.items():
        a = np.asarray(v)
        print(
            f"{test_name}: medial points called inside {a[:, 0].mean():.1%} (worst shape {a[:, 0].min():.0%}), "
            f"outside points called outside {a[:, 1].mean():.1%} (worst {a[:, 1].min():.0%})"
        )


if __name__ == "__main__":
    main()
