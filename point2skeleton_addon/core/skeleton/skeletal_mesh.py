"""The ``SkeletalMesh`` result type and its file formats (.npz, .obj, .ply)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError, readable_file

SKELETON_FORMATS = (".npz", ".obj", ".ply")


def face_edges(faces: np.ndarray) -> np.ndarray:
    """The ``(3F, 2)`` sorted edges of ``faces`` ``(F, 3)``, with repeats."""
    e = faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    return np.sort(e, axis=1)


@dataclass
class SkeletalMesh:
    """Skeletal spheres connected by curve edges and sheet triangles, in world units.

    centers ``(N, 3)`` float64 (a scan in georeferenced coordinates, hundreds of kilometres from
    its origin, keeps its millimetres; float32 would round them to decimetres), radii ``(N,)``
    float32, edges ``(E, 2)`` int64 (1D curve segments
    that belong to no face), faces ``(F, 3)`` int64 (2D sheet triangles). ``envelope_radii``
    ``(N,)`` float32 or None: the radii the envelope gives the spheres, fitted to the input's
    surface by ``skeletonize`` (the spheres themselves stay maximal inscribed balls); None: the
    radii. They live with the object (and a Blender skeleton's ``envelope_radius`` attribute),
    not in its files.
    """

    centers: np.ndarray
    radii: np.ndarray
    edges: np.ndarray = field(default_factory=lambda: np.empty((0, 2), np.int64))
    faces: np.ndarray = field(default_factory=lambda: np.empty((0, 3), np.int64))
    envelope_radii: np.ndarray | None = None

    def __post_init__(self) -> None:
        self.centers = np.asarray(self.centers, dtype=np.float64).reshape(-1, 3)
        self.radii = np.asarray(self.radii, dtype=np.float32).reshape(-1)
        self.edges = np.asarray(self.edges, dtype=np.int64).reshape(-1, 2)
        self.faces = np.asarray(self.faces, dtype=np.int64).reshape(-1, 3)
        n = len(self.centers)
        if len(self.radii) != n:
            raise InputError(f"the skeletal mesh has {n} centers but {len(self.radii)} radii")
        if self.envelope_radii is not None:
            self.envelope_radii = np.asarray(self.envelope_radii, dtype=np.float32).reshape(-1)
            if len(self.envelope_radii) != n:
                raise InputError(f"the skeletal mesh has {n} centers but {len(self.envelope_radii)} envelope radii")
        for name, idx in (("edges", self.edges), ("faces", self.faces)):
            if idx.size and (idx.min() < 0 or idx.max() >= n):
                raise InputError(f"the skeletal mesh's {name} index a vertex outside 0..{n - 1}")

    @property
    def num_vertices(self) -> int:
        return len(self.centers)

    def all_edges(self) -> np.ndarray:
        """Unique sorted ``(E', 2)`` edges: the curve edges and the faces' edges."""
        e = np.concatenate([np.sort(self.edges, axis=1), face_edges(self.faces)])
        return np.unique(e, axis=0) if len(e) else e

    def save(self, path: str | Path) -> Path:
        """Write ``.npz`` (keys centers, radii, edges, faces), ``.obj`` (radius as the vertex's
        ``w`` coordinate, edges as ``l`` lines) or ``.ply`` (vertex property ``radius``, ``edge``
        and ``face`` elements). The files hold the balls' radii only, not ``envelope_radii``."""
        path = Path(path)
        suffix = path.suffix.lower()
        if suffix not in SKELETON_FORMATS:
            raise InputError(f"cannot write a skeletal mesh as '{suffix}': use one of {', '.join(SKELETON_FORMATS)}")
        path.parent.mkdir(parents=True, exist_ok=True)
        if suffix == ".npz":
            np.savez(path, centers=self.centers, radii=self.radii, edges=self.edges, faces=self.faces)
        elif suffix == ".obj":
            _write_obj(self, path)
        else:
            _write_ply(self, path)
        return path

    @classmethod
    def load(cls, path: str | Path) -> SkeletalMesh:
        """Read a file written by ``save``.

        Raises:
            InputError: unknown suffix, missing file, or not a readable skeletal mesh.
        """
        path, suffix = readable_file(path, SKELETON_FORMATS, "a skeletal mesh")
        try:
            if suffix == ".npz":
                with np.load(path, allow_pickle=False) as d:
                    return cls(d["centers"], d["radii"], d["edges"], d["faces"])
            if suffix == ".obj":
                return _read_obj(path)
            return _read_ply(path)
        except (KeyError, OSError, ValueError, IndexError) as e:
            raise InputError(f"not a readable skeletal mesh: {path} ({e})") from e


def _write_obj(s: SkeletalMesh, path: Path) -> None:
    with open(path, "w") as f:
        f.write("# Point2Skeleton skeletal mesh: v x y z radius\n")
        np.savetxt(f, np.column_stack([s.centers, s.radii]), fmt="v %.15g %.15g %.15g %.7g")
        if len(s.edges):
            np.savetxt(f, s.edges + 1, fmt="l %d %d")
        if len(s.faces):
            np.savetxt(f, s.faces + 1, fmt="f %d %d %d")


def _read_obj(path: Path) -> SkeletalMesh:
    rows: dict[str, list[list[str]]] = {"v": [], "l": [], "f": []}
    for line in path.read_text().splitlines():
        parts = line.split()
        if parts and parts[0] in rows:
            rows[parts[0]].append([p.split("/")[0] for p in parts[1:]])
    v = np.array(rows["v"], dtype=np.float64).reshape(-1, 4)
    e = np.array(rows["l"], dtype=np.int64).reshape(-1, 2) - 1
    f = np.array(rows["f"], dtype=np.int64).reshape(-1, 3) - 1
    return SkeletalMesh(v[:, :3], v[:, 3], e, f)


def _write_ply(s: SkeletalMesh, path: Path) -> None:
    from plyfile import PlyData, PlyElement

    vert = np.empty(len(s.centers), dtype=[("x", "f8"), ("y", "f8"), ("z", "f8"), ("radius", "f4")])
    vert["x"], vert["y"], vert["z"] = s.centers.T
    vert["radius"] = s.radii
    edge = np.empty(len(s.edges), dtype=[("vertex1", "i4"), ("vertex2", "i4")])
    edge["vertex1"], edge["vertex2"] = s.edges.T
    face = np.empty(len(s.faces), dtype=[("vertex_indices", "i4", (3,))])
    face["vertex_indices"] = s.faces
    PlyData(
        [PlyElement.describe(vert, "vertex"), PlyElement.describe(edge, "edge"), PlyElement.describe(face, "face")]
    ).write(str(path))


def _read_ply(path: Path) -> SkeletalMesh:
    from plyfile import PlyData

    ply = PlyData.read(str(path))
    v = ply["vertex"]
    names = {el.name for el in ply.elements}
    e = np.column_stack([ply["edge"]["vertex1"], ply["edge"]["vertex2"]]) if "edge" in names else None
    f = np.vstack(ply["face"]["vertex_indices"]) if "face" in names and len(ply["face"].data) else None
    return SkeletalMesh(
        np.column_stack([v["x"], v["y"], v["z"]]),
        v["radius"],
        e if e is not None else np.empty((0, 2)),
        f if f is not None else np.empty((0, 3)),
    )
