"""How well the inside tests of tools/evaluate.py score skeleton centers, on shapes whose inside is exact.

ShapeNet's clouds have no mesh to say what is inside, so ``evaluate.centers_inside`` scores the
centers against the data's oriented points. This checks each test on primitives sampled the same
way (2000 area-weighted surface samples with their face normals, normalized frame): plates and
flat ellipsoids from a tenth of a spacing to three spacings thick, rods, a sphere and a torus.

- medial points (true inside): the mid-plane of the plates and ellipsoids, the rods' axes, random
  points inside the sphere and the torus: the share each test calls inside;
- outside points: the medial points moved a quarter, half and one spacing past the thin part's
  surface, random points outside the sphere and the torus: the share each test calls outside.

    python tools/validate_inside_test.py
"""

from __future__ import annotations

from collections.abc import Callable, Iterator

import evaluate
import numpy as np
import trimesh
from scipy.spatial import cKDTree

Test = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]


TESTS: dict[str, Test] = {
    "centers_inside": evaluate.centers_inside,
    "winding only": evaluate.winding_inside,
    "4 of 6 nearest": lambda q, p, n: evaluate.behind_nearest(q, p, n, 6, votes=4),  # the vote used before
}


def shapes() -> Iterator[tuple[str, trimesh.Trimesh, str, Callable[[np.ndarray], np.ndarray]]]:
    """(name, mesh, kind, exact inside test) of each checked shape, in the normalized frame."""
    for t in (0.005, 0.01, 0.02, 0.04, 0.08, 0.2):
        yield (
            f"plate {t}",
            trimesh.creation.box([2, 1.2, t]),
            "sheet",
            lambda x, t=t: (np.abs(x) < [1, 0.6, t / 2]).all(1),
        )
        yield (
            f"ellipsoid {t}",
            trimesh.creation.icosphere(5).apply_scale([1, 0.6, t / 2]),
            "sheet",
            lambda x, t=t: ((x / [1, 0.6, t / 2]) ** 2).sum(1) < 1,
        )
    for r in (0.005, 0.01, 0.03, 0.1):
        yield (
            f"rod {r}",
            trimesh.creation.cylinder(r, 2, sections=64),
            "rod",
            lambda x, r=r: (np.hypot(x[:, 0], x[:, 1]) < r) & (np.abs(x[:, 2]) < 1),
        )
    yield "sphere", trimesh.creation.icosphere(5), "solid", lambda x: (x**2).sum(1) < 1
    yield (
        "torus",
        trimesh.creation.torus(0.7, 0.25),
        "solid",
        lambda x: np.hypot(np.hypot(x[:, 0], x[:, 1]) - 0.7, x[:, 2]) < 0.25,
    )


def queries(mesh: trimesh.Trimesh, kind: str, inside, spacing: float, rng) -> tuple[np.ndarray, list[np.ndarray]]:
    """Medial points ``(Q, 3)`` and sets of outside points of one shape."""
    if kind == "sheet":
        q = np.column_stack([rng.uniform(-0.9, 0.9, 2000), rng.uniform(-0.5, 0.5, 2000), np.zeros(2000)])
        q = q[((q[:, :2] / [1, 0.6]) ** 2).sum(1) < 0.8]  # away from the rim
        return q, [q + [0, 0, mesh.extents[2] / 2 + f * spacing] for f in (0.25, 0.5, 1.0)]
    if kind == "rod":
        q = np.column_stack([np.zeros(1000), np.zeros(1000), rng.uniform(-0.9, 0.9, 1000)])
        return q, [q + [mesh.extents[0] / 2 + f * spacing, 0, 0] for f in (0.25, 0.5, 1.0)]
    x = rng.uniform(-1.1, 1.1, (20000, 3))
    ins = inside(x)
    return x[ins][:2000], [x[~ins][:2000]]


def main() -> None:
    rng = np.random.default_rng(0)
    scores: dict[str, list[tuple[float, float]]] = {name: [] for name in TESTS}
    print("| shape | thickness (spacings) | " + " | ".join(f"{t}: medial in / outside out" for t in TESTS) + " |")
    print("| --- | --- |" + " --- |" * len(TESTS))
    for name, mesh, kind, inside in shapes():
        p, face = trimesh.sample.sample_surface(mesh, 2000, seed=1)
        n = mesh.face_normals[face]
        spacing = float(np.median(cKDTree(p).query(p, k=9)[0][:, 8]))
        medial, outs = queries(mesh, kind, inside, spacing, rng)
        row = []
        for test_name, test in TESTS.items():
            got_in = float(test(medial, p, n).mean())
            got_out = min(1 - float(test(o, p, n).mean()) for o in outs)
            scores[test_name].append((got_in, got_out))
            row.append(f"{got_in:.1%} / {got_out:.1%}")
        print(f"| {name} | {mesh.extents.min() / spacing:.2f} | " + " | ".join(row) + " |")
    print()
    for test_name, v in scores.items():
        a = np.asarray(v)
        print(
            f"{test_name}: medial points called inside {a[:, 0].mean():.1%} (worst shape {a[:, 0].min():.0%}), "
            f"outside points called outside {a[:, 1].mean():.1%} (worst {a[:, 1].min():.0%})"
        )


if __name__ == "__main__":
    main()
