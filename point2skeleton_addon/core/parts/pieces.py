"""The skeletal mesh cut into pieces: curves and sheets cut where a curve meets a sheet, where
three or more curves meet (a vertex of curve degree 3 or more), where three or more triangles
share an edge, and where a sheet bends sharply; pieces carrying too little of the surface are
pruned (a dangling spur or flap) or merged into a neighbour, and so is a piece that does not
reach out of the sphere where it joins its neighbour (the cones of a thick body). Curve parts
that a cut interrupted on one line are joined again (``tubes``).

Loops the shape does not have (a sheet's holes, rings of curves) do not cut anything: a sheet's
triangles stay joined around a hole and a ring's edges around the ring.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.sparse import coo_matrix, csr_matrix
from scipy.sparse.csgraph import connected_components

from ..skeleton.skeletal_mesh import SkeletalMesh
from .tubes import THICKER, join_tubes

CURVE, SHEET, BLOB = "curve", "sheet", "blob"
STUBBY = 2.0  # a curve shorter than this many times its mean radius has no clear dimension: a blob
OUTREACH = 1.6  # a piece sticking out of its neighbour's spheres by fewer of its own radii (times min_protrusion)
# joins it
THICK = 1.5  # ... as has a sheet whose square root of area is under this many times its mean radius


@dataclass(frozen=True)
class Decomposition:
    """The parts of a skeletal mesh: ``labels`` ``(N,)`` int64 per skeletal vertex (0..P-1) and
    ``kinds`` (P,) "curve", "sheet" or "blob"."""

    labels: np.ndarray
    kinds: tuple[str, ...]


def _pairs_by_key(keys: np.ndarray, owners: np.ndarray, count: int) -> np.ndarray:
    """``(L, 2)`` pairs of ``owners`` that share a key held by exactly ``count`` == 2 owners."""
    if not len(keys):
        return np.empty((0, 2), np.int64)
    order = np.argsort(keys, kind="stable")
    k, o = keys[order], owners[order]
    start = np.flatnonzero(np.r_[True, k[1:] != k[:-1]])
    size = np.diff(np.r_[start, len(k)])
    two = start[size == count]
    return np.column_stack([o[two], o[two + 1]])


def _triangle_normals(centers: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit normals ``(F, 3)`` and areas ``(F,)`` of the skeleton's triangles."""
    a, b, c = (centers[faces[:, i]] for i in range(3))
    n = np.cross(b - a, c - a)
    area = 0.5 * np.linalg.norm(n, axis=1)
    return n / np.maximum(2 * area, 1e-30)[:, None], area


