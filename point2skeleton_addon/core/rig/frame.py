"""The character's own frame: which way is up and which way it faces, found from the shape.

The rig is built in a canonical frame (up +Z, facing -Y: Blender's front view, the character's
left on +X) and mapped back, so that a character rigs the same whichever way it was imported:

- the left-right axis is the normal of the best mirror plane (of the three axes, the one whose
  reflection carries the surface closest onto itself); a flat shape (a drawn silhouette) is seen
  from the front when its outline mirrors onto itself in its plane, else from the side, so that its
  plane's normal is then the left-right axis; seen from the side, it stands on the side of its
  plane above which its surface parts into legs spanning the least of its width, else as drawn
  (up along +-Y when drawn in the XY plane, +-Z otherwise), the feet choosing the sign;
- down is the side with over 1.5 times the surface lying on its lowest plane of any other
  (flat soles, found before the mirror plane: a stride's mirror is poor), else the side, of the
  four left, where the most geodesic extremities (feet) touch a common plane, more of the surface
  lying on it breaking ties (flat soles, not the tips of the toes);
- forward is where the feet on the ground reach past their own ankles, foot by foot (toes
  ahead: a stride's planted foot, ahead or behind, does not lean it), else where the upper
  body's bulk leans (a head and neck ahead of a thin tail); where the mirror plane is poor (a
  stride, arms swung, a turned torso: no plane MIRROR_LEAD times better than the others) the
  level axis nearest the toes' direction is the facing one and the other level axis left-right.

Near ties keep the axes as imported.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra
from scipy.spatial import cKDTree  # pyright: ignore[reportAttributeAccessIssue]

from ..errors import InputError
from ..skeleton.skeletal_mesh import face_edges
from .options import AXES
from .surface import components

SAMPLES = 4000  # the surface is compared with its mirror image on at most this many vertices
EXTREMITIES = 8  # geodesic extremities sought for the feet
TOUCH = 0.08  # an extremity this fraction of the extent above the lowest point touches the ground
SOLE = 0.02  # the surface this fraction of the extent above the lowest point lies on the ground
SOLE_LEAD = 1.5  # soles this many times the surface on any other side's lowest plane say down alone
MIRROR_TIE = 0.001  # mirror errors (fractions of the diagonal) closer than this are a tie
CENTERED = 0.01  # a mirror plane this fraction of the diagonal from the origin is taken to be the origin's
FLAT = 0.01  # an axis along which the shape spans less than this fraction of the diagonal is not left-right
LEAN_TIE = 0.01  # feet or bulk leaning less than this fraction of the diagonal say nothing
FOOT = 0.05  # a silhouette's extremity touches the ground where its surface within this fraction of the diagonal does
OUTLINE_MIRROR = 0.005  # a flat shape whose outline mirrors this closely (of the diagonal) faces the viewer
LEG_BAND = (0.05, 0.25)  # a silhouette's legs: its surface this band of heights (of the height) above the ground
PIECE = 0.05  # a piece of that band with more than this share of its vertices counts (a leg, not a claw's tip)
LEG_TIE = 0.1  # stances whose legs span widths closer than this (fractions of the width across) are a tie
MIRROR_LEAD = 1.3  # a mirror plane this many times closer than any other is the left-right one, else the toes say
FOOT_TOP = 0.06  # a foot: the surface of a leg's end up to this fraction of the height
ANKLE_TOP = 0.1  # a leg's end: its foot and its ankle, the surface up to this fraction of the height


@dataclass(frozen=True)
class Frame:
    """The character's frame in the mesh's coordinates: ``rotation`` ``(3, 3)`` whose rows are
    its left, back and up unit vectors, and ``center`` ``(3,)`` a point of its mirror plane.
    ``canonical(p) = (p - center) @ rotation.T``; units are the mesh's."""

    rotation: np.ndarray
    center: np.ndarray

    @property
    def up(self) -> np.ndarray:
        """``(3,)`` the character's up, a unit vector in the mesh's coordinates."""
        return self.rotation[2]

    @property
    def forward(self) -> np.ndarray:
        """``(3,)`` the way the character faces, a unit vector in the mesh's coordinates."""
        return -self.rotation[1]

    def canonical(self, points: np.ndarray) -> np.ndarray:
        """Points ``(N, 3)`` of the mesh in the canonical frame (up +Z, facing -Y)."""
        return (np.asarray(points, dtype=np.float64) - self.center) @ self.rotation.T

    def directions_back(self, vectors: np.ndarray) -> np.ndarray:
        """Directions ``(N, 3)`` of the canonical frame in the mesh's coordinates."""
        return np.asarray(vectors, dtype=np.float64) @ self.rotation

    def points_back(self, points: np.ndarray) -> np.ndarray:
        """Points ``(N, 3)`` of the canonical frame in the mesh's coordinates."""
        return self.directions_back(points) + self.center


