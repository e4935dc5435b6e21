"""Picking the chains of the kept Reeb tree, as an animator expects.

- the root is where the legs (the branches ending on the ground, the hind pair of a quadruped,
  which faces -Y) join the body; without legs, the belt;
- the spine runs from the root to the head, the unpaired end above or in front of the root
  whose path from the root is bulkiest; the unpaired branches that leave it near the root and
  reach back, away from the head, are tails (where what would be a tail's rump is a long body,
  a drawn quadruped's whose hind legs the rings missed, the spine runs through it instead);
  those that reach down as far as a raised knee, as bulky as a standing leg, are legs;
- where the head forks in two at the spine's last fork, both ends reaching forward, the lower
  end is the jaw (Rigify's ``jaw``), the spine's end the upper one;
- every other branch is one chain from where it leaves the body to its extremity (a leg: one
  that ends near the ground, or at a foot that parts into toes there; the branches that leave a
  leg are toes, those that leave an arm fingers); branches whose extremities mirror each other
  (x -> -x) get ``.L`` / ``.R`` names and mirrored bones;
- a branch that holds the belt (off the spine, on a deep chest's side) is torso, and siblings
  that share most of their border (two halves of a face) are one chain.
"""

from __future__ import annotations

import numpy as np

from .pairing import Chain, mirror_pairs, pair_and_name
from .reeb import Reeb, leaves_under, rooted, subtree_sums

__all__ = ["Chain", "find_chains", "mirror_pairs"]

LEG_HEIGHT = 0.08  # a branch whose tip is this fraction of the height above the lowest point is a leg
EAR_SPINE = 0.7  # paired branches that leave the spine past this fraction of its length are ears
TIP_REACH = 0.15  # an extremity is sought over this fraction of the diagonal from a branch's end
TAIL_NECK = 0.5  # a tail starts where the rings get thinner than this share of the rump's
TAIL_GROW = 1.5  # ... back to the last ring before them as wide as this many of that thin ring's radius
RUMP_SPAN = 4.0  # a rump longer than this many of the root's ring radii is a body the spine runs through
HEAD_PLANE = 0.42  # the head ends within this share of the width of the mirror plane, where any end does
LIFTED = 0.5  # a branch off the spine's lower end whose tip lies this share of the way down to the ground is a leg
LIFTED_KNEE = 0.3  # ... or this share, where its path from the root is LEG_BULK as bulky as a standing leg's
LEG_BULK = 0.6
TAIL_SPINE = 0.3  # unpaired branches that leave it before this fraction are tails
TAIL_AHEAD = 0.5  # ... where their tips lie less than this share of their distance from the root toward the head
TAIL_REACH = 2.0  # ... and away from the head or farther from the root than this many of its ring radii
JAW_AHEAD = 0.8  # a branch off the head whose reach from it points this far toward the head (cosine) ...
JAW_REACH = 0.5  # ... that reaches this share as far as the head's end from there, below it, is the lower jaw
TURN_BACK = 2.0  # a spine whose end lies this many ring radii below and one behind its highest node turns back there
PAIRED_SHARE = 0.5  # a branch most of whose ends mirror others' (this share) is one of a mirrored pair
TOUCH = 0.5  # siblings sharing more than this share of the smaller's border with other chains are one part

Adjacency = dict[int, list[int]]  # the kept Reeb tree: each node's neighbours


