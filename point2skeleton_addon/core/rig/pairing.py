"""Mirrored pairs and names of the rig's chains: which chains are twins (tips and roots mirror
each other across the plane x = 0), which pair by side alone (a stride's legs, an arm raised),
and the chains' names (``arm.L``, ``leg2.R``, ``tail``) from their roles.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

MIRROR_TOLERANCE = 0.08  # tips this fraction of the diagonal from each other's mirror image pair up
MIRROR_ROOT = 0.25  # chains are twins only where their roots, too, are mirror images this close
# a mirrored pair takes the first of its two roles
ROLE_ORDER = ("leg", "ear", "arm", "jaw", "limb", "tail", "toe", "finger")
STUB = 0.5  # a chain shorter than this share of the longest of its role is named after the others
SIDE_ROOT = (
    0.02  # two unpaired legs pair by side where their roots are 2 of this share of the width apart across the plane
)
ARM_ROOT = 0.2  # unpaired limbs whose roots are this share of the width off the plane, one each side, are arms
ARM_REACH = 0.25  # ... where they reach this share of the spine's reach from the hips to the head
DIGITS = {"leg": "toe", "arm": "finger", "toe": "toe", "finger": "finger"}  # the role of a branch leaving each


@dataclass
class Chain:
    """One chain of bones: Reeb ``nodes`` from where it leaves its ``parent`` chain (at the
    parent's node ``attach``) to its ``tip`` ``(3,)`` (an extremity vertex, or the last node's
    centroid); its role, name, mirror chain (-1 for none), the ``extra`` nodes off its path
    weighted as one of its own nodes (``{node: chain node}``: the rump before a tail as the
    first, the torso on the far side of a junction as the junction), and whether it is its
    mirror chain's twin (their roots mirror each other too, so that they share one line and
    its joints), and whether it is an arm that starts with a shoulder bone (``shoulders``)."""

    nodes: list[int]
    tip: np.ndarray
    parent: int = -1
    attach: int = -1
    role: str = "limb"
    name: str = ""
    mirror: int = -1
    extra: dict[int, int] = field(default_factory=dict)
    twin: bool = False
    shoulder: bool = False


def pair_and_name(chains: list[Chain], diag: float, width: float, pos: np.ndarray) -> None:
    """Name the chains in place: mirrored pairs share a base name with ``.L`` (+X) / ``.R``.
    Twins, whose tips and roots (the first of their Reeb nodes at ``pos``) both mirror each
    other, hang from the same place (the one nearer the root) and share one line
    (``Chain.twin``); then the chains left whose tips alone mirror each other are paired by
    name only (a foot's branch whose tip mirrors a whole leg's keeps its leg and its own
    line); others are numbered by role, in order, stubs (shorter than STUB of the longest of
    their role) after the others."""
    tips = np.array([c.tip for c in chains])
    chain_pairs = mirror_pairs(tips, diag, width, np.array([pos[c.nodes[0]] for c in chains]))
    for i, j in chain_pairs.items():
        chains[i].twin = True
        if chains[i].parent != chains[j].parent and _ancestor(chains, chains[i].parent, chains[j].parent):
            chains[j].parent, chains[j].attach = chains[i].parent, chains[i].attach
    rest = np.array([i for i in range(len(chains)) if i not in chain_pairs], dtype=np.int64)
    for i, j in mirror_pairs(tips[rest], diag, width).items():
        chain_pairs[int(rest[i])] = int(rest[j])
    sided = side_pairs(chains, chain_pairs, width, pos)  # told left from right by their roots
    for i, c in enumerate(chains):  # each chain after its parent: a digit of a digit is one too
        j = chain_pairs.get(i, -1)
        if j > i and "spine" not in (c.role, chains[j].role):
            c.role = chains[j].role = min((c.role, chains[j].role), key=ROLE_ORDER.index)
        if c.parent >= 0 and chains[c.parent].role in DIGITS and c.role != "spine":
            c.role = DIGITS[chains[c.parent].role]
    counters: dict[str, int] = {}
    reach = np.array([float(np.linalg.norm(c.tip - pos[c.nodes[0]])) for c in chains])
    _bumps_are_limbs(chains, chain_pairs, reach)
    longest = {r: reach[[c.role == r for c in chains]].max() for r in {c.role for c in chains}}
    stub = [reach[i] < STUB * longest[c.role] for i, c in enumerate(chains)]
    for i in sorted(range(len(chains)), key=lambda k: (stub[k], k)):  # a stub (a shoulder's bump) after the limbs
        c = chains[i]
        if c.name:
            continue
        j = chain_pairs.get(i, -1)
        if c.role == "spine":
            c.name = "spine"
            continue
        if j >= 0 and chains[j].role != "spine" and not chains[j].name:
            c.role = chains[j].role = min((c.role, chains[j].role), key=ROLE_ORDER.index)
            n = counters.get(c.role, 0)
            counters[c.role] = n + 1
            base = c.role if n == 0 else f"{c.role}{n + 1}"
            xi, xj = (sided[k] if k in sided else chains[k].tip[0] for k in (i, j))
            left, right = (i, j) if xi > xj else (j, i)
            chains[left].name, chains[right].name = f"{base}.L", f"{base}.R"
            chains[left].mirror, chains[right].mirror = right, left
        else:
            n = counters.get(c.role + "_", 0)
            counters[c.role + "_"] = n + 1
            c.name = c.role if n == 0 else f"{c.role}{n + 1}"


def _bumps_are_limbs(chains: list[Chain], pairs: dict[int, int], reach: np.ndarray) -> None:
    """In place: arms (a mirrored pair's, or one alone) that reach, both, under STUB as far as
    the longest arm are bumps (a shoulder's muscles, found on some grids and not on others),
    limbs; so are the chains that leave them and would be fingers."""
    arms = np.array([c.role == "arm" for c in chains])
    if not arms.any():
        return
    partner = np.array([pairs.get(i, i) for i in range(len(chains))])
    bumps = arms & (np.maximum(reach, reach[partner]) < STUB * reach[arms].max())
    for c, bump in zip(chains, bumps.tolist()):
        if bump or (c.role == "finger" and c.parent >= 0 and bumps[c.parent]):
            c.role = "limb"


def side_pairs(chains: list[Chain], paired: dict[int, int], width: float, pos: np.ndarray) -> dict[int, float]:
    """Pairs by role and side of the chains not in ``paired``, which is updated in place
    (``{i: j}`` both ways); returns the x by which each chain of those pairs was told left (the
    larger) from right. Where exactly group unpaired legs leave the same chain with their roots
    (their first Reeb nodes at ``pos``) 2 SIDE_ROOT of the ``width`` apart across the mirror
    plane x = 0 (a stride twists the hips, so that both roots may lie on one side of it); where
    unpaired arms or limbs leave the spine, one on each side of it ARM_ROOT of the width off
    it, by its root (arms from the shoulders, not a bump on the chest) or else by its tip (an arm
    whose rings part from the chest's middle, reaching across it, its tip above the hips), each
    reaching, from where it leaves the spine, ARM_REACH as far as the spine does; of several
    on one side, one sided by its root first, then the one reaching farthest: the group become
    arms. In a stride the limbs are no mirror images in position (one leg forward, the other
    back, a hand raised), yet a walker still has a left and a right one."""
    out: dict[int, float] = {}
    root_x = np.array([pos[c.nodes[0], 0] for c in chains])
    tip_x = np.array([c.tip[0] for c in chains])
    tip_z = np.array([c.tip[2] for c in chains])
    reach = np.array([np.linalg.norm(c.tip - pos[c.nodes[0]]) for c in chains])
    # how far each reaches from where it leaves its parent (an arm whose upper part the rings
    # gave to the torso starts at its elbow, yet reaches from the shoulder)
    span = np.array([np.linalg.norm(c.tip - pos[c.attach if c.attach >= 0 else c.nodes[0]]) for c in chains])
    for role, roles in (("leg", ("leg",)), ("arm", ("arm", "limb"))):
        free = [i for i, c in enumerate(chains) if c.role in roles and i not in paired and c.parent >= 0]
        for parent in sorted({chains[i].parent for i in free}):
            group = [i for i in free if chains[i].parent == parent]
            if role == "arm" and chains[parent].role != "spine":
                continue
            if role == "leg":
                if len(group) == 2 and abs(root_x[group[0]] - root_x[group[1]]) > 2 * SIDE_ROOT * width:
                    _sided(chains, paired, out, group, root_x, role)
                continue
            by_root = np.abs(root_x[group]) > ARM_ROOT * width
            x = root_x.copy()
            x[group] = np.where(by_root, root_x[group], tip_x[group])
            # an arm reaches ARM_REACH as far as the spine, and one sided by its tip reaches up
            # from the hips (not a bump on a quadruped's chest, nor an ear)
            hips = pos[chains[parent].nodes[0]]
            long = span[group] >= ARM_REACH * np.linalg.norm(chains[parent].tip - hips)
            up = tip_z[group] > hips[2]
            group = [i for i, ok in zip(group, long & (by_root | up)) if ok]
            by_root = np.abs(root_x[group]) > ARM_ROOT * width
            # per side, a chain whose root is off the plane first, then the one reaching farthest
            rank = [group[k] for k in np.lexsort((-reach[group], ~by_root))]
            ends = [next((i for i in rank if abs(x[i]) > ARM_ROOT * width and x[i] * side > 0), -1) for side in (1, -1)]
            if min(ends) >= 0:
                _sided(chains, paired, out, ends, x, role)
    return out


def _sided(
    chains: list[Chain], paired: dict[int, int], out: dict[int, float], two: list[int], x: np.ndarray, role: str
) -> None:
    """Pair the chains ``two`` in ``paired`` with ``role``, each told apart by its ``x``."""
    i, j = two
    paired[i], paired[j] = j, i
    out[i], out[j] = float(x[i]), float(x[j])
    chains[i].role = chains[j].role = role


def _ancestor(chains: list[Chain], a: int, b: int) -> bool:
    """Whether chain ``a`` is ``b`` or one of its ancestors."""
    while b >= 0:
        if a == b:
            return True
        b = chains[b].parent
    return False


def mirror_pairs(tips: np.ndarray, diag: float, width: float, roots: np.ndarray | None = None) -> dict[int, int]:
    """Chains whose tips mirror each other (x -> -x), greedily closest first: {i: j} both ways.
    With ``roots`` ``(n, 3)`` (where each chain starts), their roots must mirror each other too,
    within MIRROR_ROOT of the diagonal ``diag``, and count in which pairs are closest."""
    n = len(tips)
    if n < 2:
        return {}
    d = np.linalg.norm(tips[:, None] - (tips * [-1, 1, 1])[None], axis=-1)
    side = tips[:, 0]
    ok = (side[:, None] * side[None] < 0) & (np.abs(side)[:, None] > 0.05 * width)
    d = np.where(ok & (d < MIRROR_TOLERANCE * diag), d, np.inf)
    if roots is not None:
        dr = np.linalg.norm(roots[:, None] - (roots * [-1, 1, 1])[None], axis=-1)
        d = np.where(dr <= MIRROR_ROOT * diag, d + dr, np.inf)
    pairs: dict[int, int] = {}
    for k in np.argsort(d, axis=None).tolist():
        i, j = divmod(k, n)
        if not np.isfinite(d[i, j]):
            break
        if i not in pairs and j not in pairs:
            pairs[i], pairs[j] = j, i
    return pairs