def axis_vector(name: str) -> np.ndarray:
    """``(3,)`` the unit vector of ``"+X"`` ... ``"-Z"``; ``InputError`` for another name."""
    if name not in AXES:
        raise InputError(f"an axis must be one of {', '.join(AXES)}, got {name!r}")
    out = np.zeros(3)
    out["XYZ".index(name[1])] = 1.0 if name[0] == "+" else -1.0
    return out


def axis_name(vector: np.ndarray) -> str:
    """The name (``"+X"`` ... ``"-Z"``) of the axis nearest ``vector`` ``(3,)``."""
    k = int(np.abs(vector).argmax())
    return ("+" if vector[k] >= 0 else "-") + "XYZ"[k]


def character_frame(vertices: np.ndarray, faces: np.ndarray, up: str = "auto", forward: str = "auto") -> Frame:
    """The frame of the character of mesh ``vertices`` ``(V, 3)``, ``faces`` ``(F, 3)``:
    ``up`` and ``forward`` are ``"auto"`` (found from the shape) or an axis (``"+X"`` ...).

    Raises:
        InputError: ``up`` and ``forward`` are the same axis or opposite ones.
    """
    v = np.asarray(vertices, dtype=np.float64)
    lo, hi = v.min(0), v.max(0)
    diag = float(np.linalg.norm(hi - lo)) or 1.0
    center = np.zeros(3)
    if up != "auto" and forward != "auto":
        u, fw = axis_vector(up), axis_vector(forward)
        if abs(float(u @ fw)) > 0.5:
            raise InputError(f"up {up} and forward {forward} must be perpendicular axes")
    else:
        u, fw = _found(v, np.asarray(faces, dtype=np.int64), diag, up, forward)
    back = -fw
    left = np.cross(back, u)
    rotation = np.array([left, back, u])
    k = int(np.abs(left).argmax())
    mid = 0.5 * (lo[k] + hi[k])  # the mirror plane through the middle of the left-right extent,
    center[k] = mid if abs(mid) > CENTERED * diag else 0.0  # or the origin's, as it was modelled
    return Frame(rotation, center)