def find_chains(
    reeb: Reeb,
    adj: Adjacency,
    belt: int,
    v: np.ndarray,
    vown: np.ndarray,
    mass: np.ndarray,
    diag: float,
    root_choice: str | tuple[float, float, float],
    links: np.ndarray | None = None,
) -> list[Chain]:
    """Chains of the kept Reeb tree ``adj`` (``belt``: its node on the belt), rooted at
    ``root_choice`` (``RigOptions.root``), with roles and names. ``v`` ``(V, 3)``: the vertices,
    ``vown`` ``(V,)``: each vertex's kept node, ``mass`` ``(R,)``: each node's bulk; ``links``
    ``(L, 2)``: the kept nodes at both ends of each surface edge (``_merge_touching``)."""
    leaves = _leaves(adj, belt)
    tips = _extremities(reeb, adj, belt, leaves, v, vown, diag)
    tip_arr = np.array([tips[leaf] for leaf in leaves])
    width = float(np.ptp(v[:, 0])) or 1.0
    zmin, height = float(v[:, 2].min()), float(np.ptp(v[:, 2])) or 1.0
    pairs = mirror_pairs(tip_arr, diag, width)
    legs = [i for i, t in enumerate(tip_arr) if t[2] - zmin < LEG_HEIGHT * height]
    root = _root(reeb, adj, belt, leaves, tip_arr, pairs, legs, root_choice)
    tree = _Tree(reeb, adj, root, mass, leaves, pairs, -1 if belt in leaves else belt)
    tree.belt_node = belt
    leg_leaves = {leaves[i] for i in legs}
    spine = _head_turn(_spine(tree, leg_leaves), reeb, tips)
    chains = _Walk(tree, tips, leg_leaves, spine, zmin).chains()
    if links is not None:
        chains = _merge_touching(chains, links, reeb)
    _siblings_where_they_part(chains)
    pair_and_name(chains, diag, width, reeb.pos)
    return chains


def _siblings_where_they_part(chains: list[Chain]) -> None:
    """In place: a chain that leaves another where that one starts (at its first node: two
    fingers parting from the palm at one ring) hangs beside it, from what that one hangs from,
    so that it follows the hand rather than the other finger."""
    for c in chains:
        while c.parent >= 0 and chains[c.parent].parent >= 0 and c.attach == chains[c.parent].nodes[0]:
            p = chains[c.parent]
            c.parent, c.attach = p.parent, p.attach


def _leaves(adj: Adjacency, belt: int) -> list[int]:
    """The tree's ends (the belt too when it ends a single tube; the belt alone for a blob)."""
    nodes = sorted(adj)
    leaves = [n for n in nodes if len(adj[n]) <= 1 and n != belt] or [belt]
    if len(adj[belt]) == 1 and belt not in leaves and len(nodes) > 1:
        leaves.append(belt)  # the belt at an end of a single tube
    return leaves


def _extremities(
    reeb: Reeb, adj: Adjacency, belt: int, leaves: list[int], v: np.ndarray, vown: np.ndarray, diag: float
) -> dict[int, np.ndarray]:
    """Each leaf's extremity ``(3,)``: of the vertices of its last stretch (TIP_REACH of the
    diagonal, up to a junction), the farthest from where that stretch starts: a toe rather
    than a sole."""
    tips = {}
    for leaf in leaves:
        stretch, ref = [leaf], leaf
        while True:
            up = next((m for m in adj.get(stretch[-1], []) if m not in stretch), None)
            if up is None:
                break
            ref = up
            if len(adj.get(up, [])) > 2 or up == belt or abs(reeb.f[leaf] - reeb.f[up]) > TIP_REACH * diag:
                break
            stretch.append(up)
        own = np.flatnonzero(np.isin(vown, stretch))
        if len(own) == 0:
            tips[leaf] = reeb.pos[leaf]
            continue
        tips[leaf] = v[own[np.linalg.norm(v[own] - reeb.pos[ref], axis=1).argmax()]]
    return tips


def _root(
    reeb: Reeb,
    adj: Adjacency,
    belt: int,
    leaves: list[int],
    tip_arr: np.ndarray,
    pairs: dict[int, int],
    legs: list[int],
    root_choice: str | tuple[float, float, float],
) -> int:
    """The root node: the node nearest a point; the belt for "center"; for "hips", where the
    hind pair of legs (the pair farthest toward +Y) meets, else, where a leg stands on the
    ground, the junction above the hindmost end of those below LIFTED of the belt's height (a
    drawn quadruped's legs mirror no others, and its hind foot may be lifted), else the belt."""
    if not isinstance(root_choice, str):
        point = np.asarray(root_choice, dtype=np.float64)
        return min(sorted(adj), key=lambda n: float(np.linalg.norm(reeb.pos[n] - point)))
    if root_choice != "hips":
        return belt
    leg_pairs = sorted(
        {tuple(sorted((i, pairs[i]))) for i in legs if pairs.get(i) in legs},
        key=lambda ij: -(tip_arr[ij[0], 1] + tip_arr[ij[1], 1]),
    )
    if leg_pairs:
        i, j = leg_pairs[0]
        return _meeting(_path(adj, leaves[i], belt), _path(adj, leaves[j], belt))
    if legs:
        zmin = tip_arr[legs, 2].min()
        low = np.flatnonzero(tip_arr[:, 2] - zmin < LIFTED * (reeb.pos[belt, 2] - zmin))
        i = max({*legs, *low.tolist()}, key=lambda k: tip_arr[k, 1])
        return _junction_on(_path(adj, leaves[i], belt), adj)
    return belt


