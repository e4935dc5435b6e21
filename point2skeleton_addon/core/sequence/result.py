"""The results of a skeleton across poses: ``SkeletalSequence`` (one skeletal mesh, its spheres
placed in every pose) and ``SequenceRig`` (bones, per-pose bone transforms and skin weights).

Made for a front end that shows one skeleton object with a shape key per pose and one armature
with a keyframe per pose: the links are the same in every pose and sphere ``k`` is the same part
of the body in each, so pose ``p``'s shape key is ``centers[p]``; bone ``b``'s pose matrix in
pose ``p`` is ``transforms[p, b]`` applied to its rest matrix (rest: the reference pose).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..skeleton.skeletal_mesh import SkeletalMesh


@dataclass
class SequenceRig:
    """Bones ``(B,)`` at rest in the reference pose: heads, tails ``(B, 3)`` float64, parents
    ``(B,)`` int64 (-1 for a root), names; ``transforms`` ``(P, B, 4, 4)`` float64, the rigid
    motion of each bone from the reference pose to each pose (``x -> T x`` in homogeneous
    coordinates); ``weights`` ``(V, B)`` float32, each vertex's skin weights (at most 4 non-zero,
    non-negative, summing to 1); ``errors`` ``(P,)`` float64, the posed rig's mean vertex
    distance to each pose, a fraction of the reference pose's bounding-box diagonal."""

    heads: np.ndarray
    tails: np.ndarray
    parents: np.ndarray
    names: list[str]
    transforms: np.ndarray
    weights: np.ndarray
    errors: np.ndarray

    def posed(self, rest: np.ndarray, pose: int) -> np.ndarray:
        """The rest vertices ``(V, 3)`` skinned into pose ``pose`` (linear blend skinning) ``(V, 3)``."""
        t = self.transforms[pose]  # (B, 4, 4)
        moved = np.einsum("bij,vj->vbi", t[:, :3, :3], rest) + t[None, :, :3, 3]  # (V, B, 3)
        return np.einsum("vb,vbi->vi", self.weights.astype(np.float64), moved)


@dataclass
class SkeletalSequence:
    """One skeletal mesh in ``P`` poses: ``centers`` ``(P, N, 3)`` float64 and ``radii``
    ``(P, N)`` float32 per pose, ``edges`` ``(E, 2)`` and ``faces`` ``(F, 3)`` int64 shared by
    all; ``reference`` the pose the skeleton was made in; ``correspondence`` "vertices" or
    "registration" (how it was carried); ``rig`` when asked for."""

    centers: np.ndarray
    radii: np.ndarray
    edges: np.ndarray
    faces: np.ndarray
    reference: int
    correspondence: str
    rig: SequenceRig | None = None

    def __post_init__(self) -> None:
        self.centers = np.asarray(self.centers, np.float64)
        self.radii = np.asarray(self.radii, np.float32)
        self.edges = np.asarray(self.edges, np.int64).reshape(-1, 2)
        self.faces = np.asarray(self.faces, np.int64).reshape(-1, 3)

    @property
    def poses(self) -> int:
        return len(self.centers)

    def pose(self, p: int) -> SkeletalMesh:
        """The skeletal mesh of pose ``p``."""
        return SkeletalMesh(self.centers[p], self.radii[p], self.edges, self.faces)

    def save(self, path: str | Path) -> Path:
        """Write an ``.npz``: centers ``(P, N, 3)``, radii ``(P, N)``, edges, faces, reference;
        with a rig also bone_heads, bone_tails ``(B, 3)``, bone_parents ``(B,)``, bone_names,
        bone_transforms ``(P, B, 4, 4)``, weights ``(V, B)`` and rig_errors ``(P,)``."""
        path = Path(path)
        if path.suffix.lower() != ".npz":
            raise InputError(f"a skeleton sequence is written as .npz, not '{path.suffix}'")
        path.parent.mkdir(parents=True, exist_ok=True)
        arrays = {
            "centers": self.centers,
            "radii": self.radii,
            "edges": self.edges,
            "faces": self.faces,
            "reference": np.int64(self.reference),
        }
        if self.rig is not None:
            arrays |= {
                "bone_heads": self.rig.heads,
                "bone_tails": self.rig.tails,
                "bone_parents": self.rig.parents,
                "bone_names": np.array(self.rig.names, dtype=str),
                "bone_transforms": self.rig.transforms,
                "weights": self.rig.weights,
                "rig_errors": self.rig.errors,
            }
        np.savez(path, **arrays)
        return path
