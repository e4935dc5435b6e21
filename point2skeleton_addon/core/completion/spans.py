"""A curve of the skeleton continued across a hole: its two stumps joined by spheres.

A hole through a thin part (a lamp's pole, a chair's column, a leg) takes the whole section of
the part with it. No mirror image fills it where the hole lies on the mirror plane, and no
bridge along the surface crosses it, since its rim is a thin part's edge. The skeleton shows
it anyway: the part's curve stops on each side of the hole, in two *stumps* that point at each
other across it, each ending at the rim of the hole. The part goes on between them, as the
network's volume prior and the envelope of the spheres close it (Point2Skeleton's shape
in-painting): ``span_gaps`` joins the two ends by spheres every ``STEP`` of the smaller radius
along the straight segment between them, their radii interpolated from the ends', and links
them into a chain.

Two curve ends are joined where:

- each points at the other (its way out of the curve, from the sphere before it, within
  ``FACING`` of the segment between them), and they are no farther apart than ``WIDEST`` of
  the diagonal;
- the segment runs through a gap: its middle is farther from every surface sample than the
  gap's reach and the mean of the two radii, and outside the surface (``OrientedCloud.inside``:
  seen through the hole). A curve broken inside a thick part (a fuselage's axis in pieces, the
  spheres in a mug's body) runs under the part's surface, hidden inside it; across a hole the
  part's surface is missing around the segment.
- each end is open (``_capped``): no sample lies ahead of it near its axis. A closed end (a
  leg's foot, the tip of a trigger guard) is capped there; a part cut by a hole has lost its
  section, its rim lies about a radius off the axis.

Spans are made only with Fill Missing, where the input is taken to be a partial scan.
"""

from __future__ import annotations

import warnings

import numpy as np

from ..surface.cloud import OrientedCloud
from .complete import GAP, GAP_DIAG, PartialInputWarning

FACING = 0.85  # cosine: each end's way out of its curve within this of the segment to the other end
WIDEST = 0.35  # of the diagonal: farther ends are not joined
STEP = 0.5  # of the smaller end radius: the spacing of the spheres along a span (at least a point spacing)
END_REACH = 2.0  # point spacings beyond an end's radius within which the samples ahead of it are read
END_NEAREST = 48  # nearest samples of an end's center read
CAP_AXIS = 0.5  # of an end's radius (or of a spacing, if more): a sample ahead this near its axis caps it


