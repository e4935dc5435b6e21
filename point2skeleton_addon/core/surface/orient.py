"""Oriented normals for a bare point cloud (a scan, a Blender point-cloud object, vertices only).

The medial refinement needs outward normals. A cloud without them gets, per point, an unoriented
normal ``u`` and a sign, in three steps:

1. **Axis**: the normal of the local plane (PCA of the ``NEIGHBOURS`` nearest points). Where the
   neighbourhood is no plane, a part thinner than about two point spacings, the axis is the offset
   from the neighbours' centroid instead: across the main direction of a thin tube (the two
   smaller spreads comparable, ``TUBE_RATIO``), or whole where it exceeds ``LAPLACE_OFFSET``
   spacings (a thin plate's rim, a strip a few points wide), unless the neighbourhood is a plane
   (``RIM_PLANAR``). PCA's axis there lies in the surface.
2. **Vote**, in [-1, 1] per point, from two hand-made votes read by a learned one:

   - *visibility*: the points are splatted into depth buffers seen from ``VIEWS`` directions
     spread over the sphere (orthographic, each point a disc of ``SPLAT`` local spacings); a point
     is seen from a direction when nothing lies in front of it there. A scan's points were all
     seen from outside, so the vote is the share of the views within ``VIEW_CONE`` of ``+u`` that
     see the point minus that of the views around ``-u``, relative to the larger of the two (at
     least ``VIS_FLOOR``): a point seen through a narrow opening on one side and from nowhere on
     the other (inside a cup, an engine's intake) votes as firmly as one seen from everywhere,
     while one seen from both sides (an open sheet) stays in doubt. It is the visibility of rays
     leaving the point, for a fixed set of directions, so O(P * VIEWS) rather than O(P^2) per ray;
   - *curvature*: the point's offset from its neighbours' centroid along ``u``. The centroid lies
     behind a convex surface and on the mid-plane of a thin plate sampled on both sides, so the
     offset points outwards in both cases;
   - the *learned vote* (``orient_head``): a small antisymmetric network, trained on the
     training split's normals (``tools/train_orient.py``), reads the point's neighbourhood in
     its frame (each neighbour's distance from the axis and offset along it) with both votes of
     the point and of each neighbour (``head_inputs``), and gives the vote used below, scaled by
     ``HEAD_WEIGHT``. Where the two hand votes disagree or are weak (thin parts a point or two
     across, where the views see both sides and the offset is small) it reads which layer a
     point is on from its neighbours: on the validation split its sign is right for 97.8 % of
     the points whose axis is good, the hand votes' sum for 97.1 %.

   (The network's spheres, as a third vote, did not help: the direction from the sphere whose
   surface is nearest agrees with the data on only 82 % of the validation points whose axis is
   good, and any weight for it lowered the share oriented right.)
3. **Consistency**: the weighted vote is spread over the neighbour graph by a signed harmonic
   solve (a sparse linear system): neighbours on one sheet (their offset along the mean of their
   axes below ``SAME_SHEET`` spacings, so the two layers of a thin plate are not joined) should
   carry the same sign up to the sign of ``u_i . u_j`` (a scan's scattered points, before and
   after their projection, within ``SCATTERED_SHEET``); each point is held to its own vote by its
   strength. Weak or contradictory votes take the sign of their confident neighbours; a point's
   sign is that of the solved field plus ``OWN_VOTE`` times its own vote, so that a strong vote
   is not overruled by a weakly held field.

The confidence of a point is the strength of its own vote for the sign it got (0 where its votes
were overruled). Measured on the validation split (``docs/quality.md``, "Orientation of bare
clouds"). A surface modelled with zero thickness (a one-polygon table top whose samples carry
either side's normal at random) has no outside and no consistent orientation: half its points
stay wrong.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..geometry.measure import dot3, gram, group_mean, norm3
from ..geometry.neighbours import SPACING_RANK, Neighbours
from .occlusion import cell_size, image_axes, view_directions
from .orient_head import OrientHead, bundled_head

NEIGHBOURS = 16
TUBE_RATIO = 0.1  # smallest / middle spread above this, and an offset of TUBE_OFFSET: a thin tube
TUBE_OFFSET = 0.3  # local spacings
LAPLACE_OFFSET = 0.5  # local spacings of offset from the centroid that make the offset the axis
RIM_PLANAR = 0.02  # smallest / middle spread below this: a plane or a gently curved patch, whose axis stays
VIEWS = 64  # view directions of the visibility vote (a Fibonacci sphere)
SPLAT = 0.6  # disc radius of a point in the depth buffers, in median spacings
MAX_CELLS = 256  # depth-buffer side, at most
DEPTH_SLACK = 0.2  # splat radii: a point this little behind the nearest one is still seen
VIEW_CONE = 0.5  # cosine: the views within 60 degrees of +u or -u vote
VIS_FLOOR = 0.1  # the share of views seen, at least, that the visibility vote is relative to
CURVATURE_SCALE = 0.2  # local spacings of offset that count as a full vote
HEAD_NEIGHBOURS = 8  # nearest neighbours the learned vote reads (15: 97.84 % right, 8: 97.83 %, at half the cost)
HEAD_WEIGHT = 2.0  # the learned vote (in [-1, 1]) scaled to the range of the two hand votes' sum
SAME_SHEET = 0.05  # local spacings: the width of the neighbour weight's Gaussian in the offset
SCATTERED_SHEET = 0.1  # the same for a scan's scattered points, to be projected (denoise.project) and after: a
# bare capsule scattered by 1 % of its diagonal came out a sheet, not a curve, at 0.05
HOLD = 0.5  # how strongly a point is held to its own vote, against its neighbours
SOLVER_STEPS = 60  # conjugate-gradient iterations, at most
OWN_VOTE = 0.3  # the point's own vote added to the solved field before its sign is taken
GIVEN_AXIS = 0.7  # |cos| between a given normal and the estimate above which their signs are compared
GIVEN_CONFIDENT = 0.3  # the estimate's confidence from which its sign is compared with a given one
GIVEN_COMPARED = 0.5  # share of the points compared, at least, for the given signs to be judged


@dataclass
class Orientation:
    """Outward unit normals ``(P, 3)`` float32 and each sign's confidence ``(P,)`` in [0, 2]
    (the weighted vote for the sign given; below ~0.3 the votes disagree or were overruled)."""

    normals: np.ndarray
    confidence: np.ndarray


def _local_frames(p: np.ndarray, near: Neighbours) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Neighbour indices ``(P, k)`` (self first), local spacing ``(P,)``, neighbours' centroid
    ``(P, 3)``, unit axis ``(P, 3)`` (step 1 of the module docstring) and the neighbourhood's
    principal spreads ``(P, 3)`` (ascending), from the points' search ``near``
    (``NEIGHBOURS`` nearest, searched again if it holds fewer)."""
    index, distance = near.first(NEIGHBOURS)
    spacing = np.maximum(distance[:, min(SPACING_RANK, index.shape[1] - 1)], 1e-12)
    around = p[index]  # (P, k, 3)
    centroid = group_mean(around)
    spread = around - centroid[:, None]
    lam, vec = np.linalg.eigh(gram(spread))  # ascending
    axis = vec[:, :, 0]
    offset = p - centroid
    main = vec[:, :, 2]
    across = offset - dot3(offset, main)[:, None] * main
    across_len = norm3(across)
    tube = (lam[:, 0] > TUBE_RATIO * lam[:, 1]) & (across_len > TUBE_OFFSET * spacing)
    axis = np.where(tube[:, None], across / np.maximum(across_len, 1e-12)[:, None], axis)
    offset_len = norm3(offset)
    rim = (offset_len > LAPLACE_OFFSET * spacing) & (lam[:, 0] > RIM_PLANAR * lam[:, 1])
    axis = np.where(rim[:, None], offset / np.maximum(offset_len, 1e-12)[:, None], axis)
    return index, spacing, centroid, axis, lam


