"""The rig's data: ``Bones`` (heads, tails, rolls, parents, names) and ``Rig`` (the bones, the
chains and the skin weights of the mesh's vertices)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class Bones:
    """Bones ``(B,)``: heads and tails ``(B, 3)``, the up vectors ``(B, 3)`` that fix their roll,
    radii at head and tail ``(B, 2)``, parent index ``(B,)`` (-1 for none), names, the chain
    index of each bone, and whether it deforms ``(B,)`` bool. Units are the mesh's."""

    heads: np.ndarray
    tails: np.ndarray
    ups: np.ndarray
    radii: np.ndarray
    parents: np.ndarray
    names: list[str]
    chains: np.ndarray
    deform: np.ndarray

    def __len__(self) -> int:
        return len(self.heads)


@dataclass
class Rig:
    """The bones, the skin weights ``(V, B)`` float32 of the mesh's vertices (rows sum to 1),
    each vertex's chain ``(V,)`` int, each chain's name (``"spine"``, ``"arm.L"``, ...), role
    (``"spine" "leg" "arm" "tail" "ear" "jaw" "limb" "toe" "finger"``), parent chain ``(C,)`` (-1 for the spine),
    the bone of the parent chain it hangs from ``(C,)`` (-1 for the spine), its extremity
    ``(C, 3)``, and the character's up and facing ``(3,)`` unit vectors (the rig's canonical
    frame: up +Z, facing -Y, in the mesh's coordinates); ``roles`` maps each bone's generic
    name (its role: ``spine.001``, ``arm.L.002``, ``leg2.R``) to its name, and ``namings`` each
    naming scheme's (``"RIGIFY"``, ``"MIXAMO"`` without its prefix, ``"GENERIC"``) map of the same."""

    bones: Bones
    weights: np.ndarray
    vertex_chain: np.ndarray
    chain_names: list[str]
    chain_roles: list[str]
    chain_parents: np.ndarray
    chain_parent_bone: np.ndarray
    extremities: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    up: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))
    forward: np.ndarray = field(default_factory=lambda: np.array([0.0, -1.0, 0.0]))
    roles: dict[str, str] = field(default_factory=dict)
    namings: dict[str, dict[str, str]] = field(default_factory=dict)

    def allowed(self) -> np.ndarray:
        """``(V, B)`` bool: the bones a vertex may follow: its chain's and, for a limb, the
        parent bone it hangs from and the rest of that bone's chain (the skin where a limb
        leaves the body, an arm's above the armpit, blends into the body's bones there)."""
        b = self.bones
        ok = b.chains[None, :] == self.vertex_chain[:, None]
        ok |= b.chains[None, :] == self.chain_parents[self.vertex_chain][:, None]
        pb = self.chain_parent_bone[self.vertex_chain]
        rows = np.flatnonzero(pb >= 0)
        ok[rows, pb[rows]] = True
        return ok
