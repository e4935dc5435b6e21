"""Inner surfaces of overlapping parts: the samples of one closed part that lie inside another.

Game and CAD models are often assemblies of closed parts that overlap: a limb pushed into the
torso, eyeballs inside the head, kitbashed pieces. Each part is closed on its own, and the
stretches of its surface inside another part are inside the solid. Sampled as surface, they
stop the medial balls there and fill the skeleton with small spheres and triangles (a stick
figure of five capsules and a sphere, overlapping at the joints: 147 triangles and 19 % curve
edges, against 3 and 92 % for the same figure as one union). ``inner_samples`` finds them: a
sample is inside another part where the winding number of the other closed parts' samples (the
dipole sum of Barill et al. 2018) exceeds 0.5. Open parts (a cloth, hair cards, a CAD export's
wall between two bodies) have no inside of their own, but their samples inside a closed part
are left out too: a box with one square face across its middle had its skeleton split in two
cells by it (median radius 0.164 -> 0.113).
"""

from __future__ import annotations

import numpy as np

from .face_orientation import side_counts, side_groups, welded_corners

SOURCES = 2000  # samples of the closed parts, at most (a stride), whose dipoles give the winding number
QUERY_CHUNK = 256  # samples per block of the winding-number sum
SOFTENING = 0.5  # of the sources' spacing (the square root of the area each stands for): the dipoles' core
MAX_BOXES = 256  # closed parts, at most, whose bounding boxes select the samples to test


def face_parts(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """The part ``(F,)`` int64 of each face of a triangle mesh ``(V, 3)``, ``(F, 3)``: faces joined
    by shared corners (a triangle soup's welded by position), numbered from 0."""
    from scipy.sparse.csgraph import connected_components

    corner = welded_corners(vertices, faces)
    nv = max(len(vertices), int(corner.max(initial=-1)) + 1)
    _, label = connected_components(side_counts(corner, nv), directed=True, connection="weak")
    used = np.zeros(nv, dtype=np.int64)
    used[label[corner[:, 0]]] = 1
    return (np.cumsum(used) - 1)[label[corner[:, 0]]]  # numbered from 0 (vertices in no face take no number)


def part_kinds(vertices: np.ndarray, faces: np.ndarray, part: np.ndarray) -> np.ndarray:
    """``(parts,)`` int8 per part of a mesh (``face_parts``): 1 for a solid (closed: each of its
    edges a side of exactly two of its faces; its signed volume positive), -1 for a cavity's wall
    (closed, wound inwards), 0 for an open part."""
    f = np.asarray(faces, np.int64).reshape(-1, 3)
    corner = welded_corners(vertices, f)
    nv = max(len(vertices), int(corner.max(initial=-1)) + 1)
    parts = int(part.max(initial=-1)) + 1
    _, order, _, count = side_groups(corner, nv)
    faces_on_edge = np.empty(len(order), np.int64)
    faces_on_edge[order] = np.repeat(count, count)  # each side's edge: how many sides it has
    open_face = (faces_on_edge != 2).reshape(-1, 3).any(1)
    closed = np.bincount(part, weights=open_face, minlength=parts) == 0
    v = np.asarray(vertices, np.float64)
    volume = np.bincount(part, weights=np.linalg.det(v[f]) / 6, minlength=parts)
    return np.where(closed, np.sign(volume), 0).astype(np.int8)


def inner_samples(
    points: np.ndarray, normals: np.ndarray, part: np.ndarray, kind: np.ndarray, area: float
) -> np.ndarray:
    """``(N,)`` bool: the surface samples ``(N, 3)`` (unit ``normals`` ``(N, 3)``, and the
    ``part`` ``(N,)`` of the face each lies on; area-weighted samples of a mesh of ``area``) on a
    solid or an open part that lie inside another part. ``kind`` ``(parts,)``: 1 for a solid part (closed,
    wound outwards), -1 for a cavity's wall (closed, wound inwards), 0 for an open part. The
    winding number at a sample is summed over up to ``SOURCES`` samples of the closed parts other
    than its own, each standing for an equal share of their area, the dipoles softened to a core
    of ``SOFTENING`` source spacings; only samples inside another closed part's bounding box are
    tested (all, above ``MAX_BOXES`` parts). A part inside a cavity (a rattle's ball) is not
    inner: the cavity's wall, wound inwards, cancels the shell around it."""
    p, n = np.asarray(points, np.float64), np.asarray(normals, np.float64)
    sign = np.asarray(kind, np.int8)[part]
    inner = np.zeros(len(p), dtype=bool)
    owners, at = np.unique(part[sign != 0], return_inverse=True)
    if not (sign > 0).any() or (len(owners) < 2 and (sign != 0).all()):
        return inner  # nothing closed and solid to be inside of, or one closed part alone
    tested = np.flatnonzero(sign >= 0)
    if len(owners) <= MAX_BOXES:  # a sample is tested where it lies in another closed part's box
        on = np.flatnonzero(sign != 0)
        lo, hi = np.full((len(owners), 3), np.inf), np.full((len(owners), 3), -np.inf)
        np.minimum.at(lo, at, p[on])
        np.maximum.at(hi, at, p[on])
        q = p[tested]
        boxed = ((q[:, None] >= lo[None]) & (q[:, None] <= hi[None])).all(2) & (part[tested][:, None] != owners[None])
        tested = tested[boxed.any(1)]
    src = np.flatnonzero(sign != 0)
    src = src[:: -(-len(src) // SOURCES)]
    share = area * (sign != 0).mean() / len(src)  # the area each source stands for
    s, sn, sp = p[src], n[src], part[src]
    for start in range(0, len(tested), QUERY_CHUNK):
        q = tested[start : start + QUERY_CHUNK]
        d = s[None] - p[q][:, None]  # (Q, S, 3)
        r2 = np.maximum((d * d).sum(-1), SOFTENING**2 * share)  # a coincident surface's nearest sources add noise
        dipole = (d * sn[None]).sum(-1) / (r2 * np.sqrt(r2))
        dipole[part[q][:, None] == sp[None]] = 0  # its own part's samples: it lies on that surface
        inner[q] = share / (4 * np.pi) * dipole.sum(1) > 0.5
    return inner
