"""Limbs the belt's field misses: a stubby leg beside the belt, or a foot that is a blob.

The Reeb graph of the distance from the belt branches only where a limb's tip lies farther
along the surface than where it leaves the body; a short, wide leg whose far side runs on into
the belly (as a drawn alligator's hind leg does) is folded into the body. Each prominent
geodesic extremity that no chain reaches is followed back from its tip, ring by ring of the
distance from it, for as long as the rings stay a limb's (a tube's rings stop growing; a bump on
a flat stretch spreads as fast as the distance grows) and until they part around the body; those
rings become the Reeb nodes of a new chain from where the limb leaves the body to its tip.
"""

from __future__ import annotations

import numpy as np

from .chains import LEG_HEIGHT, Chain, mirror_pairs
from .reeb import BAND, Reeb
from .surface import Graph, Surface, components

EXTREMITIES = 8  # geodesic extremities looked at
REACHED = 0.08  # an extremity this fraction of the diagonal from a chain's tip is reached
SPREAD = 0.55  # rings whose radius exceeds this share of the distance from the tip spread over a flat stretch
REACH = 0.4  # a limb is followed at most this fraction of the diagonal from its tip


def add_missed_limbs(
    s: Surface,
    reeb: Reeb,
    chains: list[Chain],
    cown: np.ndarray,
    vf: np.ndarray,
    diag: float,
    min_len: float,
) -> tuple[Reeb, np.ndarray]:
    """Chains appended in place to ``chains`` for the limbs the Reeb tree missed, and the Reeb
    graph with their rings as new nodes, with ``cown`` ``(C,)`` (each cluster's kept node) and
    ``vf`` ``(V,)`` (each vertex's ``f``) updated in place for the clusters they take: returns
    ``(reeb, cown)``. A limb is kept when it is at least twice ``min_len`` long."""
    g = Graph(len(s.centers), s.edges, s.lengths)
    tips = np.array([c.tip for c in chains])
    width = BAND * s.cell
    pos, f, radius, count = [reeb.pos], [reeb.f], [reeb.radius], [reeb.count]
    n_nodes = len(reeb.f)
    node_chain = _node_chains(chains, n_nodes)
    zmin, height = float(s.vertices[:, 2].min()), float(np.ptp(s.vertices[:, 2])) or 1.0
    new: list[int] = []
    for t in _extremities(g, s):
        if np.linalg.norm(tips - s.centers[t], axis=1).min() < REACHED * diag:
            continue
        d = g.distances(t)
        rings = _limb_rings(s, d, t, width, min(REACH * diag, 0.5 * float(d[np.isfinite(d)].max())))
        if len(rings) < 3 or (len(rings) - 1) * width < 2 * min_len:
            continue
        taken = np.concatenate(rings)
        if np.isin(cown[taken], [n for c in new for n in chains[c].nodes]).any():
            continue  # another missed limb already took these rings
        beyond = _neighbours(s, rings[-1], taken)
        owners = cown[beyond] if len(beyond) else cown[rings[-1]]
        attach = int(np.bincount(owners).argmax())
        parent = int(node_chain[attach]) if attach < len(node_chain) and node_chain[attach] >= 0 else 0
        if parent == 0 and chains[0].nodes and attach not in chains[0].nodes:
            attach = min(chains[0].nodes, key=lambda n: float(np.linalg.norm(reeb.pos[n] - s.centers[beyond].mean(0))))
        top = float(d[rings[-1]].mean())
        base_f = float(reeb.f[attach])
        ids = []
        for ring in rings[::-1]:  # from where the limb leaves the body to its tip
            w = s.counts[ring]
            centre = (s.centers[ring] * w[:, None]).sum(0) / w.sum()
            mine = np.isin(s.cluster, ring)
            pos.append(centre[None])
            f.append(np.array([base_f + top - float((d[ring] * w).sum() / w.sum())]))
            radius.append(np.array([float(np.linalg.norm(s.vertices[mine] - centre, axis=1).mean())]))
            count.append(np.array([float(w.sum())]))
            cown[ring] = n_nodes
            vf[mine] = base_f + top - d[s.cluster[mine]]
            ids.append(n_nodes)
            n_nodes += 1
        tip = s.vertices[np.flatnonzero(s.cluster == t)]
        tip = tip[np.linalg.norm(tip - pos[-len(rings)][0], axis=1).argmax()]
        foot = s.vertices[np.isin(s.cluster, np.concatenate(rings[:3]))][:, 2].min()  # a sole below a toe
        role = "leg" if foot - zmin < LEG_HEIGHT * height else "limb"
        chains.append(Chain(ids, tip, parent, attach, role))
        new.append(len(chains) - 1)
        tips = np.vstack([tips, tip[None]])
    if new:
        _name(chains, new, diag, float(np.ptp(s.vertices[:, 0])) or 1.0)
    parent = np.concatenate([reeb.parent, np.full(n_nodes - len(reeb.f), -1)])
    node_of_cluster = reeb.node_of_cluster.copy()
    for c in (chains[i] for i in new):  # each ring hangs from the one before it, the first from the body
        parent[c.nodes] = [c.attach, *c.nodes[:-1]]
        node_of_cluster[np.isin(cown, c.nodes)] = cown[np.isin(cown, c.nodes)]
    grown = Reeb(
        np.concatenate(pos), np.concatenate(f), np.concatenate(radius), np.concatenate(count), parent, node_of_cluster
    )
    return grown, cown


