"""Bones along the chains: polylines through the ring centroids, joints that follow them most
closely (a dynamic programme over the polyline's points), rolls, and the names of
``names``."""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from ..geometry.measure import point_segment_distance
from .chains import Chain
from .layout import Bones
from .names import bone_names
from .options import RigOptions
from .reeb import Reeb
from .shoulders import Shoulder

ROOT_AXIS = 3  # a limb's axis at its root: from its first ring to this one
ROOT_REACH = 2.0  # a limb's root is sought back along that axis over this many of its radii there
PRIOR = 0.01  # how strongly a limb's bones keep the body's proportions (against following its line's turns)
# The share of each part in a limb's length (a human's: Rigify's metarig), for joints where the limb is straight.
PROPORTION = {"shoulder": 0.18, "upper_arm": 0.26, "forearm": 0.26, "hand": 0.20}
PROPORTION |= {"thigh": 0.47, "shin": 0.45, "foot": 0.15, "toe": 0.09}
PARTS = {"arm": ("shoulder", "upper_arm", "forearm", "hand"), "leg": ("thigh", "shin", "foot", "toe")}


def _polyline(reeb: Reeb, chain: Chain, start: np.ndarray | None = None) -> np.ndarray:
    """``(P, 3)``: the chain's ring centroids (after ``start`` ``(3,)`` where given), lightly
    smoothed, on to its tip, four points per segment."""
    pts = reeb.pos[chain.nodes]
    if len(pts) >= 3:  # light smoothing of the ring centroids, ends kept
        pts = pts.copy()
        pts[1:-1] = 0.25 * reeb.pos[chain.nodes[:-2]] + 0.5 * pts[1:-1] + 0.25 * reeb.pos[chain.nodes[2:]]
    if start is not None:
        pts = np.vstack([start[None], pts])
    if np.linalg.norm(chain.tip - pts[-1]) > 1e-9:
        pts = np.vstack([pts, chain.tip[None]])
    # Four points per segment, so that joints can fall between ring centroids.
    t = np.linspace(0, len(pts) - 1, 4 * (len(pts) - 1) + 1)
    k = np.minimum(t.astype(int), len(pts) - 2)
    return pts[k] + (t - k)[:, None] * (pts[k + 1] - pts[k]) if len(pts) > 1 else pts


def _arc(line: np.ndarray) -> np.ndarray:
    """``(P,)`` arc length along polyline ``line`` ``(P, 3)`` at each of its points."""
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(line, axis=0), axis=1))])


def _project(points: np.ndarray, line: np.ndarray) -> np.ndarray:
    """Arc positions ``(P,)`` along polyline ``line`` of the closest points to ``points``."""
    if len(line) < 2:
        return np.zeros(len(points))
    d, t = point_segment_distance(points, line[:-1], line[1:])
    k = d.argmin(1)
    cum = _arc(line)
    return cum[k] + t[np.arange(len(points)), k] * (cum[k + 1] - cum[k])


def _segment_costs(points: np.ndarray) -> np.ndarray:
    """``(P, P)``: for each index pair a < b, the squared distances of the points between them to
    the segment from ``points[a]`` to ``points[b]``, summed (inf for b <= a)."""
    n = len(points)
    cost = np.full((n, n), np.inf)
    for a in range(n - 1):
        ab = points[a + 1 :] - points[a]  # (n-a-1, 3): segments a->b
        rel = points[a + 1 :] - points[a]  # the points after a
        l2 = np.maximum((ab * ab).sum(1), 1e-20)
        t = np.clip((rel[None] * ab[:, None]).sum(-1) / l2[:, None], 0, 1)  # (b, point)
        d2 = ((rel[None] - t[..., None] * ab[:, None]) ** 2).sum(-1)
        inside = np.arange(len(ab))[None, :] < np.arange(len(ab))[:, None]  # points strictly before b
        cost[a, a + 1 :] = (d2 * inside).sum(1)
    return cost


