"""Analytic shapes the engine tests share (surface samples, in arbitrary units)."""

from __future__ import annotations

import numpy as np
import trimesh


def capsule_mesh(radius: float = 0.25, length: float = 1.6) -> trimesh.Trimesh:
    """A capsule along x, centered at the origin (cylinder part from -length/2 to length/2)."""
    mesh = trimesh.creation.capsule(height=length, radius=radius, count=[32, 32])
    mesh.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
    return mesh


def mesh_samples(mesh: trimesh.Trimesh, n: int = 2000, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Area-weighted surface samples ``(n, 3)`` of a mesh and their face normals ``(n, 3)``."""
    pts, face = trimesh.sample.sample_surface(mesh, n, seed=seed)
    return np.asarray(pts), np.asarray(mesh.face_normals)[face]


def capsule_points(n: int = 4000, radius: float = 0.25, length: float = 1.6, seed: int = 0) -> np.ndarray:
    """Surface samples ``(n, 3)`` of a capsule along x, centered at the origin."""
    return trimesh.sample.sample_surface(capsule_mesh(radius, length), n, seed=seed)[0]


def box_points(extents, n: int = 4000, seed: int = 0) -> np.ndarray:
    """Surface samples ``(n, 3)`` of an axis-aligned box centered at the origin."""
    return trimesh.sample.sample_surface(trimesh.creation.box(extents=extents), n, seed=seed)[0]


def torus_arc_points(n: int = 4000, major: float = 1.0, minor: float = 0.05, seed: int = 0, normals: bool = False):
    """Surface samples ``(n, 3)`` of a thin tube bent into three quarters of a circle in the xy
    plane; with ``normals``, also their outward unit normals ``(n, 3)``."""
    rng = np.random.default_rng(seed)
    u = rng.uniform(0, 1.5 * np.pi, n)
    v = rng.uniform(0, 2 * np.pi, n)
    ring = major + minor * np.cos(v)
    pts = np.column_stack([ring * np.cos(u), ring * np.sin(u), minor * np.sin(v)])
    if not normals:
        return pts
    return pts, np.column_stack([np.cos(v) * np.cos(u), np.cos(v) * np.sin(u), np.sin(v)])


def u_shape() -> trimesh.Trimesh:
    """A U of three boxes: arms at x = +-0.6 (0.3 thick, 1.5 tall) on a base along x."""
    arms = [trimesh.creation.box(extents=[0.3, 0.3, 1.5]) for _ in range(2)]
    arms[0].apply_translation([-0.6, 0, 0.75])
    arms[1].apply_translation([0.6, 0, 0.75])
    base = trimesh.creation.box(extents=[1.5, 0.3, 0.3])
    return trimesh.boolean.union([*arms, base], engine="manifold")


def plate_mesh(extents=(2.0, 1.2, 0.04)) -> trimesh.Trimesh:
    """A thin axis-aligned box (a plate) centered at the origin."""
    return trimesh.creation.box(extents=list(extents))


def pieces(skel) -> int:
    """Connected pieces of a skeletal mesh (curve edges and face sides), isolated spheres included."""
    import networkx as nx

    g = nx.Graph()
    g.add_nodes_from(range(len(skel.centers)))
    g.add_edges_from(np.asarray(skel.edges).reshape(-1, 2).tolist())
    f = np.asarray(skel.faces).reshape(-1, 3)
    g.add_edges_from(f[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2).tolist())
    return nx.number_connected_components(g)


def curve_share(skel) -> float:
    """Curve edges over all links (curve edges plus distinct face sides)."""
    f = np.asarray(skel.faces).reshape(-1, 3)
    sides = len(np.unique(np.sort(f[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1), axis=0)) if len(f) else 0
    return len(skel.edges) / max(1, len(skel.edges) + sides)


FINGERS_X = (-0.33, -0.11, 0.11, 0.33)  # hand_mesh's finger axes (x; along z), radius FINGER_RADIUS
FINGER_RADIUS = 0.09  # 0.04 between neighbouring fingers: under the spacing of 2000 samples (0.047)


def hand_mesh() -> trimesh.Trimesh:
    """A mitten of a hand, 0.9 x 0.25 x 1.0 (z from -0.5 to 0.5), with four fingers held together
    (capsules along z from the palm's top, 0.04 apart)."""
    parts = [trimesh.creation.box([0.9, 0.25, 1.0])]
    for x, length in zip(FINGERS_X, (0.6, 0.75, 0.7, 0.5), strict=True):
        finger = trimesh.creation.capsule(height=length, radius=FINGER_RADIUS, count=[16, 16])
        parts.append(finger.apply_translation([x, 0.0, 0.5 + length / 2]))
    return trimesh.boolean.union(parts, engine="manifold")
