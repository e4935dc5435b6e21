"""The curves of a skeletal mesh: spurs pruned, chains of spheres straightened onto the medial axis.

Where the network crowds many spheres into a thick part (a body), the links of the power
diagram join them into a tree of short spurs, one or two spheres each, that end inside the
sphere they leave, and strands that run beside the main one for a while and stop: hairs along
the spine. ``spurs`` finds them by the criterion of the scale axis (Giesen et al. 2009): a
branch, from a sphere with one link to the first sphere with more (or in a face), is
insignificant when every sphere of it lies inside a sphere of the rest of the skeleton (no
branch) grown by ``SPUR_SCALE``; removing it changes the union of the spheres by less than that
growth. A limb, whose far end lies outside every sphere of the body, stays.

Where spheres crowd along a thick limb or a body, the links of the power diagram join them in
a zigzag: each sphere is off the line of its two neighbours by a fraction of its radius, and
the curve kinks by 30-40 degrees at every sphere (the characters' spines, ``docs/shapes.png``).
``straighten`` moves each sphere inside a chain (two curve links, no face) towards the midpoint
of its two neighbours, a few Laplacian steps, and keeps a step only where the sphere stays
inside the shape and inside its first ball (a sphere of a thin leg linked to a thick top would
otherwise climb into the top), and its inscribed radius does not shrink. The inscribed radius
grows towards the medial axis and falls away from it, so the zigzag is pulled onto the axis,
while a curved tube's chain (a torus, a U), which plain smoothing would shrink towards the
inside of the bend, stays on its axis: every step that would leave it makes the sphere smaller.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..geometry.measure import dot3, norm3

SPUR_SCALE = 1.2  # a branch inside the rest's spheres grown by 20 % is a spur (tools/evaluate_shapes.py)
SPUR_ROUNDS = 2  # pruning rounds (a root left with one link may itself end a spur of the next round)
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
    norms = norm3(a) * norm3(b)
    cos = dot3(a, b) / np.maximum(norms, 1e-12)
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
        ok = (grown >= r) & (norm3(step - start) <= reach)
        ok[ok] = inside(step[ok])
        c[at[ok]], r[ok] = step[ok], grown[ok]
    return c


def spurs(centers: np.ndarray, radii: np.ndarray, edges: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """``(N,)`` bool: the spheres of insignificant branches (module docstring), of ``centers``
    ``(N, 3)``, ``radii`` ``(N,)``, curve ``edges`` ``(E, 2)`` and ``faces`` ``(F, 3)``; one round.

    All the branches are walked at once, one sphere a step, from their free end to their root
    (a loop over the branches' length, not over spheres). A curve with two free ends (no root)
    is no spur.
    """
    c, r = np.asarray(centers, np.float64), np.asarray(radii, np.float64)
    n = len(c)
    e = np.asarray(edges, np.int64).reshape(-1, 2)
    degree = np.bincount(e.ravel(), minlength=n)
    in_face = np.zeros(n, dtype=bool)
    in_face[np.asarray(faces, np.int64).ravel()] = True
    tip = np.flatnonzero((degree == 1) & ~in_face)
    at, nb = chain_neighbours(n, e, faces)
    step_of = np.full((n, 2), -1)
    step_of[at] = nb
    ends = np.concatenate([e, e[:, ::-1]])
    first = np.full(n, -1)
    first[ends[:, 0]] = ends[:, 1]  # a tip's one neighbour
    prev, cur = tip.copy(), first[tip]
    path = [tip]
    walking = step_of[cur, 0] >= 0  # cur is inside a chain: the branch goes on
    while walking.any():
        a, b = step_of[cur[walking], 0], step_of[cur[walking], 1]
        nxt = np.where(a == prev[walking], b, a)
        path.append(np.where(walking, cur, -1))
        prev[walking], cur[walking] = cur[walking], nxt
        walking[walking] = step_of[nxt, 0] >= 0
    rooted = (degree[cur] >= 3) | in_face[cur]  # else the walk ended at another tip: a whole curve
    members = np.stack(path, 1)  # (T, L), -1 past a branch's end
    valid = members >= 0
    core = np.ones(n, dtype=bool)
    core[members[valid]] = False
    if not core.any():
        return np.zeros(n, dtype=bool)
    from scipy.spatial.distance import cdist

    k = np.where(valid, members, 0)
    reach = cdist(c[k.ravel()], c[core]) + r[k.ravel(), None]  # (T L, core)
    held = (reach <= SPUR_SCALE * r[core][None]).any(1).reshape(k.shape) | ~valid
    prune = rooted & held.all(1)
    out = np.zeros(n, dtype=bool)
    out[members[prune][valid[prune]]] = True
    return out


def prune_spurs(
    centers: np.ndarray, radii: np.ndarray, edges: np.ndarray, faces: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The spheres kept ``(N,)`` bool after ``SPUR_ROUNDS`` rounds of ``spurs``, and the curve
    edges ``(E', 2)`` and faces ``(F, 3)`` indexing the kept spheres (in order)."""
    n = len(centers)
    keep = np.ones(n, dtype=bool)
    e = np.asarray(edges, np.int64).reshape(-1, 2)
    f = np.asarray(faces, np.int64).reshape(-1, 3)
    for _ in range(SPUR_ROUNDS):
        gone = spurs(centers, radii, e, f) & keep
        if not gone.any():
            break
        keep &= ~gone
        e = e[keep[e].all(1)]
    index = np.cumsum(keep) - 1
    return keep, index[e], index[f]
