"""The surface continued across a hole from its rim: curves from one side of the rim to the other.

Where a patch of surface is missing, the points around it are boundary points whose empty
sector opens towards the hole (``boundary.open_sectors``), and across the hole another rim point
opens back towards them. A *bridge* joins two such rim points: each opens towards the other
(within ``FACING`` of the chord between them), their normals agree (``SAME_SIDE``: the same sheet,
not its two sides), they are no farther apart than ``WIDEST`` of the diagonal and the chord's
middle is in a gap. The bridge is the cubic Hermite curve that leaves each end along the surface,
in its direction out of the surface, so it follows the sheet's bend across the hole (the wall of
a tube, a curved shell); it is sampled every ``STEP`` point spacings, the normals blended from
its ends'.

Two kinds of boundary are not holes. The edge of a thin part (a wing, a table top sampled on
both sides) reads as a rim too, its other side a thickness away, facing the other way (a rim
point with a point among its ``THIN_NEAREST`` nearest whose normal is within ``THIN`` of its
opposite); so does the rim of a window through the part (a hole through a wing, a seat, a
rifle's stock), but a window's rim opens towards its middle from all around, while two thin
edges facing each other across open space (a wing's trailing edge and the tail's leading edge,
a chair's slats) open along one line: a bridge with an end on a thin part is kept where the
rim points it is linked with, by the bridges and along the rim, open all around
(``_enclosed``), each face of the part bridged on its own (the ends' normals agree).
And two parts' edges face each other across open space (a chair's slats, a lamp's arms): a
bridge there runs in sight of the outside along most of its length or inside the shape, while
one across a hole is seen through the hole; a bridge is kept where its samples are seen along
``SEEN_BRIDGE`` of the ray directions or more on average (``occlusion``). A cloud is completed
across its holes where ``MIN_BRIDGES`` bridges or more are kept.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..geometry.neighbours import Neighbours
from ..surface.occlusion import Occlusion
from .boundary import OPEN_ANGLE, open_sectors

if TYPE_CHECKING:
    from scipy.spatial import cKDTree  # pyright: ignore[reportAttributeAccessIssue] (scipy loads it lazily)

WIDEST = 0.35  # of the diagonal: a wider gap is not bridged
FACING = 0.8  # cosine: each end opens towards the other within this of the chord
SAME_SIDE = 0.5  # cosine between the ends' normals: the same side of one sheet
THIN = -0.5  # cosine: a nearby normal this near the opposite one makes a rim point a thin part's edge
THIN_NEAREST = 32  # nearest points read for the other side of a thin part
STEP = 0.6  # point spacings between a bridge's samples
SEEN_BRIDGE = 0.25  # share of the ray directions: a bridge's samples seen along fewer on average are inside
ENCLOSED = 0.2  # second eigenvalue of a group's rim directions' second moment: a window's rim opens all around
RIM_LINK = 3.0  # point spacings: the bridges' ends this near each other are one rim (``_enclosed``)
MIN_BRIDGES = 12  # bridges kept: fewer do not say that a hole is there (ShapeNet validation, bare: a hole's
# rim 13-72 where bridged, a full cloud's facing edges at most 9)


def _rims(p: np.ndarray, n: np.ndarray, near: Neighbours) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The boundary points' indices ``(B,)``, their directions out of the surface ``(B, 3)`` and
    ``(B,)`` bool: which lie on a thin part (its other side, facing the other way, among their
    ``THIN_NEAREST`` nearest points): the edge of the part or the rim of a window through it."""
    angle, out = open_sectors(p, n, near)
    b = np.flatnonzero(angle > OPEN_ANGLE)
    if not len(b):
        return b, out[:0], np.zeros(0, dtype=bool)
    k = min(THIN_NEAREST, len(p))
    _, j = near.tree.query(p[b], k=k)
    j = np.asarray(j).reshape(len(b), k)
    return b, out[b], ((n[j] * n[b, None]).sum(-1) < THIN).any(1)