def curve_ends(count: int, edges: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The ends of the skeleton's curves: the spheres ``(K,)`` of ``count`` linked by one edge of
    ``edges`` ``(E, 2)`` and in no triangle of ``faces`` ``(F, 3)``, and the sphere ``(K,)``
    each is linked to."""
    e = np.asarray(edges, np.int64).reshape(-1, 2)
    degree = np.bincount(e.ravel(), minlength=count)
    in_face = np.zeros(count, dtype=bool)
    in_face[np.asarray(faces, np.int64).ravel()] = True
    end = (degree == 1) & ~in_face
    first = end[e[:, 0]]
    second = end[e[:, 1]]
    ends = np.concatenate([e[first, 0], e[second, 1]])
    before = np.concatenate([e[first, 1], e[second, 0]])
    order = np.argsort(ends, kind="stable")
    return ends[order], before[order]


def _capped(x: np.ndarray, radius: np.ndarray, onward: np.ndarray, cloud: OrientedCloud, tree) -> np.ndarray:
    """``(K,)`` bool: whether the curve ends ``x`` ``(K, 3)`` of ``radius`` ``(K,)`` are closed
    ahead, along ``onward`` ``(K, 3)`` (unit): a sample (of their ``END_NEAREST`` nearest,
    searched by ``tree``) lies ahead of the center within the sphere grown by ``END_REACH``
    spacings and within ``CAP_AXIS`` of the radius (or of a spacing, if more) of the axis: the
    apex of a closed end's cap. A part cut by a hole has lost its section there; its rim lies
    about a radius off the axis."""
    k = min(END_NEAREST, len(cloud.points))
    dist, j = tree.query(x, k=k)
    dist, j = np.asarray(dist).reshape(len(x), k), np.asarray(j).reshape(len(x), k)
    rel = cloud.points[j] - x[:, None]
    ahead = (rel * onward[:, None]).sum(-1)
    lateral = np.linalg.norm(rel - ahead[..., None] * onward[:, None], axis=-1)
    axis = CAP_AXIS * np.maximum(radius, cloud.spacing)
    return ((ahead > 0) & (dist < (radius + END_REACH * cloud.spacing)[:, None]) & (lateral < axis[:, None])).any(1)


def span_gaps(
    centers: np.ndarray,
    radii: np.ndarray,
    edges: np.ndarray,
    faces: np.ndarray,
    cloud: OrientedCloud,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The skeleton with its curves continued across the holes they stop at (the module's
    docstring): the centers ``(N', 3)`` and radii ``(N',)`` with the spans' spheres appended,
    and the edges ``(E', 2)`` with their chains; the triangles are unchanged.

    ``centers`` ``(N, 3)``, ``radii`` ``(N,)``, ``edges`` ``(E, 2)``, ``faces`` ``(F, 3)``: the
    skeleton in the cloud's frame; ``cloud``: the surface samples (completed where they were),
    farther than ``complete.GAP`` spacings (and ``complete.GAP_DIAG`` diagonals) from all of
    which a place is in a gap. Nothing changes where no two curve ends qualify; otherwise warns
    ``PartialInputWarning``, saying how many were joined."""
    from scipy.spatial import cKDTree  # pyright: ignore[reportAttributeAccessIssue]

    c, r = np.asarray(centers, np.float64), np.asarray(radii, np.float64)
    e = np.asarray(edges, np.int64).reshape(-1, 2)
    unchanged = c, r, e
    reach = max(GAP * cloud.spacing, GAP_DIAG * cloud.diag)
    ends, before = curve_ends(len(c), e, faces)
    if len(ends) < 2:
        return unchanged
    out = c[ends] - c[before]
    out /= np.maximum(np.linalg.norm(out, axis=1, keepdims=True), 1e-30)
    pairs = cKDTree(c[ends]).query_pairs(WIDEST * cloud.diag, output_type="ndarray")
    if not len(pairs):
        return unchanged
    a, b = pairs[:, 0], pairs[:, 1]
    chord = c[ends[b]] - c[ends[a]]
    length = np.linalg.norm(chord, axis=1)
    along = chord / np.maximum(length, 1e-30)[:, None]
    ok = ((out[a] * along).sum(1) > FACING) & ((out[b] * -along).sum(1) > FACING)
    ok &= length > r[ends[a]] + r[ends[b]]  # the spheres leave a gap between them
    middle = (c[ends[a]] + c[ends[b]]) / 2
    tree = cloud.neighbours.tree if cloud.neighbours is not None else cKDTree(cloud.points)
    clear = reach + (r[ends[a]] + r[ends[b]]) / 2  # beyond the part's own surface about the segment, and in a gap
    ok[ok] = np.asarray(tree.query(middle[ok])[0]) > clear[ok]
    ok[ok] = ~cloud.inside(middle[ok])  # in sight through the hole, not hidden inside a part
    if not ok.any():
        return unchanged
    a, b, along, length = a[ok], b[ok], along[ok], length[ok]
    both = np.concatenate([ends[a], ends[b]])
    ok = ~_capped(c[both], r[both], np.concatenate([along, -along]), cloud, tree).reshape(2, -1).any(0)
    if not ok.any():
        return unchanged
    a, b, length = a[ok], b[ok], length[ok]
    shortest = np.full(len(ends), np.inf)  # each end joined once, by its shortest span
    np.minimum.at(shortest, a, length)
    np.minimum.at(shortest, b, length)
    keep = (length <= shortest[a]) & (length <= shortest[b])
    a, b, length = a[keep], b[keep], length[keep]
    ia, ib = ends[a], ends[b]
    step = np.maximum(STEP * np.minimum(r[ia], r[ib]), cloud.spacing)
    inner = np.maximum(np.ceil(length / step).astype(np.int64) - 1, 1)  # new spheres of each span
    span = np.repeat(np.arange(len(ia)), inner)
    k = np.arange(len(span)) - np.repeat(np.cumsum(inner) - inner, inner) + 1
    t = (k / (inner[span] + 1))[:, None]
    new_c = (1 - t) * c[ia][span] + t * c[ib][span]
    new_r = (1 - t[:, 0]) * r[ia][span] + t[:, 0] * r[ib][span]
    warnings.warn(
        f"the input is open or partial: {len(ia)} part{'s' if len(ia) > 1 else ''} of the skeleton stopped at a hole "
        "and went on across it (the curve continued from both sides)",
        PartialInputWarning,
        stacklevel=3,
    )
    index = len(c) + np.arange(len(span))
    start = np.cumsum(inner) - inner  # each span's first new sphere, among the new ones
    prev = np.where(k == 1, ia[span], index - 1)
    chain = np.stack([prev, index], axis=1)
    last = np.stack([len(c) + start + inner - 1, ib], axis=1)
    return np.vstack([c, new_c]), np.concatenate([r, new_r]), np.vstack([e, chain, last])