class _Tree:
    """The kept Reeb tree rooted at ``root``: children lists (breadth first), each node's
    parent, subtree bulk, which branches end only in mirrored extremities, and the belt's node
    (-1 where the belt ends a tube, or is not to be told apart)."""

    def __init__(
        self,
        reeb: Reeb,
        adj: Adjacency,
        root: int,
        mass: np.ndarray,
        leaves: list[int],
        pairs: dict[int, int],
        belt: int = -1,
    ):
        self.reeb, self.root = reeb, root
        self.children = rooted(adj, root)
        self.total = subtree_sums(self.children, root, mass)
        self.parent_of = {c: u for u, cs in self.children.items() for c in cs}
        self.leaf_index = {leaf: i for i, leaf in enumerate(leaves)}
        self.pairs = pairs
        self.belt = belt
        self.belt_node = belt  # the belt's node, also where it ends a branch

    def below(self, start: int) -> list[int]:
        """``start`` and every node under it."""
        out, stack = [], [start]
        while stack:
            u = stack.pop()
            out.append(u)
            stack.extend(self.children[u])
        return out

    def is_paired(self, start: int) -> bool:
        """Whether every end below ``start`` (not the root) has a mirror image."""
        ends = leaves_under(self.children, start)
        return all(self.leaf_index.get(lf, -1) in self.pairs for lf in ends) and start != self.root

    def pairs_within(self, start: int) -> bool:
        """Whether the mirror image of every end below ``start`` is below it too (a head's two
        ears), not on another branch (a hand's fingers, mirrored by the other hand's)."""
        ends = leaves_under(self.children, start)
        mine = {self.leaf_index.get(lf, -1) for lf in ends}
        return all(self.pairs.get(i, -2) in mine for i in mine)

    def mostly_paired(self, start: int) -> bool:
        """Whether most ends below ``start`` (not the root), PAIRED_SHARE of them, have a mirror
        image: a hand one of whose fingers the rings find on one side only still mirrors the
        other hand."""
        ends = leaves_under(self.children, start)
        mirrored = sum(self.leaf_index.get(lf, -1) in self.pairs for lf in ends)
        return mirrored >= PAIRED_SHARE * len(ends) and start != self.root

    def limb_path(self, start: int) -> list[int]:
        """A limb from ``start``: on through its longest branch to a tip, ending where a stem
        parts into a mirrored pair (two wings)."""
        children, path = self.children, [start]
        while children[path[-1]]:
            ch = children[path[-1]]
            if sum(self.is_paired(c) for c in ch) >= 2 and path[-1] != start:
                break
            path.append(max(ch, key=lambda c: _height(self.reeb, children, c)))
        return path

    def bulk(self, n: int) -> float:
        """The bulk of the path from the root to ``n``: length times ring radius, summed."""
        reeb, out = self.reeb, 0.0
        while n in self.parent_of:
            p = self.parent_of[n]
            out += float(np.linalg.norm(reeb.pos[n] - reeb.pos[p]) * 0.5 * (reeb.radius[n] + reeb.radius[p]))
            n = p
        return out