def axes(points: np.ndarray, near: Neighbours) -> np.ndarray:
    """Unit axes ``(P, 3)`` float64 of points ``(P, 3)`` with their search ``near``: the
    unsigned normals of step 1 of the module docstring (the local plane's normal, or the offset
    from the centroid across a thin tube or at a thin plate's rim)."""
    return _local_frames(np.asarray(points, np.float64), near)[3]


@dataclass
class LocalVotes:
    """Each point's frame and hand-made votes (steps 1 and 2 of the module docstring): neighbour
    indices ``index`` ``(P, k)`` (self first), local ``spacing`` ``(P,)``, unit ``axis``
    ``(P, 3)``, the neighbourhood's principal ``spreads`` ``(P, 3)`` (ascending), and the
    ``visibility`` and ``curvature`` votes ``(P,)`` in [-1, 1] for ``+axis``."""

    index: np.ndarray
    spacing: np.ndarray
    axis: np.ndarray
    spreads: np.ndarray
    visibility: np.ndarray
    curvature: np.ndarray

    @classmethod
    def of(cls, p: np.ndarray, near: Neighbours) -> LocalVotes:
        """The frames and votes of points ``(P, 3)`` float64 with their search ``near``."""
        index, spacing, centroid, axis, spreads = _local_frames(p, near)
        visibility = _visibility(p, axis, spacing)
        curvature = np.clip(dot3(p - centroid, axis) / (CURVATURE_SCALE * spacing), -1, 1)
        return cls(index, spacing, axis, spreads, visibility, curvature)