def _node_chains(chains: list[Chain], n: int) -> np.ndarray:
    """``(n,)``: the chain each Reeb node lies on (its first), -1 for none."""
    out = np.full(n, -1)
    for ci, c in enumerate(chains):
        for node in [*c.nodes, *c.extra]:
            if out[node] < 0:
                out[node] = ci
    return out


def _extremities(g: Graph, s: Surface) -> list[int]:
    """Clusters at the ``EXTREMITIES`` farthest-point samples of the distance along the
    surface, from the cluster nearest the centroid."""
    start = int(np.linalg.norm(s.centers - s.centers.mean(0), axis=1).argmin())
    near = g.distances(start)
    picks = []
    for _ in range(min(EXTREMITIES, len(s.centers))):
        k = int(np.argmax(np.where(np.isfinite(near), near, -1.0)))
        picks.append(k)
        near = np.minimum(near, g.distances(k))
    return picks


def _neighbours(s: Surface, ring: np.ndarray, taken: np.ndarray) -> np.ndarray:
    """Clusters linked to ``ring`` that are not in ``taken``."""
    a, b = s.edges[:, 0], s.edges[:, 1]
    in_ring = np.isin(a, ring), np.isin(b, ring)
    out = np.concatenate([b[in_ring[0]], a[in_ring[1]]])
    return np.setdiff1d(out, taken)


def _limb_rings(s: Surface, d: np.ndarray, t: int, width: float, reach: float) -> list[np.ndarray]:
    """The rings (cluster indices per band of ``d``, the distance from tip cluster ``t``) of
    the limb that ends at ``t``: each band's part linked to the previous ring, while it stays
    one piece, its radius below SPREAD of the distance and the distance below ``reach``."""
    band = np.floor(d / width).astype(np.int64)
    a, b = s.edges[:, 0], s.edges[:, 1]
    rings: list[np.ndarray] = []
    prev = np.array([t])
    for k in range(int(reach // width) + 1):
        sel = band == k
        label = components(len(d), s.edges[sel[a] & sel[b]])
        cross_b = np.isin(a, prev) & sel[b]
        cross_a = np.isin(b, prev) & sel[a]
        linked = np.unique(label[[t]]) if k == 0 else np.unique(np.concatenate([label[b[cross_b]], label[a[cross_a]]]))
        if len(linked) != 1:
            break
        ring = np.flatnonzero(sel & (label == linked[0]))
        w = s.counts[ring]
        centre = (s.centers[ring] * w[:, None]).sum(0) / w.sum()
        r = float((np.linalg.norm(s.centers[ring] - centre, axis=1) * w).sum() / w.sum())
        if k >= 2 and r > SPREAD * (k + 0.5) * width:
            break
        rings.append(ring)
        prev = ring
    return rings


def _name(chains: list[Chain], new: list[int], diag: float, width: float) -> None:
    """Names for the ``new`` chains by role, mirrored pairs among them ``.L`` / ``.R``, none
    taken by another chain."""
    used = {c.name for c in chains if c.name}
    pairs = mirror_pairs(np.array([chains[i].tip for i in new]), diag, width)

    def free(base: str, sides: tuple[str, ...]) -> str:
        k = 1
        while any(f"{base if k == 1 else f'{base}{k}'}{side}" in used for side in sides):
            k += 1
        return base if k == 1 else f"{base}{k}"

    for a, i in enumerate(new):
        c = chains[i]
        if c.name:
            continue
        j = new[pairs[a]] if a in pairs else -1
        if j >= 0 and not chains[j].name:
            c.role = chains[j].role = "leg" if "leg" in (c.role, chains[j].role) else c.role
            base = free(c.role, (".L", ".R"))
            left, right = (i, j) if c.tip[0] > 0 else (j, i)
            chains[left].name, chains[right].name = f"{base}.L", f"{base}.R"
            chains[left].mirror, chains[right].mirror = right, left
            chains[left].twin = chains[right].twin = True
        else:
            c.name = free(c.role, ("",))
        used.update({chains[k].name for k in (i, j) if k >= 0})