def _spine(tree: _Tree, leg_leaves: set[int]) -> list[int]:
    """The spine's nodes from the root to the head: of the ends above or in front of the root
    (where any is: a tail lies behind it), the unpaired end (a tip, or a node where only
    mirrored pairs go on, as a head with two ears) whose path from the root is bulkiest
    (a head through the chest beats a thin tail), such a node counting only where the mirror
    image of each end below it is below it too (not a hand whose fingers mirror the other
    hand's); where that one ends off the mirror plane (HEAD_PLANE), the bulkiest of those near
    it and above the root, if any: a hand raised off to one side, or one hanging in front of the
    hips, is no head."""
    children, root = tree.children, tree.root
    heads = [
        n
        for n in children
        if n != root
        and n not in leg_leaves
        and (
            (not children[n] and not tree.is_paired(n))
            or (len(children[n]) >= 2 and all(tree.is_paired(c) for c in children[n]) and tree.pairs_within(n))
        )
    ]
    path = [root]
    width = float(np.ptp(tree.reeb.pos[:, 0])) or 1.0
    pos = tree.reeb.pos
    ahead = [n for n in heads if pos[n, 2] - pos[root, 2] > pos[n, 1] - pos[root, 1]]
    heads = ahead or heads  # a head lies above or in front of the hips, a tail behind them
    centred = [n for n in heads if abs(pos[n, 0]) < HEAD_PLANE * width and pos[n, 2] > pos[root, 2]]
    if heads:
        n = max(heads, key=tree.bulk)
        if abs(pos[n, 0]) >= HEAD_PLANE * width and centred:
            n = max(centred, key=tree.bulk)
        while n != root:
            path.insert(1, n)
            n = tree.parent_of[n]
    return path


def _head_turn(spine: list[int], reeb: Reeb, tips: dict[int, np.ndarray]) -> list[int]:
    """The spine's nodes from the root up to the head: where the path rises to its highest node
    and then turns back down, its end (the tip of its last stretch) TURN_BACK of that node's ring
    radii below it and one radius behind it (+Y: the rings of a hunched head go on over the crown
    and down the back of the neck to a hump), the spine ends at that node and what lies beyond
    is a branch of its own. A head lowered forward (a grazing quadruped's) reaches on ahead, and
    keeps its path."""
    if len(spine) < 3:
        return spine
    pos = reeb.pos[spine]
    k = int(pos[1:, 2].argmax()) + 1
    if k >= len(spine) - 1:
        return spine
    tip = np.asarray(tips.get(spine[-1], pos[-1]), dtype=np.float64)
    r = float(reeb.radius[spine[k]])
    if tip[2] < pos[k, 2] - TURN_BACK * r and tip[1] > pos[k, 1] + r:
        return spine[: k + 1]
    return spine