def _enclosed(i: np.ndarray, j: np.ndarray, out: np.ndarray, at: np.ndarray, spacing: float) -> np.ndarray:
    """``(L,)`` bool: whether the bridge from rim point ``i`` to rim point ``j`` (each ``(L,)``,
    indices into ``out``, the rim points' unit directions out of the surface ``(B, 3)``, and
    ``at``, their positions ``(B, 3)``) crosses a window: of the rim points that the bridges and
    the rim link into one group (with it; the bridges' ends within ``RIM_LINK`` point spacings,
    ``spacing``, of each other are linked along the rim), the directions' second moment has its
    second eigenvalue ``ENCLOSED`` or more. A window's rim opens towards its middle from all
    around (0.5 for a round one); two edges facing each other across open space (a wing's
    trailing edge and the tail's leading edge, a chair's slats) open along one line (near 0).
    Linked along the rim, the few bridges across a small window (a seat's, sparse where its
    rim is thin) read as one group, not as pairs each opening along its own line."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree  # pyright: ignore[reportAttributeAccessIssue]

    ends = np.unique(np.concatenate([i, j]))
    rim = ends[cKDTree(at[ends]).query_pairs(RIM_LINK * spacing, output_type="ndarray")].reshape(-1, 2)
    rows, cols = np.concatenate([i, rim[:, 0]]), np.concatenate([j, rim[:, 1]])
    links = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(len(out), len(out)))
    count, group = connected_components(links, directed=False)
    used = np.zeros(len(out), dtype=bool)
    used[i] = used[j] = True
    moment = np.zeros((count, 3, 3))
    np.add.at(moment, group[used], out[used, :, None] * out[used, None, :])
    moment /= np.maximum(np.bincount(group[used], minlength=count), 1)[:, None, None]
    return np.linalg.eigvalsh(moment)[:, 1][group[i]] >= ENCLOSED


def _hermite(a: np.ndarray, da: np.ndarray, b: np.ndarray, db: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Points ``(S, 3)`` of the cubic Hermite curves from ``a`` (tangent ``da``) to ``b`` (tangent
    ``db``), each ``(S, 3)``, at parameters ``t`` ``(S, 1)`` in (0, 1)."""
    t2, t3 = t * t, t * t * t
    return (2 * t3 - 3 * t2 + 1) * a + (t3 - 2 * t2 + t) * da + (3 * t2 - 2 * t3) * b + (t3 - t2) * db


def rim_bridges(
    points: np.ndarray,
    normals: np.ndarray,
    near: Neighbours,
    spacing: float,
    reach: float,
    occlusion: Occlusion,
    tree: cKDTree | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """The samples ``(S, 3)`` of the bridges across a cloud's holes and their unit normals
    ``(S, 3)`` (the module's docstring); none where fewer than ``MIN_BRIDGES`` are kept.

    ``points`` ``(P, 3)`` with unit ``normals``, searched by ``near``; ``spacing``: their median
    spacing; ``reach``: the distance from every point beyond which a place is in a gap;
    ``occlusion``: the depth buffers, and ``tree`` the search (``near``'s without it), of the
    points and the samples added to them so far: a bridge under a filled patch is hidden."""
    from scipy.spatial import cKDTree  # pyright: ignore[reportAttributeAccessIssue]

    none = np.empty((0, 3)), np.empty((0, 3))
    p, n = np.asarray(points, np.float64), np.asarray(normals, np.float64)
    b, out, plate = _rims(p, n, near)
    if len(b) < 2:
        return none
    diag = float(np.linalg.norm(np.ptp(p, axis=0)))
    pairs = cKDTree(p[b]).query_pairs(WIDEST * diag, output_type="ndarray")
    i, j = pairs[:, 0], pairs[:, 1]
    chord = p[b[j]] - p[b[i]]
    length = np.linalg.norm(chord, axis=1)
    along = chord / np.maximum(length, 1e-30)[:, None]
    ok = (length > 2 * spacing) & ((out[i] * along).sum(1) > FACING) & ((out[j] * -along).sum(1) > FACING)
    ok &= (n[b[i]] * n[b[j]]).sum(1) > SAME_SIDE
    i, j, length = i[ok], j[ok], length[ok]
    search = near.tree if tree is None else tree
    empty = ~np.isfinite(np.asarray(search.query((p[b[i]] + p[b[j]]) / 2, distance_upper_bound=reach)[0]))
    i, j, length = i[empty], j[empty], length[empty]
    if len(i) < MIN_BRIDGES:
        return none
    steps = np.maximum(2, np.ceil(length / (STEP * spacing)).astype(np.int64))  # intervals of each bridge
    bridge = np.repeat(np.arange(len(i)), steps - 1)
    t = ((np.arange(len(bridge)) - np.repeat(np.cumsum(steps - 1) - (steps - 1), steps - 1) + 1) / steps[bridge])[
        :, None
    ]
    span = length[bridge][:, None]
    x = _hermite(p[b[i]][bridge], span * out[i][bridge], p[b[j]][bridge], -span * out[j][bridge], t)
    m = (1 - t) * n[b[i]][bridge] + t * n[b[j]][bridge]
    m /= np.maximum(np.linalg.norm(m, axis=1, keepdims=True), 1e-30)
    seen = occlusion.seen(x) / (2 * len(occlusion.views))
    count = np.bincount(bridge, None, len(i))
    kept = np.bincount(bridge, seen, len(i)) >= SEEN_BRIDGE * count
    inner = np.minimum(t[:, 0], 1 - t[:, 0]) * length[bridge] > reach  # beyond the reach of its ends
    touching = inner & np.isfinite(np.asarray(search.query(x, distance_upper_bound=reach)[0]))
    kept &= np.bincount(bridge, touching, len(i)) == 0  # a bridge across a gap runs in it all the way
    kept[kept] = ~(plate[i] | plate[j])[kept] | _enclosed(i[kept], j[kept], out, p[b], spacing)
    if kept.sum() < MIN_BRIDGES:
        return none
    return x[kept[bridge]], m[kept[bridge]]