def _element_graph(
    skel: SkeletalMesh, active: np.ndarray, joins: np.ndarray, crease_cos: float, normals: np.ndarray
) -> np.ndarray:
    """Piece ids ``(T + E,)`` of the elements (triangles, then curve edges; -1 when inactive)."""
    faces, edges, n = skel.faces, skel.edges, skel.num_vertices
    t = len(faces)
    on_t, on_e = active[:t], active[t:]
    tid, eid = np.flatnonzero(on_t), np.flatnonzero(on_e)
    # triangles joined across an edge that exactly two active triangles share, unless they bend sharply
    fe = np.sort(faces[tid][:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    pairs_t = _pairs_by_key(fe[:, 0] * n + fe[:, 1], np.repeat(tid, 3), 2)
    flat = np.abs((normals[pairs_t[:, 0]] * normals[pairs_t[:, 1]]).sum(1)) >= crease_cos
    pairs_t = pairs_t[flat]
    # curve edges joined at a vertex of curve degree 2 that no active triangle touches
    on_sheet = np.zeros(n, bool)
    on_sheet[faces[tid].ravel()] = True
    ends = edges[eid].ravel()
    owners = np.repeat(eid + t, 2)
    free = ~on_sheet[ends]
    pairs_e = _pairs_by_key(ends[free], owners[free], 2)
    pairs = (
        np.concatenate([pairs_t, pairs_e, joins[active[joins].all(1)]])
        if len(joins)
        else np.concatenate([pairs_t, pairs_e])
    )
    m = len(active)
    graph = coo_matrix((np.ones(len(pairs), np.int8), (pairs[:, 0], pairs[:, 1])), shape=(m, m))
    piece = connected_components(graph, directed=False)[1].astype(np.int64)
    _, piece = np.unique(np.where(active, piece, -1), return_inverse=True)
    piece = piece.reshape(-1) - (0 if active.all() else 1)
    return np.where(active, piece, -1)


def _incidence(skel: SkeletalMesh, piece: np.ndarray) -> Any:
    """``(P, N)`` 0/1 matrix: which skeletal vertices each piece touches."""
    elements = np.concatenate([skel.faces, np.column_stack([skel.edges, skel.edges[:, :1]])])
    keep = piece >= 0
    rows = np.repeat(piece[keep], 3)
    cols = elements[keep].ravel()
    p = int(piece.max()) + 1 if keep.any() else 0
    m: Any = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(p, skel.num_vertices)).tocsr()
    m.data[:] = 1.0
    return m


def _touching(inc: Any) -> tuple[np.ndarray, np.ndarray]:
    """Every ordered pair ``(a, b)`` of distinct pieces sharing a vertex, from the pieces' vertex
    incidence ``inc`` (sparse ``(P, N)``): two ``(K,)`` int64 arrays."""
    touch: Any = (inc @ inc.T).tocoo()
    keep = touch.row != touch.col
    return touch.row[keep].astype(np.int64), touch.col[keep].astype(np.int64)


def _protrusions(skel: SkeletalMesh, inc: Any) -> tuple[np.ndarray, np.ndarray]:
    """How far each piece reaches out of the sphere where it joins a neighbour.

    For each ordered pair ``(a, b)`` of pieces sharing vertices, the joint is their shared vertex
    of largest radius ``r_j`` (center ``c_j``), and ``b`` protrudes by ``max over b's vertices of
    (|c - c_j| + r) - r_j`` over ``r_j``: a limb reaches many joint radii out, the cone of a thick
    cylinder's end a fraction of one (it lies inside the joint's sphere: one part with it).

    Returns:
        ``(K, 2)`` int64 pairs ``(a, b)`` and ``(K,)`` float, ``b``'s protrusion from ``a``.
    """
    a, b = _touching(inc)
    if not len(a):
        return np.empty((0, 2), np.int64), np.empty(0)
    radii, centers = np.asarray(skel.radii, np.float64), np.asarray(skel.centers, np.float64)
    shared: Any = inc[a].multiply(inc[b]).multiply(radii[None] + 1e-12).tocsr()
    joint = np.asarray(shared.argmax(1)).ravel()
    r_j = radii[joint]
    reach = np.linalg.norm(centers[None] - centers[joint][:, None], axis=2) + radii[None]  # (K, N)
    mine = inc[b].toarray() > 0
    out = np.where(mine, reach, -np.inf).max(1) - r_j
    return np.column_stack([a, b]), out / np.maximum(r_j, 1e-12)


def _outreach(skel: SkeletalMesh, inc: Any) -> tuple[np.ndarray, np.ndarray]:
    """How far each piece sticks out of its neighbour's spheres, in its own thickness.

    For each ordered pair ``(a, b)`` of pieces sharing vertices: the most any sphere of ``b``
    reaches out of the union of ``a``'s spheres (``max over v of b, min over u of a, of
    |c_v - c_u| + r_v - r_u``), over ``b``'s median radius. A limb or a plate sticks out by many
    of its own radii; a thick cylinder's end cap, whatever joint the skeleton gives it, by one or two.

    Returns:
        ``(K, 2)`` int64 pairs ``(a, b)`` and ``(K,)`` float ratios.
    """
    a, b = _touching(inc)
    if not len(a):
        return np.empty((0, 2), np.int64), np.empty(0)
    c, r = np.asarray(skel.centers, np.float64), np.asarray(skel.radii, np.float64)
    member: Any = inc.tocoo()
    order = np.lexsort((r[member.col], member.row))  # each piece's vertices, thinnest first
    piece_of, vertex = member.row[order].astype(np.int64), member.col[order].astype(np.int64)
    starts = np.flatnonzero(np.r_[True, np.diff(piece_of) != 0])
    count = np.diff(np.r_[starts, len(vertex)])
    median = r[vertex[starts + count // 2]]
    # a piece's union is of its spheres of its own thickness (a limb's skeleton run on into a torso is not the limb)
    own = r[vertex] <= THICKER * median[piece_of]
    piece_of, vertex = piece_of[own], vertex[own]
    starts = np.flatnonzero(np.r_[True, np.diff(piece_of) != 0])
    out = np.empty((len(c), inc.shape[0]))  # (N, P): how far sphere v reaches out of piece p's union
    for s in range(0, len(c), 2048):  # blocks of spheres, to bound the (block, members) matrix
        d = np.linalg.norm(c[s : s + 2048, None] - c[vertex][None], axis=2) - r[vertex][None]
        out[s : s + 2048] = np.minimum.reduceat(d, starts, axis=1) + r[s : s + 2048, None]
    mine = inc[b].toarray() > 0  # (K, N)
    worst = np.where(mine, out[:, a].T, -np.inf).max(1)
    return np.column_stack([a, b]), worst / np.maximum(median[b], 1e-12)


def decompose(
    skel: SkeletalMesh,
    mass: np.ndarray,
    min_share: float,
    crease_angle: float = 180.0,
    min_protrusion: float = 0.0,
) -> Decomposition:
    """Cut ``skel`` into parts and label its vertices.

    Args:
        skel: the skeletal mesh (N vertices).
        mass: ``(N,)`` float, the surface each sphere carries (its power cell's area or points).
        min_share: a piece carrying less than this share of ``mass`` is pruned when it touches at
            most one other piece (a spur, a flap: the cut it made disappears with it) or else merged into
            the neighbour it shares the thickest contact with (the radii of their shared vertices).
        crease_angle: degrees; neighbouring sheet triangles bending more than this are cut apart.
        min_protrusion: a piece reaching less than this many joint radii out of the sphere where it
            joins a neighbour (``_protrusions``) is merged into that neighbour: the pieces of a thick
            body are one part, a limb is its own.

    Returns:
        The ``Decomposition``; vertices of no remaining piece take the part of their nearest labelled
        neighbour along the skeleton (or in space). A skeleton without edges and faces is one blob.
    """
    t, e = len(skel.faces), len(skel.edges)
    mass = np.asarray(mass, np.float64)
    normals, tri_area = _triangle_normals(skel.centers, skel.faces)
    crease_cos = float(np.cos(np.radians(min(crease_angle, 90.0)))) if crease_angle < 180.0 else -1.0
    active = np.ones(t + e, bool)
    joins = np.empty((0, 2), np.int64)
    total = max(float(mass.sum()), 1e-30)
    while True:
        piece = _element_graph(skel, active, joins, crease_cos, normals)
        inc = _incidence(skel, piece)
        if inc.shape[0] <= 1:
            break
        share = np.asarray(inc.multiply(1.0 / np.maximum(np.asarray(inc.sum(0)).ravel(), 1)).multiply(mass).sum(1))
        size = share.ravel() / total
        if size.min() >= min_share:
            pairs, reach = _protrusions(skel, inc)
            low = reach < min_protrusion
            if not low.any():
                pairs, reach = _outreach(skel, inc)
                low = reach < OUTREACH * min_protrusion
            if not low.any():
                break
            # every piece that does not stand out of a neighbour's joint joins it, at once (the least reach first)
            order = np.argsort(reach[low], kind="stable")
            a, b = pairs[low][order, 0], pairs[low][order, 1]
            first = np.unique(b, return_index=True)[1]
            joins = np.concatenate([joins, *(_link(piece, int(j), int(i)) for i, j in zip(a[first], b[first]))])
            continue
        # small pieces, smallest first, several at once when no two touch: a spur or a flap (one
        # neighbour) is pruned, a separate scrap joins the piece nearest it, any other its largest
        # neighbour; never every element at once
        small = np.flatnonzero(size < min_share)
        small = small[np.argsort(size[small], kind="stable")]
        # the contact with each neighbour: the radii of the vertices they share (a scrap of a thick body
        # joins the body it is inside, not the thin handle it also touches at one end)
        contact = np.asarray((inc[small].multiply(np.asarray(skel.radii)[None] + 1e-12) @ inc.T).todense())
        contact[np.arange(len(small)), small] = 0.0
        touch = contact > 0  # (S, P)
        taken = np.zeros(inc.shape[0], bool)
        apart = np.zeros(len(small), bool)
        for k in range(len(small)):  # one per small piece (a few dozen at most)
            if not taken[small[k]]:
                apart[k] = True
                taken[touch[k]] = True
                taken[small[k]] = True
        small, touch, contact = small[apart], touch[apart], contact[apart]
        count = touch.sum(1)
        links = []
        spur = count == 1
        drop = np.isin(piece, small[spur])
        if spur.any() and drop.sum() < active.sum():
            active[drop] = False
        else:
            spur[:] = False
        for k in np.flatnonzero(~spur).tolist():  # one per small piece (a few dozen at most)
            if count[k] == 0:
                links.append(_link(piece, int(small[k]), _nearest_piece(skel, inc, int(small[k]))))
            else:
                links.append(_link(piece, int(small[k]), int(np.argmax(contact[k]))))
        if links:
            joins = np.concatenate([joins, *links])
        elif not spur.any():
            break
    if inc.shape[0] == 0:
        return Decomposition(np.zeros(skel.num_vertices, np.int64), (BLOB,))
    parts, element = _finish(skel, _label(skel, piece, inc, mass), piece, mass, tri_area)
    curve = np.array([k == CURVE for k in parts.kinds])
    label, merged = join_tubes(skel, parts.labels, curve)
    if np.array_equal(label, parts.labels):
        return parts
    return _finish(skel, label, np.where(element >= 0, merged[np.maximum(element, 0)], -1), mass, tri_area)[0]


def _nearest_piece(skel: SkeletalMesh, inc: Any, small: int) -> int:
    """The piece, other than ``small``, whose spheres come nearest ``small``'s (the least gap
    between two spheres' surfaces)."""
    mine = inc[small].toarray().ravel() > 0
    others = np.asarray(inc.sum(0)).ravel() > mine
    gap = (
        np.linalg.norm(skel.centers[mine][:, None] - skel.centers[None], axis=2)
        - skel.radii[mine][:, None]
        - skel.radii[None]
    ).min(0)
    j = int(np.argmin(np.where(others & ~mine, gap, np.inf)))
    owners = inc[:, j].toarray().ravel() > 0
    owners[small] = False
    return int(np.flatnonzero(owners)[0])


def _link(piece: np.ndarray, a: int, b: int) -> np.ndarray:
    """One element pair joining piece ``a`` to piece ``b``."""
    return np.array([[np.flatnonzero(piece == a)[0], np.flatnonzero(piece == b)[0]]], np.int64)


def _label(skel: SkeletalMesh, piece: np.ndarray, inc: Any, mass: np.ndarray) -> np.ndarray:
    """Vertex labels ``(N,)`` by piece: a vertex of several pieces joins the one carrying most, a
    vertex of none its labelled neighbours'."""
    n = skel.num_vertices
    if inc.shape[0] == 0:
        return np.zeros(n, np.int64)
    size = np.asarray(inc @ mass).ravel()
    scored = inc.multiply(size[:, None] + 1e-12).tocsc()
    label = np.asarray(scored.argmax(0)).ravel().astype(np.int64)
    label[np.asarray(inc.sum(0)).ravel() == 0] = -1
    return _spread(skel, label)


def _finish(
    skel: SkeletalMesh, label: np.ndarray, element: np.ndarray, mass: np.ndarray, tri_area: np.ndarray
) -> tuple[Decomposition, np.ndarray]:
    """Parts numbered by the surface they carry (largest first; unused labels dropped) and their
    kinds, from the vertex labels and each element's part ``element`` ``(T + E,)`` (-1: none).
    Returns the ``Decomposition`` and ``element`` renumbered the same way."""
    t = len(skel.faces)
    p = int(max(label.max(), element.max())) + 1
    # order parts by the surface they carry, largest first, for labels that do not depend on element order
    carried = np.bincount(label, weights=mass, minlength=p)
    used = np.bincount(label, minlength=p) > 0
    order = np.lexsort((np.arange(p), -carried))
    order = order[used[order]]
    rank = np.full(p, -1, np.int64)
    rank[order] = np.arange(len(order))
    label = rank[label]
    element = np.where(element >= 0, rank[np.maximum(element, 0)], -1)
    q = len(order)
    on = element[:t] >= 0
    sheet_area = np.bincount(element[:t][on], weights=tri_area[on], minlength=q)
    seg = skel.edges
    length = np.linalg.norm(skel.centers[seg[:, 0]] - skel.centers[seg[:, 1]], axis=1)
    pe = element[t:]
    curve_length = np.bincount(pe[pe >= 0], weights=length[pe >= 0], minlength=q)
    radius = np.bincount(label, weights=skel.radii, minlength=q) / np.maximum(np.bincount(label, minlength=q), 1)
    kinds = []
    for i in range(q):  # one per part (a few dozen at most)
        r = float(radius[i])
        if sheet_area[i] > curve_length[i] * 2 * r:
            kinds.append(SHEET if np.sqrt(sheet_area[i]) >= THICK * r else BLOB)
        else:
            kinds.append(CURVE if curve_length[i] >= STUBBY * r else BLOB)
    return Decomposition(label, tuple(kinds)), element


def _spread(skel: SkeletalMesh, label: np.ndarray) -> np.ndarray:
    """``label`` with its -1 entries filled from labelled neighbours along the skeleton's edges,
    then (separate vertices) from the nearest labelled center."""
    if (label >= 0).all():
        return label
    n = skel.num_vertices
    if (label < 0).all():
        return np.zeros(n, np.int64)
    pairs = skel.all_edges()
    adj: Any = coo_matrix(
        (np.ones(2 * len(pairs)), (np.r_[pairs[:, 0], pairs[:, 1]], np.r_[pairs[:, 1], pairs[:, 0]])), shape=(n, n)
    ).tocsr()
    p = int(label.max()) + 1
    for _ in range(n):
        missing = label < 0
        if not missing.any():
            break
        known = np.flatnonzero(~missing)
        onehot = csr_matrix((np.ones(len(known)), (known, label[known])), shape=(n, p))
        votes: Any = adj @ onehot
        reached = missing & (np.asarray(votes.sum(1)).ravel() > 0)
        if not reached.any():
            break
        label[reached] = np.asarray(votes[reached].argmax(1)).ravel()
    missing = label < 0
    if missing.any():
        from ..geometry.measure import nearest_points

        known = np.flatnonzero(~missing)
        label[missing] = label[known[nearest_points(skel.centers[missing], skel.centers[known])[1]]]
    return label