class _Walk:
    """The chains, breadth first from the spine: every branch leaving a chain is queued as a
    chain of its own, with its role."""

    def __init__(
        self, tree: _Tree, tips: dict[int, np.ndarray], leg_leaves: set[int], spine: list[int], ground: float = -np.inf
    ):
        self.tree, self.tips, self.leg_leaves, self.ground = tree, tips, leg_leaves, ground
        pos = tree.reeb.pos[spine]
        arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pos, axis=0), axis=1))])
        self.spine_frac = {n: arc[k] / max(arc[-1], 1e-12) for k, n in enumerate(spine)}
        ahead = pos[-1] - pos[0]
        self.ahead = ahead / max(float(np.linalg.norm(ahead)), 1e-12)  # from the root toward the head
        self.spine = list(spine)
        self.head_tip = self._tip_of(spine[-1])  # the spine's end
        self.todo: list[tuple[list[int], int, int, str]] = [(spine, -1, -1, "spine")]
        self.out: list[Chain] = []

    def _tip_of(self, node: int) -> np.ndarray:
        """``(3,)`` float64: the extremity of the branch ending at Reeb node ``node`` (its
        extremity vertex, else the node's centroid)."""
        return np.asarray(self.tips.get(node, self.tree.reeb.pos[node]), dtype=np.float64)

    def chains(self) -> list[Chain]:
        """Every chain, each after the one it leaves."""
        tree, root = self.tree, self.tree.root
        while self.todo:
            path, parent, attach, role = self.todo.pop(0)
            last = path[-1]
            tip = self._tip_of(last) if last != root else np.asarray(tree.reeb.pos[last], dtype=np.float64)
            self.out.append(Chain(path, tip, parent, attach, role))
            ci = len(self.out) - 1
            for k, n in enumerate(path):
                for c in tree.children[n]:
                    if k + 1 < len(path) and c == path[k + 1]:
                        continue
                    self._spawn(c, ci, n, role)
        return self.out

    def _role(self, sub: list[int], c: int, n: int, role: str) -> str:
        """The role of the branch ``sub`` that leaves a chain of ``role`` at node ``n`` through ``c``."""
        if sub[-1] in self.leg_leaves:
            return "leg"
        if self.tree.children[sub[-1]] and set(leaves_under(self.tree.children, sub[-1])) & self.leg_leaves:
            return "leg"  # a foot that parts into toes on the ground
        paired = self.tree.is_paired(c)
        if c == self.tree.belt_node and not self.tree.children[c]:
            return "limb"  # the belt alone off the spine (the front of a chest) is no tail
        if role == "spine" and self.spine_frac[n] <= TAIL_SPINE and not paired:
            if self._lifted(sub):
                return "leg"
            return "tail" if self._behind(sub) else "limb"
        if paired or self.tree.mostly_paired(c):  # a hand one of whose fingers is found on one side only
            return "ear" if role == "spine" and self.spine_frac[n] >= EAR_SPINE else "arm"
        if role == "spine" and self._jaw(sub, n):
            return "jaw"
        return "limb"

    def _jaw(self, sub: list[int], n: int) -> bool:
        """Whether the unpaired branch ``sub``, leaving the spine at ``n``, is the lower jaw
        (Rigify's ``jaw``): the head forks in two there (the spine's last fork: nothing else
        leaves it beyond ``n``), both ends reach forward, the way the spine runs from the root
        (JAW_AHEAD), the branch's tip below the spine's, as far as JAW_REACH of the spine's reach
        from ``n`` (an ear rises, a tuft is short)."""
        tree, spine = self.tree, self.spine
        if n not in spine or any(len(tree.children[m]) > 1 for m in spine[spine.index(n) + 1 :]):
            return False
        pos = tree.reeb.pos
        tip = self._tip_of(sub[-1])
        head = self.head_tip - pos[n]
        reach = tip - pos[n]
        length, head_length = float(np.linalg.norm(reach)), float(np.linalg.norm(head))
        forward = reach @ self.ahead >= JAW_AHEAD * length and head @ self.ahead >= JAW_AHEAD * head_length
        return bool(forward and tip[2] < self.head_tip[2] and length >= JAW_REACH * head_length > 0)

    def _long(self, n: int, rump: list[int]) -> bool:
        """Whether the ``rump`` (nodes from ``n`` on) is longer than RUMP_SPAN of ``n``'s ring
        radius: a body, not the rump before a tail."""
        pos = self.tree.reeb.pos[[n, *rump]]
        span = float(np.linalg.norm(np.diff(pos, axis=0), axis=1).sum())
        return span > RUMP_SPAN * float(self.tree.reeb.radius[n])

    def _behind(self, sub: list[int]) -> bool:
        """Whether the branch ``sub`` off the spine's lower end reaches back from the root, away
        from the head, as a tail does: its tip lies less than TAIL_AHEAD of its distance from the
        root toward the head (an upright figure's arm from a low shoulder rises along the spine),
        and either away from the head or farther from the root than TAIL_REACH of its ring radius
        (a fold of the belly or of a loose shirt ends beside the hips)."""
        reeb, root = self.tree.reeb, self.tree.root
        reach = self._tip_of(sub[-1]) - reeb.pos[root]
        length = float(np.linalg.norm(reach))
        ahead = float(reach @ self.ahead)
        return ahead < TAIL_AHEAD * length and (ahead < 0 or length > TAIL_REACH * float(reeb.radius[root]))

    def _lifted(self, sub: list[int]) -> bool:
        """Whether the branch ``sub`` off the spine's lower end is a leg whose foot is lifted
        off the ground (a stride's swinging leg, or a drawn foot that ends just above the lowest
        point): its tip lies LIFTED of the way down from the root to the ground, or, where other
        legs stand on the ground, LIFTED_KNEE of the way (a knee raised, the shin hanging from
        it) where it is as bulky as a leg, its path from the root LEG_BULK of the bulkiest
        standing leg's (a tail is thinner)."""
        if not np.isfinite(self.ground):
            return False
        pos = self.tree.reeb.pos
        hips = float(pos[self.tree.root, 2])
        tip = float(self._tip_of(sub[-1])[2])
        drop = (hips - tip) / max(hips - self.ground, 1e-12)
        if drop > LIFTED:
            return True
        if not self.leg_leaves:
            return False
        legs = [self.tree.bulk(leaf) for leaf in self.leg_leaves if leaf in self.tree.parent_of]
        return drop > LIFTED_KNEE and bool(legs) and self.tree.bulk(sub[-1]) >= LEG_BULK * max(legs)

    def _is_leg(self, c: int, sub: list[int], cut: int) -> bool:
        """Whether the branch ``sub`` (through ``c``), thin from ``cut`` on, is a leg whose twin
        was not found rather than a tail: a leg's end (a leaf near the ground) lies below it, and
        what would be its rump is longer than the thin part beyond."""
        if not set(leaves_under(self.tree.children, c)) & self.leg_leaves:
            return False
        step = np.linalg.norm(np.diff(self.tree.reeb.pos[sub], axis=0), axis=1)
        return bool(step[:cut].sum() > step[cut:].sum())

    def _spawn(self, c: int, ci: int, n: int, role: str) -> None:
        """Queue the chain that leaves chain ``ci`` at node ``n`` through child ``c``."""
        tree = self.tree
        if tree.belt >= 0 and tree.belt in tree.below(c):
            self._torso(c, ci, n, role)
            return
        sub = tree.limb_path(c)
        kind = self._role(sub, c, n, role)
        radius = tree.reeb.radius
        chest = kind == "limb" and role == "spine" and radius[sub[0]] >= radius[tree.root]
        if kind == "tail" or chest:  # the rump before a thin tail belongs to the spine's root,
            # the torso before a limb that leaves it as thick as the hips to where it leaves
            thin = np.flatnonzero(radius[sub] < TAIL_NECK * radius[sub[0]])
            cut = int(thin[0]) if len(thin) and thin[0] < len(sub) - 1 else 0
            if self._is_leg(c, sub, cut):
                cut = 0  # the spine does not take a leg down to its ankle as a rump
            rump = sub[:cut]
            body = kind == "tail" and ci == 0 and n == tree.root and self._long(n, rump)
            if kind == "tail" and not body and cut:  # the tail leaves the rump where its rings grow
                # abruptly toward the body, before they thin to TAIL_NECK (a tail as thick along
                # its upper part as at its root, whose first rings are not the rump's)
                wide = np.flatnonzero(radius[rump] >= TAIL_GROW * radius[sub[cut]])
                cut = int(wide[-1]) + 1
                rump = sub[:cut]
            if body:  # the body goes on behind the root (a drawn quadruped's, its hind legs
                # missed by the rings): the spine runs through it, from where the tail thins
                self.out[ci].nodes = rump[::-1] + self.out[ci].nodes
                self.spine_frac.update(dict.fromkeys(rump, 0.0))
            for j, t in enumerate(rump):
                if not body:
                    self.out[ci].extra[t] = n if chest else self.out[ci].nodes[0]
                for c2 in tree.children[t]:
                    if c2 != sub[j + 1]:
                        self._spawn(c2, ci, t if body else n, role)
            sub = sub[cut:]
            n = rump[-1] if body else n  # the tail leaves the spine where it starts
        self.todo.append((sub, ci, n, kind))

    def _torso(self, c: int, ci: int, n: int, role: str) -> None:
        """The branch through ``c`` that holds the belt is torso, not a limb (the belt off the
        spine, as a deep chest's side, whose rings around the belt would end in a dead end):
        its path down to the belt, and the folds off it that rise no higher than ``c``, are
        weighted as chain ``ci``'s node ``n``; the limbs that leave it leave chain ``ci`` at ``n``."""
        tree, f = self.tree, self.tree.reeb.f
        path = [tree.belt]
        while path[-1] != c:
            path.append(tree.parent_of[path[-1]])
        body = set(path)
        for t in path:
            for c2 in tree.children[t]:
                if c2 in body:
                    continue
                if max(f[u] for u in tree.below(c2)) <= f[c]:
                    body |= set(tree.below(c2))
                else:
                    self._spawn(c2, ci, n, role)
        for t in sorted(body):
            self.out[ci].extra[t] = n


