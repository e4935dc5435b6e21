"""Standard bone names from the chains' roles: Rigify's metarig names, Mixamo's, or the generic
ones (``spine.001``, ``arm.L``, ``leg2.L.002``).

The chains' roles (``chains``) are read in the canonical frame (up +Z, facing -Y, the
character's left on +X): the spine runs from the hips to the head, ``.L`` is the character's
left; of two pairs of legs the front one (toward -Y) is a quadruped's forelegs.
"""

from __future__ import annotations

from .chains import Chain

# Per role, the names of a chain's bones from where it leaves the body; a chain with fewer bones
# takes the last ones but the tip's (a 3-bone arm: upper arm, forearm, hand).
# Whether the first part is optional: a 3-bone arm has no shoulder, a 3-bone leg no toe.
RIGIFY = {
    "arm": (("shoulder", "upper_arm", "forearm", "hand"), True),
    "leg": (("thigh", "shin", "foot", "toe"), False),
    "foreleg": (("front_thigh", "front_shin", "front_foot", "front_toe"), False),
}
MIXAMO = {
    "arm": (("Shoulder", "Arm", "ForeArm", "Hand"), True),
    "leg": (("UpLeg", "Leg", "Foot", "ToeBase"), False),
    "foreleg": (("Shoulder", "Arm", "ForeArm", "Hand"), True),  # Mixamo's forelegs are its arms
}


def _limb_names(parts: tuple[str, ...], optional_first: bool, count: int, first: bool = False) -> list[str]:
    """``count`` names from ``parts`` (the first skipped when optional and there are too few,
    unless ``first``: the chain starts with that part), further bones numbered after the last part."""
    if first and count > 1:
        return [parts[0], *_limb_names(parts[1:], False, count - 1)]
    names = list(parts[1:] if optional_first and count < len(parts) else parts)[:count]
    return names + [f"{names[-1]}#{k}" for k in range(1, count - len(names) + 1)]


def _mixamo_spine(count: int) -> list[str]:
    """Hips, Spine, Spine1 ..., Neck, Head for a spine of ``count`` bones, hips first."""
    if count == 1:
        return ["Hips"]
    if count == 2:
        return ["Hips", "Head"]
    middle = count - 3 if count >= 4 else count - 2
    spine = ["Spine"] + [f"Spine{k}" for k in range(1, middle)]
    return ["Hips", *spine, *(["Neck"] if count >= 4 else []), "Head"]


def _kind(chains: list[Chain], i: int) -> str:
    """``"arm"``, ``"leg"`` or ``"foreleg"`` for the first pair of arms and the first two pairs
    of legs (of two, the pair toward -Y is the forelegs), else ``""``."""
    c = chains[i]
    base = c.name.split(".")[0]
    if c.mirror < 0:
        return ""
    if c.role == "arm" and base == "arm":
        return "arm"
    if c.role != "leg" or base not in ("leg", "leg2"):
        return ""
    y = {
        b: [o.tip[1] for o in chains if o.role == "leg" and o.mirror >= 0 and o.name.split(".")[0] == b]
        for b in ("leg", "leg2")
    }
    if not y["leg"] or not y["leg2"]:
        return "leg"
    other = "leg2" if base == "leg" else "leg"
    return "foreleg" if sum(y[base]) / len(y[base]) < sum(y[other]) / len(y[other]) else "leg"


def bone_names(chains: list[Chain], counts: list[int], naming: str, prefix: str = "") -> list[list[str]]:
    """Each chain's bone names (``counts[i]`` bones for chain ``i``) in ``naming``
    (``"RIGIFY"``, ``"MIXAMO"`` or ``"GENERIC"``), ``prefix`` before every Mixamo name."""
    out = []
    for i, (c, n) in enumerate(zip(chains, counts)):
        generic = [c.name if b == 0 else f"{c.name}.{b:03d}" for b in range(n)]
        kind = _kind(chains, i)
        side = c.name[-2:] if c.name[-2:] in (".L", ".R") else ""
        if naming == "RIGIFY":
            if kind:
                names = _limb_names(*RIGIFY[kind], n, c.shoulder)
                names = [_numbered(m, side, ".{:03d}") for m in names]
            else:
                names = generic
        elif naming == "MIXAMO":
            word = {".L": "Left", ".R": "Right", "": ""}[side]
            if c.role == "spine":
                names = _mixamo_spine(n)
            elif kind:
                names = [word + m for m in _limb_names(*MIXAMO[kind], n, c.shoulder)]
                names = [_numbered(m, "", "{}") for m in names]
            elif c.role in ("tail", "ear") and c.name in ("tail", "ear.L", "ear.R"):
                base = word + c.role.title()
                names = [base if b == 0 else f"{base}{b}" for b in range(n)]
            else:
                names = generic
            names = [prefix + m for m in names]
        else:
            names = generic
        out.append(names)
    return out


def _numbered(name: str, side: str, number: str) -> str:
    """``"hand#2"`` with side ``".L"`` as ``"hand.L.002"`` (``number`` ``".{:03d}"``), or
    ``"LeftHand#2"`` as ``"LeftHand2"`` (``"{}"``)."""
    base, _, k = name.partition("#")
    return base + side + (number.format(int(k)) if k else "")
