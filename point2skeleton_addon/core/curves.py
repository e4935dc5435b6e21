"""The curves of a skeletal mesh: their chains of spheres, straightened towards the medial axis.

Where spheres crowd along a thick limb or a body, the links of the power diagram join them in
a zigzag: each sphere is off the line of its two neighbours by a fraction of its radius, and
the curve kinks by 30-40 degrees at every sphere (the characters' spines, ``docs/shapes.png``).
``straighten`` moves each sphere inside a chain (two curve links, no face) towards the midpoint
of its two neighbours, a few Laplacian steps, and keeps a step only where the sphere stays
inside the shape and inside its first ball, and its inscribed radius does not shrink (a sphere
of a thin leg linked to a thick top would otherwise climb into the top). The inscribed radius grows towards
the medial axis and falls away from it, so the zigzag is pulled onto the axis while a curved
tube's chain (a torus, a U), which plain smoothing would shrink towards the inside of the bend,
stays on its axis: every step that would leave it makes the sphere smaller.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

STEPS = 5  # Laplacian steps
STEP = 0.5  # each moves a sphere this share of the way to its neighbours' midpoint


def chain_neighbours(count: int, edges: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The spheres inside a curve's chain, of ``count`` spheres with curve ``edges`` ``(E, 2)``
    and ``faces`` ``(F, 3)``: those with exactly two curve links and in no face, as indices
    ``(C,)``, and their two neighbours ``(C, 2)``."""
    e = np.asarray(edges, np.int64).reshape(-1, 2)
    in_face = np.zeros(count, dtype=bool)
    in_face[np.asarray(faces, np.int64).ravel()] = True
    chain = (np.bincount(e.ravel(), minlength=count) == 2) & ~in_face
    ends = np.concatenate([e, e[:, ::-1]])
    ends = ends[chain[ends[:, 0]]]
    ends = ends[np.argsort(ends[:, 0], kind="stable")]
    return np.flatnonzero(chain), ends[:, 1].reshape(-1, 2)


def kinks(centers: np.ndarray, edges: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """The turning angle ``(C,)`` in degrees of the curves at each sphere inside a chain
    (``chain_neighbours``): 0 where the curve goes straight on."""
    c = np.asarray(centers, np.float64)
    at, nb = chain_neighbours(len(c), edges, faces)
    a, b = c[at] - c[nb[:, 0]], c[nb[:, 1]] - c[at]
    norms = np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1)
    cos = (a * b).sum(1) / np.maximum(norms, 1e-12)
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def straighten(
    centers: np.ndarray,
    edges: np.ndarray,
    faces: np.ndarray,
    inside: Callable[[np.ndarray], np.ndarray],
    radius: Callable[[np.ndarray], np.ndarray],
) -> np.ndarray:
    """Centers ``(N, 3)`` with the spheres inside curve chains straightened (module docstring).

    Args:
        centers: ``(N, 3)`` sphere centers; ``edges`` ``(E, 2)`` curve links, ``faces`` ``(F, 3)``.
        inside: ``(X, 3)`` points -> ``(X,)`` bool, inside the shape.
        radius: ``(X, 3)`` points -> ``(X,)`` inscribed radius there (the distance to the surface).

    Returns:
        The new centers ``(N, 3)`` float64; spheres outside chains are where they were.
    """
    c = np.array(centers, np.float64)
    at, nb = chain_neighbours(len(c), edges, faces)
    if not len(at):
        return c
    start = c[at]
    r = reach = radius(start)
    for _ in range(STEPS):
        step = c[at] + STEP * ((c[nb[:, 0]] + c[nb[:, 1]]) / 2 - c[at])
        grown = radius(step)
        ok = (grown >= r) & (np.linalg.norm(step - start, axis=1) <= reach)
        ok[ok] = inside(step[ok])
        c[at[ok]], r[ok] = step[ok], grown[ok]
    return c
