"""The Skin-modifier handoff: one root per connected part of a skeletal mesh, for Blender's
Skin modifier and its Create Armature."""

from __future__ import annotations

import networkx as nx
import numpy as np

from ..skeleton.skeletal_mesh import SkeletalMesh


def component_roots(skel: SkeletalMesh) -> np.ndarray:
    """One vertex per connected part of the skeletal mesh: its largest sphere ``(P,)`` int64."""
    g = nx.Graph()
    g.add_nodes_from(range(skel.num_vertices))
    g.add_edges_from(skel.all_edges().tolist())
    return np.array([max(c, key=lambda n: skel.radii[n]) for c in nx.connected_components(g)], dtype=np.int64)