def _found(v: np.ndarray, f: np.ndarray, diag: float, up: str, forward: str) -> tuple[np.ndarray, np.ndarray]:
    """Up and forward ``(3,)`` each, found where ``"auto"``, the other kept where given."""
    given_up = None if up == "auto" else axis_vector(up)
    given_fw = None if forward == "auto" else axis_vector(forward)
    if given_up is not None:
        lr_candidates = [k for k in range(3) if abs(given_up[k]) < 0.5]
    elif given_fw is not None:
        lr_candidates = [k for k in range(3) if abs(given_fw[k]) < 0.5]
    else:
        lr_candidates = [0, 1, 2]
    flat = [k for k in lr_candidates if np.ptp(v[:, k]) <= FLAT * diag]
    thick = [k for k in lr_candidates if k not in flat]
    drawn = bool(flat and thick)  # a silhouette's feet are its toes' soles: they touch, their tips need not
    if given_up is None and not drawn and (soles := _soles_down(v, lr_candidates)) is not None:
        given_up = -soles  # flat soles on one plane: a stride's, whose lifted foot leaves one foot touching
        lr_candidates = [k for k in lr_candidates if abs(given_up[k]) < 0.5]
        thick = [k for k in thick if k in lr_candidates]
    _, regions = _extremity_regions(v, f, EXTREMITIES, FOOT * diag if drawn else 0.0)
    lr, strong = _mirror_axis(v, diag, thick or lr_candidates)
    if drawn and given_up is None:  # a silhouette: seen from the side unless its outline mirrors
        outline = v[_boundary(f)]
        if len(outline) < 3 or _mirror_error(outline, v, diag, lr) > OUTLINE_MIRROR:
            lr = flat[0]
    if given_up is None:
        rest = [k for k in range(3) if k != lr and (given_fw is None or abs(given_fw[k]) < 0.5)]
        if drawn:  # a silhouette's stance is in its plane: a flat axis is no stance, nor its depth
            rest = [k for k in rest if k not in flat] or rest
        stance = _legs_down(v, f, rest) if drawn and len(rest) > 1 else None
        if stance is not None:
            u = -stance
        else:
            if drawn:  # no legs to tell: a silhouette stands as drawn
                rest = [k for k in rest if k == (1 if flat[0] == 2 else 2)] or rest
            u = _down(v, regions, rest, drawn) * -1.0
    else:
        u = given_up
    if given_fw is None:
        toes = _toes(v, f, u) if not drawn else np.zeros(3)
        level = [k for k in range(3) if abs(u[k]) < 0.5]
        if not strong and len(level) == 2 and float(np.abs(toes[level]).max()) >= LEAN_TIE * diag:
            lr = next(k for k in level if k != level[int(np.abs(toes[level]).argmax())])  # a poor mirror: the toes
        k = next(k for k in range(3) if k != lr and abs(u[k]) < 0.5)
        fw = np.zeros(3)
        fw[k] = _facing(v, u, k, diag, toes)
    else:
        fw = given_fw
    return u, fw


def geodesic_extremities(v: np.ndarray, f: np.ndarray, count: int) -> np.ndarray:
    """``(count, 3)`` (fewer for a small mesh): farthest-point samples of the distance along the
    mesh's edges, from the vertex nearest the centroid."""
    return v[_extremity_regions(v, f, count, 0.0)[0]]


def _extremity_regions(v: np.ndarray, f: np.ndarray, count: int, radius: float) -> tuple[list[int], list[np.ndarray]]:
    """The vertex indices of ``count`` geodesic extremities (farthest-point samples of the
    distance along the mesh's edges, from the vertex nearest the centroid), and for each the
    vertices within ``radius`` of it along the surface (a toe's sole, not only its tip)."""
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    w = np.linalg.norm(v[e[:, 0]] - v[e[:, 1]], axis=1) + 1e-12
    g = coo_matrix((w, (e[:, 0], e[:, 1])), shape=(len(v), len(v))).tocsr()
    start = int(np.linalg.norm(v - v.mean(0), axis=1).argmin())
    nearest = dijkstra(g, directed=False, indices=start)
    picks, regions = [], []
    for _ in range(min(count, len(v))):
        k = int(np.argmax(np.where(np.isfinite(nearest), nearest, -1.0)))
        picks.append(k)
        d = dijkstra(g, directed=False, indices=k)
        regions.append(np.flatnonzero(d <= radius))
        nearest = np.minimum(nearest, d)
    return picks, regions


def _boundary(f: np.ndarray) -> np.ndarray:
    """The vertex indices on the mesh's open edges (edges of one triangle only)."""
    e = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    edges, count = np.unique(e, axis=0, return_counts=True)
    return np.unique(edges[count == 1])