def _merge_touching(chains: list[Chain], links: np.ndarray, reeb: Reeb) -> list[Chain]:
    """The chains with each pair of siblings (chains leaving the same chain, where they leave it
    within the ring radius of either's start on it) that share more than TOUCH of the smaller
    one's border with other chains made one: the smaller's nodes are
    weighted as the larger's nodes of the nearest ``f``, and what hangs from it hangs from the
    larger. Two halves of one part (a face whose rings part around the mouth from a belt on the
    chest) would each turn alone and tear the seam between them. ``links`` ``(L, 2)``: the kept
    Reeb nodes at both ends of each surface edge."""
    while True:
        owner = np.full(len(reeb.f), -1)
        for ci in range(len(chains) - 1, -1, -1):  # a node on two chains counts for the first
            owner[[*chains[ci].nodes, *chains[ci].extra]] = ci
        a, b = owner[links[:, 0]], owner[links[:, 1]]
        cross = (a != b) & (a >= 0) & (b >= 0)
        n = len(chains)
        touch = np.zeros((n, n))
        np.add.at(touch, (a[cross], b[cross]), 1.0)
        np.add.at(touch, (b[cross], a[cross]), 1.0)
        border = touch.sum(1)
        size = np.array([reeb.count[c.nodes].sum() for c in chains])
        parent = np.array([c.parent for c in chains])
        small = np.minimum(border[:, None], border[None])
        at = np.array([max(c.attach, 0) for c in chains])
        gap = np.linalg.norm(reeb.pos[at][:, None] - reeb.pos[at][None], axis=2)
        near = gap <= np.maximum(reeb.radius[at][:, None], reeb.radius[at][None])
        ok = (parent[:, None] == parent[None]) & (parent[:, None] >= 0) & (touch > TOUCH * np.maximum(small, 1)) & near
        if not ok.any():
            return chains
        i, j = np.unravel_index(np.argmax(np.where(ok, touch, -1)), ok.shape)
        keep, gone = (int(i), int(j)) if size[i] >= size[j] else (int(j), int(i))
        chains = _merged(chains, keep, gone, reeb)