def head_inputs(p: np.ndarray, votes: LocalVotes) -> tuple[np.ndarray, np.ndarray]:
    """The learned vote's inputs (``orient_head``) for points ``(P, 3)``: per point and each of
    its ``HEAD_NEIGHBOURS`` nearest neighbours, the distance from the point's axis and the offset
    along it in local spacings and the neighbour's two votes signed to the axis
    ``(P, HEAD_NEIGHBOURS, 4)``; and the point's two votes and spread ratios (smallest / middle,
    middle / largest) ``(P, 4)``, float32."""
    axis, spacing = votes.axis, votes.spacing
    j = votes.index[:, 1 : 1 + HEAD_NEIGHBOURS]
    rel = (p[j] - p[:, None]) / spacing[:, None, None]
    along = dot3(rel, axis[:, None])
    across = norm3(rel - along[..., None] * axis[:, None])
    agree = np.sign(dot3(axis[j], axis[:, None]))
    neighbours = np.stack([across, along, votes.visibility[j] * agree, votes.curvature[j] * agree], -1)
    ratios = votes.spreads[:, :2] / np.maximum(votes.spreads[:, 1:], 1e-12)
    point = np.column_stack([votes.visibility, votes.curvature, ratios])
    return neighbours.astype(np.float32), point.astype(np.float32)


