"""The procedural test characters (tests/support/characters.py): closed meshes of the asked size."""

import numpy as np
import pytest

from tests.support import characters


@pytest.mark.parametrize("name", characters.NAMES)
def test_character_is_closed_outward_and_on_the_ground(name):
    ch = characters.build(name, faces=15_000)
    mesh = ch.mesh
    assert mesh.is_watertight and mesh.is_winding_consistent
    assert mesh.volume > 0  # outward normals
    assert 10_000 <= len(mesh.faces) <= 20_000
    assert abs(mesh.vertices[:, 2].min()) < 1e-3 * np.linalg.norm(mesh.extents)
    # The mesh lies on the zero set of the signed distance, which is mirror-symmetric (x -> -x,
    # the character facing -Y); each named end lies on the surface; every limb has vertices.
    f = characters.sdf(name)
    size = np.linalg.norm(mesh.extents)
    assert np.abs(f(mesh.vertices)).max() < 0.005 * size
    assert np.abs(f(mesh.vertices * [-1, 1, 1])).max() < 0.005 * size
    gap = np.abs(f(np.array(list(ch.ends.values()))))
    assert gap.max() < 0.01 * size, dict(zip(ch.ends, gap.round(4)))
    assert set(np.unique(ch.labels)) == set(range(len(ch.limbs)))
    assert ch.subtree("spine") == set(ch.limbs)
    # Points just inside the surface are inside.
    assert (f(mesh.vertices - 0.003 * size * mesh.vertex_normals) < 0).mean() > 0.99


def test_face_count_follows_the_request():
    small, large = characters.make("cow", 12_000), characters.make("cow", 90_000)
    assert 9_000 <= len(small.faces) <= 15_000
    assert 70_000 <= len(large.faces) <= 100_000
    assert abs(small.volume - large.volume) < 0.02 * large.volume