def _mirror_error(pts: np.ndarray, v: np.ndarray, diag: float, k: int) -> float:
    """The mean distance (a fraction of ``diag``) from ``pts`` ``(N, 3)`` mirrored across the
    middle of ``v``'s extent along axis ``k`` to the nearest of ``pts``."""
    pts = pts[:: max(1, len(pts) // SAMPLES)]
    mid = 0.5 * (v[:, k].min() + v[:, k].max())
    m = pts.copy()
    m[:, k] = 2 * mid - m[:, k]
    return float(cKDTree(pts).query(m)[0].mean()) / diag


def _mirror_axis(v: np.ndarray, diag: float, candidates: list[int]) -> tuple[int, bool]:
    """Of ``candidates`` (axis indices), the normal of the best mirror plane (through the middle
    of the extent); X, then Y, on a near tie. And whether it is strong: its error MIRROR_LEAD
    times below every other's (a stride, arms swung or a turned torso leave several poor ones)."""
    errors = [_mirror_error(v, v, diag, k) for k in candidates]
    best = min(errors)
    k = next(k for k, e in zip(candidates, errors) if e <= best + MIRROR_TIE)
    others = [e for j, e in zip(candidates, errors) if j != k]
    return k, not others or min(others) > MIRROR_LEAD * best


def _down(v: np.ndarray, regions: list[np.ndarray], axes: list[int], drawn: bool = False) -> np.ndarray:
    """``(3,)`` down among the signed ``axes``: the most extremities (``regions``: each one's
    vertex indices) touching the lowest plane, then the most surface on it (for a ``drawn``
    silhouette, which has no soles: the bulk highest above it, carried on thin legs); -Z, then
    the first candidate, on a tie."""
    best, best_score = None, None
    order = sorted(((k, s) for k in axes for s in (-1.0, 1.0)), key=lambda ks: (ks[0] != 2, ks[1] != -1.0))
    for k, s in order:
        h = s * v[:, k]  # depth below, the ground at its most
        ground, extent = float(h.max()), float(np.ptp(h)) or 1.0
        lowest = np.array([h[r].max() for r in regions])
        touching = int((ground - lowest < TOUCH * extent).sum())
        touching = touching if touching >= 2 else 0  # one extremity on a plane is no stance
        if drawn:
            sole = float(ground - h.mean()) / extent
        else:
            sole = float((ground - h < SOLE * extent).mean())
        score = (touching, round(sole, 3))
        if best_score is None or score > best_score:
            best, best_score = (k, s), score
    assert best is not None
    out = np.zeros(3)
    out[best[0]] = best[1]
    return out


def _soles_down(v: np.ndarray, axes: list[int]) -> np.ndarray | None:
    """``(3,)`` down among the signed ``axes`` where the surface lying on the lowest plane (SOLE
    of the extent above it) is more than SOLE_LEAD times that on any other side (a standing
    figure's flat soles, however many feet touch), else None."""
    share = sorted(
        (float((h.max() - h < SOLE * (float(np.ptp(h)) or 1.0)).mean()), k, s)
        for k in axes
        for s in (-1.0, 1.0)
        for h in (s * v[:, k],)
    )
    if len(share) < 2 or share[-1][0] <= SOLE_LEAD * share[-2][0]:
        return None
    out = np.zeros(3)
    out[share[-1][1]] = share[-1][2]
    return out


def _legs_down(v: np.ndarray, f: np.ndarray, axes: list[int]) -> np.ndarray | None:
    """``(3,)`` down for a silhouette seen from the side, whose two in-plane ``axes`` could
    each be its height: the signed axis above whose lowest point the surface (the band LEG_BAND
    of the height above it) parts into two or more pieces (legs standing apart) spanning the
    least of the width across; None when no side stands on legs or two sides tie within
    LEG_TIE. A long, low quadruped drawn head-down or tail-down has one piece there (the head,
    the tail), lying on its back a wide one: the same stance whichever way it was drawn."""
    best: list[tuple[float, int, float]] = []
    for k in axes:
        across = next(j for j in axes if j != k)
        width = float(np.ptp(v[:, across])) or 1.0
        for s in (-1.0, 1.0):
            pieces, spans = _band_pieces(v, f, s * v[:, k], v[:, across])
            if pieces >= 2:
                best.append((spans / width, k, s))
    if not best:
        return None
    best.sort()
    if len(best) > 1 and best[1][0] - best[0][0] < LEG_TIE:
        return None
    out = np.zeros(3)
    out[best[0][1]] = best[0][2]
    return out


def _pieces(f: np.ndarray, inside: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The triangles ``(T, 3)`` of ``f`` ``(F, 3)`` with every corner ``inside`` ``(V,)`` bool
    (a band of heights), and each vertex's piece ``(V,)`` int over their edges (a vertex in none
    is a piece of its own): the legs' pieces that the stance and the facing read."""
    tri = f[inside[f].all(1)]
    return tri, components(len(inside), face_edges(tri))


def _band_pieces(v: np.ndarray, f: np.ndarray, depth: np.ndarray, across: np.ndarray) -> tuple[int, float]:
    """The pieces of the surface (triangles with every corner in the band LEG_BAND of the
    height above the lowest point, ``depth`` ``(V,)`` growing downward) of more than PIECE of
    the band's vertices: how many, and the sum of their spans of ``across`` ``(V,)``."""
    h = depth.max() - depth
    height = float(h.max()) or 1.0
    inside = (h >= LEG_BAND[0] * height) & (h <= LEG_BAND[1] * height)
    tri, label = _pieces(f, inside)
    if len(tri) == 0:
        return 0, 0.0
    used = np.unique(tri)
    ids, counts = np.unique(label[used], return_counts=True)
    big = ids[counts > PIECE * len(used)]
    lab = label[used]
    span = sum(float(np.ptp(across[used[lab == b]])) for b in big)
    return len(big), span


def _toes(v: np.ndarray, f: np.ndarray, up: np.ndarray) -> np.ndarray:
    """``(3,)`` where the feet on the ground point, level (perpendicular to ``up``), in the mesh's
    units: summed over the legs' ends (the pieces of the surface below ANKLE_TOP of the height)
    that touch the ground (SOLE of the height), each foot's surface (below FOOT_TOP) less its
    ankle's (above it): the foot reaches ahead of the leg (the toes), little behind (the heel).
    Foot by foot, so that a stride's legs apart front-back, the planted one ahead or behind, do
    not lean it."""
    h = v @ up
    h = h - h.min()
    height = float(h.max()) or 1.0
    tri, label = _pieces(f, h < ANKLE_TOP * height)
    if len(tri) == 0:
        return np.zeros(3)
    count = int(label.max()) + 1
    used = np.zeros(len(v), dtype=bool)
    used[tri.ravel()] = True
    touching = np.bincount(label[used & (h < SOLE * height)], minlength=count) > 0
    foot, ankle = used & (h < FOOT_TOP * height), used & (h >= FOOT_TOP * height)
    n_foot, n_ankle = np.bincount(label[foot], minlength=count), np.bincount(label[ankle], minlength=count)
    keep = touching & (n_foot > 0) & (n_ankle > 0)
    sums = [np.bincount(label[m], weights=v[m, j], minlength=count) for m in (foot, ankle) for j in range(3)]
    at_foot = np.stack(sums[:3], 1)[keep] / n_foot[keep, None]
    at_ankle = np.stack(sums[3:], 1)[keep] / n_ankle[keep, None]
    d = (at_foot - at_ankle).sum(0)
    return d - (d @ up) * up


def _facing(v: np.ndarray, up: np.ndarray, k: int, diag: float, toes: np.ndarray) -> float:
    """The sign (+1 or -1) of axis ``k`` that the character faces: where its ``toes`` ``(3,)``
    point (``_toes``; zero for a drawn silhouette, whose raised toes leave only its heels on the
    ground), else where its upper bulk leans; -1 for Y (+1 for another axis) when neither says."""
    h = v @ up
    h = h - h.min()
    height = float(h.max()) or 1.0
    lean = float(toes[k])
    if abs(lean) < LEAN_TIE * diag:
        upper = h > 0.5 * height
        mid = 0.5 * (v[:, k].min() + v[:, k].max())
        lean = float(v[upper, k].mean() - mid) if upper.any() else 0.0
    if abs(lean) < LEAN_TIE * diag:
        return -1.0 if k == 1 else 1.0
    return 1.0 if lean > 0 else -1.0