def _joints(points: np.ndarray, count: int, min_len: float, parts: tuple[str, ...] = ()) -> list[int]:
    """Indices into polyline ``points`` ``(P, 3)`` of the joints of ``count`` bones (ends
    included) that follow it most closely: the fewest squared deviations, bones no shorter than
    ``min_len`` where the length allows, near-equal lengths where it is straight, or for a
    limb of ``parts`` (``PARTS``) lengths near the body's proportions (``PROPORTION``)."""
    n = len(points)
    count = int(max(1, min(count, n - 1)))
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    total = max(cum[-1], 1e-12)
    count = int(max(1, min(count, total // max(min_len, 1e-12)))) if min_len > 0 else count
    span = cum[None, :] - cum[:, None]  # (a, b) arc length
    deviation = _segment_costs(points)
    shares = _shares(parts, count) if parts else np.full(count, 1.0 / count)
    weight = PRIOR * n / total if parts else 1e-3  # a proportion's pull, per point of the line
    best = np.full((count + 1, n), np.inf)
    back = np.zeros((count + 1, n), dtype=np.int64)
    best[0, 0] = 0.0
    for k in range(1, count + 1):
        cost = deviation + weight * (span - shares[k - 1] * total) ** 2
        cost = np.where(span >= min(min_len, total / count) - 1e-12, cost, np.inf)
        tot = best[k - 1][:, None] + cost  # (a, b)
        back[k] = tot.argmin(0)
        best[k] = tot.min(0)
    if not np.isfinite(best[count, n - 1]):
        return _joints(points, count - 1, min_len, parts) if count > 1 else [0, n - 1]
    cuts = [n - 1]
    for k in range(count, 0, -1):
        cuts.append(int(back[k, cuts[-1]]))
    return cuts[::-1]


def _chain_joints(
    points: np.ndarray, count: int, fixed: list[int], min_len: float, parts: tuple[str, ...] = ()
) -> list[int]:
    """Joints for a chain that must also break at the ``fixed`` indices (where limbs leave it):
    its pieces between them share ``count`` bones by length (at least one each); a limb of
    ``parts`` in one piece keeps the body's proportions where it is straight."""
    keep = []
    for k in sorted(fixed):  # fixed joints closer than min_len to the last kept one are dropped
        if (
            0 < k < len(points) - 1
            and (not keep or np.linalg.norm(points[k] - points[keep[-1]]) >= min_len)
            and np.linalg.norm(points[k] - points[0]) >= 0.5 * min_len
        ):
            keep.append(k)
    if not keep:
        return _joints(points, count, min_len, parts)
    ends = [0, *keep, len(points) - 1]
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    lengths = np.diff(cum[ends])
    share = np.maximum(1, np.round(count * lengths / max(lengths.sum(), 1e-12))).astype(int)
    cuts = [0]
    for (a, b), m in zip(zip(ends[:-1], ends[1:]), share):
        cuts += [a + j for j in _joints(points[a : b + 1], int(m), min_len)[1:]]
    return cuts


def _up_vectors(heads: np.ndarray, tails: np.ndarray) -> np.ndarray:
    """Unit vectors orthogonal to each bone from world Z, or world -Y (forward) for bones
    steeper than 45 degrees: Blender's roll 0 for an upright bone, the same rule on both sides."""
    d = tails - heads
    d = d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-12)
    ref = np.where(np.abs(d[:, 2:3]) > np.sqrt(0.5), [[0.0, -1.0, 0.0]], [[0.0, 0.0, 1.0]])
    up = ref - (ref * d).sum(1, keepdims=True) * d
    return up / np.maximum(np.linalg.norm(up, axis=1, keepdims=True), 1e-12)


def place_bones(
    reeb: Reeb, chains: list[Chain], diag: float, options: RigOptions, shoulders: dict[int, Shoulder] | None = None
) -> tuple[Bones, list]:
    """Bones along each chain, and for each chain the arc positions of its Reeb nodes and of
    its joints ``[((N,), (J,)), ...]``; an arm with a shoulder (``shoulders``: by chain) runs
    from the shoulder bone's start through the shoulder joint. ``InputError`` when the chains
    need more than ``options.max_bones`` bones, one each."""
    shoulders = shoulders or {}
    lines = _chain_lines(reeb, chains, shoulders)
    cuts = _joint_cuts(reeb, chains, lines, options.min_bone_length * diag, options, set(shoulders))
    lines, cuts = _from_the_body(reeb, chains, lines, cuts, shoulders, options.min_bone_length * diag)
    node_s = [_project(reeb.pos[c.nodes], line) for c, line in zip(chains, lines)]
    prefix = "mixamorig:" if options.mixamo_prefix else ""
    chain_names = bone_names(chains, [len(k) - 1 for k in cuts], options.naming, prefix)
    heads, tails, radii, parents, names, chain_ids = [], [], [], [], [], []
    joint_s, first_bone = [], {}
    for ci, (c, line, k) in enumerate(zip(chains, lines, cuts)):
        pts = line[k]
        js = _arc(line)[k]
        joint_s.append(js)
        first_bone[ci] = len(heads)
        parent = -1
        if c.parent >= 0:
            s_at = _project(reeb.pos[[c.attach]], lines[c.parent])[0]
            pj = joint_s[c.parent]
            parent = first_bone[c.parent] + int(np.clip(np.searchsorted(pj, s_at, side="right") - 1, 0, len(pj) - 2))
        r_nodes = reeb.radius[c.nodes]
        r_joint = np.interp(js, node_s[ci], r_nodes) if len(r_nodes) > 1 else np.full(len(js), r_nodes[0])
        for b in range(len(k) - 1):
            heads.append(pts[b])
            tails.append(pts[b + 1])
            radii.append((r_joint[b], r_joint[b + 1]))
            parents.append(parent)
            names.append(chain_names[ci][b])
            chain_ids.append(ci)
            parent = len(heads) - 1
    heads, tails = np.array(heads), np.array(tails)
    bones = Bones(
        heads,
        tails,
        _up_vectors(heads, tails),
        np.array(radii),
        np.array(parents),
        names,
        np.array(chain_ids),
        np.ones(len(heads), dtype=bool),
    )
    return bones, list(zip(node_s, joint_s))


def _chain_lines(reeb: Reeb, chains: list[Chain], shoulders: dict[int, Shoulder]) -> list[np.ndarray]:
    """Each chain's polyline ``(P, 3)`` (an arm's from its shoulder joint); a pair of twins
    follows the longer of its two lines."""
    lines = [_polyline(reeb, c, shoulders[ci].joint if ci in shoulders else None) for ci, c in enumerate(chains)]
    for ci, c in enumerate(chains):
        m = c.mirror if c.twin else -1
        if m > ci and _arc(lines[m])[-1] > _arc(lines[ci])[-1]:
            lines[ci] = lines[m] * [-1.0, 1.0, 1.0]
        elif m > ci:
            lines[m] = lines[ci] * [-1.0, 1.0, 1.0]
    return lines


def _from_the_body(
    reeb: Reeb,
    chains: list[Chain],
    lines: list[np.ndarray],
    cuts: list[list[int]],
    shoulders: dict[int, Shoulder],
    min_len: float,
) -> tuple[list[np.ndarray], list[list[int]]]:
    """The lines and joints with each limb that leaves the spine (not a tail, which starts at
    its rump already) begun where it leaves the body (``_root``): its first bone runs from
    there, its other joints stay; a pair of twins keeps mirrored roots. An arm with a shoulder
    gets a shoulder bone from its start to the shoulder joint, before its other bones (where it
    has more than one and the shoulder bone is ``min_len`` long: ``Chain.shoulder``)."""
    out_lines, out_cuts = list(lines), [list(k) for k in cuts]
    for ci, sh in shoulders.items():  # a one-bone arm runs from the shoulder bone's start
        chains[ci].shoulder = len(cuts[ci]) > 2 and float(np.linalg.norm(sh.joint - sh.start)) >= min_len
        out_lines[ci] = np.vstack([sh.start[None], lines[ci]])
        out_cuts[ci] = [0] + [k + 1 for k in cuts[ci][0 if chains[ci].shoulder else 1 :]]
    starts: dict[int, np.ndarray] = {}
    for ci, c in enumerate(chains):
        if c.parent < 0 or chains[c.parent].role != "spine" or c.role == "tail" or ci in shoulders:
            continue
        m = c.mirror if c.twin else -1
        starts[ci] = starts[m] * [-1.0, 1.0, 1.0] if 0 <= m < ci and m in starts else _root(reeb, c, lines[c.parent])
    for ci, start in starts.items():
        if np.linalg.norm(start - lines[ci][0]) > 1e-9:
            out_lines[ci] = np.vstack([start[None], lines[ci]])
            out_cuts[ci] = [0] + [k + 1 for k in cuts[ci][1:]]
    return out_lines, out_cuts


def _root(reeb: Reeb, chain: Chain, parent_line: np.ndarray) -> np.ndarray:
    """``(3,)``: where a limb leaves the body. Its first ring lies past the junction (where the
    band of ``f`` parts from the body: under a belly, down a thigh), so its axis is followed back
    from there, at most ROOT_REACH of the limb's radius there (its first rings'), toward the
    parent's line ``parent_line`` ``(P, 3)``, to the point nearest it, or the first one radius
    off it (two legs that converge on the spine keep two hips): the hip, the shoulder."""
    first = reeb.pos[chain.nodes[0]]
    ahead = reeb.pos[chain.nodes[min(ROOT_AXIS, len(chain.nodes) - 1)]] if len(chain.nodes) > 1 else chain.tip
    axis = ahead - first
    if np.linalg.norm(axis) < 1e-12 or len(parent_line) < 2:
        return first
    axis, radius = axis / np.linalg.norm(axis), float(np.median(reeb.radius[chain.nodes[: ROOT_AXIS + 1]]))
    back = first - np.linspace(0.0, ROOT_REACH * radius, 17)[:, None] * axis
    d, _ = point_segment_distance(back, parent_line[:-1], parent_line[1:])
    near = d.min(1)
    inside = np.flatnonzero(near <= radius)
    return back[int(inside[0]) if len(inside) else int(near.argmin())]


def _joint_cuts(
    reeb: Reeb, chains: list[Chain], lines: list[np.ndarray], min_len: float, options: RigOptions, shouldered: set[int]
) -> list[list[int]]:
    """Each chain's joints as indices into its line: breaking where other chains leave it, an
    arm's or a leg's where it is straight at the body's proportions (``_proportioned``), the
    wanted bones per chain lowered together until all fit in ``options.max_bones`` (a
    shoulder bone counts one more; ``InputError`` when even one bone per chain does not); a
    pair of twins shares its joints."""
    fixed = []
    for ci, line in enumerate(lines):
        at = [_project(reeb.pos[[o.attach]], line)[0] for o in chains if o.parent == ci]
        cum = _arc(line)
        fixed.append(sorted({int(np.abs(cum - a).argmin()) for a in at}))
    wanted = [options.spine_bones if c.role == "spine" else options.limb_bones for c in chains]
    while True:
        cuts = []
        for ci, c in enumerate(chains):
            if c.twin and 0 <= c.mirror < ci:
                cuts.append(cuts[c.mirror])
            else:
                parts: tuple[str, ...] = ()
                if c.role in PARTS:
                    arm3 = c.role == "arm" and wanted[ci] < len(PARTS["arm"])
                    parts = PARTS[c.role][1:] if ci in shouldered or arm3 else PARTS[c.role]
                cuts.append(_chain_joints(lines[ci], wanted[ci], fixed[ci], min_len, parts))
        total = sum(len(k) - 1 for k in cuts) + sum(len(cuts[ci]) > 2 for ci in shouldered)  # at most
        if total <= options.max_bones or all(w <= 1 for w in wanted):
            break
        wanted = [max(1, w - 1) for w in wanted]
    if total > options.max_bones:
        raise InputError(
            f"the shape has {len(chains)} limbs, which need at least {total} bones: more than "
            f"max_bones={options.max_bones}"
        )
    return cuts


def _shares(parts: tuple[str, ...], count: int) -> np.ndarray:
    """``(count,)``: each bone's share of a limb of ``parts`` (PROPORTION): with fewer bones
    than parts the last takes the rest, with more the last part is split evenly."""
    p = [PROPORTION[x] for x in parts]
    if count <= len(p):
        out = [*p[: count - 1], sum(p[count - 1 :])]
    else:
        extra = count - len(p) + 1
        out = [*p[:-1], *[p[-1] / extra] * extra]
    return np.asarray(out) / sum(out)