def _merged(chains: list[Chain], keep: int, gone: int, reeb: Reeb) -> list[Chain]:
    """``chains`` without chain ``gone``, whose nodes become ``keep``'s extra nodes (each as
    its node of the nearest ``f``) and whose children hang from ``keep``."""
    k = chains[keep]
    kf = reeb.f[k.nodes]

    def like(node: int) -> int:
        return k.nodes[int(np.abs(kf - reeb.f[node]).argmin())]

    for node in [*chains[gone].nodes, *chains[gone].extra]:
        k.extra.setdefault(node, like(node))
    for c in chains:
        if c.parent == gone:
            c.parent, c.attach = keep, like(c.attach)
    out = [c for ci, c in enumerate(chains) if ci != gone]
    for c in out:
        c.parent = c.parent - (c.parent > gone)
    return out


def _height(reeb: Reeb, children: Adjacency, start: int) -> float:
    """How far ``f`` rises over the subtree below ``start``."""
    best, stack = reeb.f[start], [start]
    while stack:
        u = stack.pop()
        best = max(best, reeb.f[u])
        stack.extend(children[u])
    return abs(best - reeb.f[start])


def _path(adj: Adjacency, a: int, b: int) -> list[int]:
    """The tree path from ``a`` to ``b``."""
    prev = {a: -1}
    queue = [a]
    while queue and b not in prev:
        nxt = []
        for u in queue:
            for w in adj.get(u, []):
                if w not in prev:
                    prev[w] = u
                    nxt.append(w)
        queue = nxt
    out = [b]
    while prev.get(out[-1], -1) >= 0:
        out.append(prev[out[-1]])
    return out[::-1]


def _meeting(pa: list[int], pb: list[int]) -> int:
    """The first node that two paths to the same end share."""
    shared = set(pb)
    return next(n for n in pa if n in shared)


def _junction_on(path: list[int], adj: Adjacency) -> int:
    """The first branching node along ``path`` after its start (its end when none)."""
    return next((n for n in path[1:] if len(adj.get(n, [])) >= 3), path[-1])