def _visibility(p: np.ndarray, axis: np.ndarray, spacing: np.ndarray) -> np.ndarray:
    """``(P,)`` vote in [-1, 1]: the share of the views around ``+axis`` that see each point minus
    that of the views around ``-axis``, relative to the larger share (depth buffers of splatted
    points, module docstring)."""
    views = view_directions(VIEWS)  # the camera looks from +inf * d; depth is -p . d
    t1, t2 = image_axes(views)
    radius = SPLAT * float(np.median(spacing))
    cell = cell_size(p, radius, MAX_CELLS)
    x, y, depth = p @ t1.T, p @ t2.T, -(p @ views.T)  # (P, V)
    reach = round(radius / cell)
    ix = np.floor((x - x.min(0)) / cell).astype(np.int64) + reach  # a margin of reach cells
    iy = np.floor((y - y.min(0)) / cell).astype(np.int64) + reach
    side = int(max(ix.max(), iy.max())) + 1 + reach
    flat = (np.arange(VIEWS)[None] * side + ix) * side + iy  # (P, V)
    # float32 depths: half the memory the lookups below go through (a depth's rounding, 1e-7 of the
    # cloud's size, is far below the DEPTH_SLACK a point is seen within)
    buffer = np.full(VIEWS * side * side, np.inf, np.float32)
    np.minimum.at(buffer, flat.ravel(), depth.ravel().astype(np.float32))
    dx, dy = np.mgrid[-reach : reach + 1, -reach : reach + 1].reshape(2, -1)
    disc = dx * dx + dy * dy <= (reach + 0.5) ** 2
    shifts = dx[disc] * side + dy[disc]
    cos = axis @ views.T  # (P, V)
    weight = np.abs(cos)
    # only the (point, view) pairs within VIEW_CONE vote (about half): the others' sight is weighted by 0
    voting = np.flatnonzero(weight > VIEW_CONE)
    at, c = flat.ravel()[voting], cos.ravel()[voting]
    nearest = np.full(len(voting), np.inf, np.float32)  # the nearest depth within a splat radius of each pair's point
    looked, value = np.empty_like(at), np.empty_like(nearest)
    for shift in shifts:  # a loop over the disc's cells (21), not over points
        np.add(at, shift, out=looked)
        np.take(buffer, looked, out=value)
        np.minimum(nearest, value, out=nearest)
    sin = np.sqrt(np.maximum(1 - c * c, 0))
    slack = DEPTH_SLACK * radius + radius * sin / np.maximum(np.abs(c), 0.2)  # a tilted disc's own depth range
    seen = np.zeros(depth.shape, dtype=bool)
    seen.ravel()[voting] = depth.ravel()[voting] <= nearest + slack
    weight[weight <= VIEW_CONE] = 0.0
    front, back = weight * (cos > 0), weight * (cos < 0)
    f = (seen * front).sum(1) / np.maximum(front.sum(1), 1e-12)
    b = (seen * back).sum(1) / np.maximum(back.sum(1), 1e-12)
    return (f - b) / np.maximum(np.maximum(f, b), VIS_FLOOR)  # relative to the side that sees it better


def _consistent(
    p: np.ndarray, axis: np.ndarray, near: np.ndarray, spacing: np.ndarray, vote: np.ndarray, same_sheet: float
) -> np.ndarray:
    """``(P,)`` signed field: the votes spread over the neighbour graph (step 3 of the module
    docstring), minimizing sum w_ij (x_i - s_ij x_j)^2 + HOLD sum |v_i| (x_i - sign v_i)^2."""
    from scipy.sparse import csr_matrix  # scipy loads on the first solve, not with the engine

    n, k = near.shape
    i = np.repeat(np.arange(n), k - 1)
    j = near[:, 1:].ravel()
    # per point and neighbour (n, k - 1), each point's own rows broadcast rather than gathered
    aj = axis[near[:, 1:]]
    dot = dot3(aj, axis[:, None]).ravel()
    agree = np.where(dot < 0, -1.0, 1.0)
    off = np.abs(dot3(p[near[:, 1:]] - p[:, None], axis[:, None] + agree.reshape(n, k - 1, 1) * aj)).ravel() / 2
    width = same_sheet * (spacing[i] + spacing[j]) / 2
    w = dot * dot * np.exp(-((off / width) ** 2))
    rows, cols, ws = np.concatenate([i, j]), np.concatenate([j, i]), np.concatenate([w * agree] * 2)
    hold = HOLD * np.minimum(np.abs(vote), 1.0) + 1e-9
    diagonal = np.bincount(rows, np.abs(ws), minlength=n) + hold
    signed = csr_matrix((ws, (rows, cols)), shape=(n, n))  # duplicate pairs are summed

    def apply(x: np.ndarray) -> np.ndarray:  # the system matrix (diagonal - signed weights) times x
        return diagonal * x - signed @ x

    # conjugate gradients, Jacobi-preconditioned: the matrix is symmetric and diagonally dominant
    rhs = hold * np.sign(vote)
    x = rhs / diagonal
    r = rhs - apply(x)
    z = r / diagonal
    d = z.copy()
    rz = float(r @ z)
    for _ in range(SOLVER_STEPS):
        if rz < 1e-14 * n:
            break
        ad = apply(d)
        step = rz / float(d @ ad)
        x += step * d
        r -= step * ad
        z = r / diagonal
        rz, previous = float(r @ z), rz
        d = z + (rz / previous) * d
    return x


