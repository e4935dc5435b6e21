"""Faces wound against their neighbours are turned to match (``core.face_orientation``)."""

import numpy as np
import pytest
import trimesh

from point2skeleton_addon.core import SkeletonizeOptions, skeletonize
from point2skeleton_addon.core.surface.face_orientation import orient_faces
from tests.support.shapes import capsule_mesh
from tools import metrics


def _flip_some(vertices: np.ndarray, faces: np.ndarray, share: float, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """``faces`` with a random ``share`` of them wound the other way (``metrics.flip_faces``), and which."""
    faces = np.asarray(faces, np.int64)
    out = np.asarray(metrics.flip_faces(trimesh.Trimesh(vertices, faces, process=False), share, seed).faces)
    return out, (out != faces).any(1)


def _normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    v = np.asarray(vertices)
    n = np.cross(v[faces[:, 1]] - v[faces[:, 0]], v[faces[:, 2]] - v[faces[:, 0]])
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def test_a_consistent_mesh_is_left_as_it_is():
    mesh = capsule_mesh()
    faces, turned = orient_faces(mesh.vertices, mesh.faces)
    assert turned == 0 and np.array_equal(faces, mesh.faces)


@pytest.mark.parametrize("share", [0.1, 0.4])
def test_the_faces_wound_against_their_neighbours_are_turned(share):
    mesh = capsule_mesh()
    faces, flipped = _flip_some(mesh.vertices, mesh.faces, share)
    fixed, turned = orient_faces(mesh.vertices, faces)
    assert turned == flipped.sum()
    assert (np.einsum("ij,ij->i", _normals(mesh.vertices, fixed), mesh.face_normals) > 0.99).all()


def test_a_triangle_soup_is_read_welded():
    """Each face with its own three corners (an STL's soup): adjacency by position."""
    mesh = capsule_mesh()
    faces, flipped = _flip_some(mesh.vertices, mesh.faces, 0.2)
    soup = np.asarray(mesh.vertices)[faces].reshape(-1, 3)
    fixed, turned = orient_faces(soup, np.arange(len(soup)).reshape(-1, 3))
    assert turned == flipped.sum()
    assert (np.einsum("ij,ij->i", _normals(soup, fixed), mesh.face_normals) > 0.99).all()


def test_each_patch_keeps_its_majority_winding():
    """A hollow ball: the outer wall wound outwards, the inner wall inwards (into the cavity, away
    from the solid), as modelled; a tenth of each flipped. Each wall is turned back to its own
    majority: the inner wall is not turned outwards."""
    outer = trimesh.creation.icosphere(3, radius=1.0)
    inner = trimesh.creation.icosphere(3, radius=0.8)
    inner_faces = np.asarray(inner.faces)[:, ::-1] + len(outer.vertices)  # wound into the cavity
    vertices = np.vstack([outer.vertices, inner.vertices])
    modelled = np.vstack([outer.faces, inner_faces])
    faces, flipped = _flip_some(vertices, modelled, 0.1)
    fixed, turned = orient_faces(vertices, faces)
    assert turned == flipped.sum() and np.array_equal(fixed, modelled)


def test_faces_on_a_non_manifold_edge_are_oriented_over_their_manifold_edges():
    """A fin (two triangles) standing on a box's top edge: that edge has three faces, so it joins
    no patch; the box and the fin are each made consistent."""
    box = trimesh.creation.box()
    v = np.vstack([box.vertices, [[0.0, 0.0, 1.0]]])
    top = [i for i in range(8) if v[i, 2] > 0]
    a, b = top[0], next(i for i in top[1:] if np.count_nonzero(v[i] != v[top[0]]) == 1)  # one top edge
    fin = np.array([[a, b, 8], [b, a, 8]])  # two-sided fin: its own patch once the edge is shared by three
    faces = np.vstack([box.faces, fin])
    flipped = np.isin(np.arange(len(faces)), [0, 3, 7])  # three of the box's twelve faces
    faces[flipped] = faces[flipped][:, ::-1]
    fixed, turned = orient_faces(v, faces)
    assert (np.einsum("ij,ij->i", _normals(v, fixed[:12]), box.face_normals) > 0.99).all()
    assert turned == 3 and np.array_equal(fixed[12:], fin)


def test_a_mesh_with_flipped_faces_gets_the_skeleton_of_the_mesh_wound_right():
    """A tenth of the capsule's faces flipped: a warning counts them, and the skeleton is the
    consistent mesh's (with them as they were: a body of triangles, few centers on the axis)."""
    mesh = capsule_mesh()
    faces, flipped = _flip_some(mesh.vertices, mesh.faces, 0.1)
    bad = trimesh.Trimesh(mesh.vertices, faces, process=False)
    with pytest.warns(UserWarning, match=f"{flipped.sum()} of {len(faces)} faces are wound against"):
        skel = skeletonize(bad, options=SkeletonizeOptions(seed=0))
    clean = skeletonize(mesh, options=SkeletonizeOptions(seed=0))
    assert np.array_equal(skel.centers, clean.centers) and np.array_equal(skel.edges, clean.edges)
    assert not len(skel.faces)