@dataclass
class SignVotes:
    """A cloud's frames and votes (steps 1 and 2 of the module docstring), ready for the
    consistency solve (step 3) at either sheet width: ``points`` ``(P, 3)`` float64, their
    ``local`` frames and hand votes, and the weighted ``vote`` ``(P,)`` the solve spreads."""

    points: np.ndarray
    local: LocalVotes
    vote: np.ndarray
    _solved: dict[float, Orientation] = field(default_factory=dict, repr=False)

    @classmethod
    def of(cls, points: np.ndarray, neighbours: Neighbours | None = None, head: OrientHead | None = None) -> SignVotes:
        """The votes of a cloud ``(P, 3)`` (any units). ``neighbours``: the points' search
        (``Neighbours.of(points)``; searched again here for ``NEIGHBOURS`` if it holds fewer),
        if already made; ``head``: the learned vote (default the bundled one, ``orient_head``)."""
        p = np.asarray(points, np.float64)
        local = LocalVotes.of(p, neighbours if neighbours is not None else Neighbours.of(p, NEIGHBOURS))
        if len(p) > 1:
            vote = HEAD_WEIGHT * (head if head is not None else bundled_head()).vote(*head_inputs(p, local))
        else:  # a single point: no neighbours to read or to agree with
            vote = local.visibility + local.curvature
        return cls(p, local, vote)

    def orientation(self, same_sheet: float = SAME_SHEET) -> Orientation:
        """The signs solved over the neighbour graph with the offset width ``same_sheet`` (local
        spacings; ``SCATTERED_SHEET`` for a scan's points), found once per width."""
        if same_sheet not in self._solved:
            local, vote = self.local, self.vote
            solved = (
                _consistent(self.points, local.axis, local.index, local.spacing, vote, same_sheet)
                if len(self.points) > 1
                else vote
            )
            sign = np.where(solved + OWN_VOTE * vote < 0, -1.0, 1.0)
            self._solved[same_sheet] = Orientation(
                normals=(local.axis * sign[:, None]).astype(np.float32),
                confidence=np.maximum(vote * sign, 0).astype(np.float32),
            )
        return self._solved[same_sheet]


def orient_normals(
    points: np.ndarray,
    neighbours: Neighbours | None = None,
    head: OrientHead | None = None,
    *,
    same_sheet: float = SAME_SHEET,
) -> Orientation:
    """Outward normals for a cloud ``(P, 3)`` (any units): ``SignVotes.of(points, neighbours,
    head).orientation(same_sheet)``.

    A KD-tree search for the neighbours, O(P * VIEWS) for the visibility, and a sparse solve
    over the ``NEIGHBOURS`` graph: meant for the engine's K = 2000 prepared points.
    """
    return SignVotes.of(points, neighbours, head).orientation(same_sheet)


def given_sign_agreement(points: np.ndarray, normals: np.ndarray, near: Neighbours) -> tuple[float, SignVotes]:
    """How consistently the unit ``normals`` ``(P, 3)`` given with points ``(P, 3)`` (their
    search ``near``) are oriented: the share of the points whose given sign agrees with
    ``orient_normals``' estimate, of those where the estimate is confident (``GIVEN_CONFIDENT``)
    and the two axes agree (``GIVEN_AXIS``), and the estimate's votes (``SignVotes``).
    Unoriented normals (random signs) agree at about half of them (the test characters:
    48-51 %); the validation split's own normals at 63.6 % or more, 99.4 % for the median shape.
    1.0 (nothing to go against them) where fewer than ``GIVEN_COMPARED`` of the points are
    compared: the estimate is in doubt on most of an open sheet's points (81-100 %) and of a
    shape of thin parts', while on the test characters 87-96 % of the points are compared."""
    votes = SignVotes.of(points, near)
    found = votes.orientation()
    cos = dot3(found.normals, np.asarray(normals, np.float64))
    compared = (np.abs(cos) > GIVEN_AXIS) & (found.confidence >= GIVEN_CONFIDENT)
    if compared.sum() < GIVEN_COMPARED * len(cos):
        return 1.0, votes
    return float((cos[compared] > 0).mean()), votes
