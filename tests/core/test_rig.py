"""The rig from a surface (core.rig): chains, names, roots, weights, on the procedural characters."""

from functools import cache

import numpy as np
import pytest
import trimesh

from point2skeleton_addon.core.errors import InputError
from point2skeleton_addon.core.rig import RigOptions, build_rig, component_roots, implausible_weights
from point2skeleton_addon.core.skeleton.skeletal_mesh import SkeletalMesh
from tests.support import characters
from tests.support.shapes import capsule_mesh

FACES = 15_000


@cache
def character(name):
    return characters.build(name, FACES)


@cache
def rigged(name, **options):
    ch = character(name)
    return build_rig(ch.mesh.vertices, ch.mesh.faces, RigOptions(**options))


def chain_ends(rig):
    return np.array([rig.bones.tails[np.flatnonzero(rig.bones.chains == c)[-1]] for c in range(len(rig.chain_names))])


def diag(ch):
    return float(np.linalg.norm(ch.mesh.extents))


@pytest.mark.parametrize("name", characters.NAMES)
def test_a_chain_ends_at_every_extremity(name):
    ch, rig = character(name), rigged(name)
    ends = np.array(list(ch.ends.values()))
    gap = np.linalg.norm(ends[:, None] - chain_ends(rig)[None], axis=-1).min(1) / diag(ch)
    assert (gap < 0.08).all(), dict(zip(ch.ends, gap.round(3)))


@pytest.mark.parametrize("name", characters.NAMES)
def test_every_vertex_follows_only_its_own_limb(name):
    ch, rig = character(name), rigged(name)
    w = rig.weights
    assert w.shape == (len(ch.mesh.vertices), len(rig.bones))
    assert np.allclose(w.sum(1), 1, atol=1e-5) and (w >= 0).all()
    assert not implausible_weights(rig, w).any()
    # Each chain's bones move (mostly) the character's own limb: few vertices of other limbs
    # carry weight on a limb chain.
    for c, role in enumerate(rig.chain_roles):
        if role == "spine":
            continue
        on = w[:, rig.bones.chains == c].sum(1) > 0.05
        limb = ch.limbs[np.bincount(ch.labels[on], minlength=len(ch.limbs)).argmax()]
        outside = ~np.isin(ch.labels, [ch.limbs.index(x) for x in ch.subtree(limb)])
        assert not outside.any() or on[outside].mean() < 0.03, (rig.chain_names[c], limb, on[outside].mean())


def test_biped_has_a_spine_from_the_hips_to_the_head_and_mirrored_limbs():
    ch, rig = character("human"), rigged("human")
    b = rig.bones
    assert sorted(rig.chain_names) == ["arm.L", "arm.R", "leg.L", "leg.R", "spine"]
    spine = np.flatnonzero(b.chains == rig.chain_names.index("spine"))
    assert b.parents[spine[0]] == -1 and b.names[spine[0]] == "spine"
    assert 0.6 < b.heads[spine[0], 2] < 1.0  # the root at the pelvis
    assert np.linalg.norm(b.tails[spine[-1]] - ch.ends["head"]) < 0.05 * diag(ch)
    for side in ("arm", "leg"):
        left = np.flatnonzero(b.chains == rig.chain_names.index(f"{side}.L"))
        right = np.flatnonzero(b.chains == rig.chain_names.index(f"{side}.R"))
        assert [b.names[i] for i in left] == [n.replace(".R", ".L") for n in (b.names[i] for i in right)]
        assert (b.heads[left, 0] > 0).all()
        assert np.allclose(b.heads[left], b.heads[right] * [-1, 1, 1], atol=1e-9)
        assert np.allclose(b.ups[left], b.ups[right] * [-1, 1, 1], atol=1e-9)  # mirrored rolls
        assert b.names[b.parents[left[0]]].startswith("spine")  # a limb hangs from the spine


def test_quadruped_is_rooted_at_the_hind_legs_with_a_tail_and_ears():
    ch, rig = character("cow"), rigged("cow")
    names = set(rig.chain_names)
    assert {"spine", "tail", "ear.L", "ear.R"} <= names
    assert sum(n.startswith("leg") for n in names) == 4
    root = rig.bones.heads[0]
    hind = [ch.ends["leg.hind.L"], ch.ends["leg.hind.R"]]
    assert abs(root[1] - np.mean([h[1] for h in hind])) < 0.1 * diag(ch)  # above the hind legs
    tail = np.flatnonzero(rig.bones.chains == rig.chain_names.index("tail"))
    assert rig.bones.names[rig.bones.parents[tail[0]]] == "spine"


def test_bone_count_and_length_controls():
    one = rigged("human", limb_bones=1, spine_bones=1)
    per_chain = np.bincount(one.bones.chains)
    assert (per_chain[1:] == 1).all() and per_chain[0] <= 2  # the spine breaks where the arms leave
    many = rigged("human", limb_bones=4, spine_bones=6, min_bone_length=0.0)
    assert len(many.bones) > len(rigged("human").bones)
    long = rigged("human", min_bone_length=0.2)
    limbs = long.bones.chains != long.chain_names.index("spine")  # the spine also breaks where limbs leave
    lengths = np.linalg.norm(long.bones.tails - long.bones.heads, axis=1)[limbs]
    assert lengths.min() >= 0.2 * diag(character("human")) - 1e-9
    capped = rigged("human", max_bones=8)
    assert len(capped.bones) <= 8
    with pytest.raises(InputError, match="max_bones=3"):
        rigged("human", max_bones=3)


def test_root_choice():
    ch = character("human")
    center = rigged("human", root="center").bones.heads[0]
    hips = rigged("human").bones.heads[0]
    assert center[2] > hips[2] + 0.05  # the belt around the chest or belly, above the hips
    head = rigged("human", root=tuple(ch.ends["head"])).bones.heads[0]
    assert np.linalg.norm(head - ch.ends["head"]) < 0.1 * diag(ch)


def test_a_capsule_is_rigged_to_both_ends_and_weighted_along_it():
    mesh = capsule_mesh(0.1, 1.6)
    rig = build_rig(mesh.vertices, mesh.faces)
    gap = np.linalg.norm(np.array([[-0.9, 0, 0], [0.9, 0, 0]])[:, None] - chain_ends(rig)[None], axis=-1).min(1)
    assert (gap < 0.05).all()
    x = mesh.vertices[:, 0]
    # Weights vary along the capsule: its two ends follow different bones.
    assert rig.weights[x < -0.7].argmax(1).tolist() != rig.weights[x > 0.7].argmax(1).tolist()


def test_a_low_poly_box_and_a_plane_are_rigged():
    box = trimesh.creation.box(extents=(2.0, 0.7, 0.04))
    rig = build_rig(box.vertices, box.faces)
    assert rig.weights.shape[0] == 8 and np.allclose(rig.weights.sum(1), 1, atol=1e-5)
    assert np.ptp(np.vstack([rig.bones.heads, rig.bones.tails])[:, 0]) > 1.0  # along the long side
    plane = build_rig(np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0.0]]), np.array([[0, 1, 2], [0, 2, 3]]))
    assert np.allclose(plane.weights.sum(1), 1, atol=1e-5)


@pytest.mark.parametrize(
    ("vertices", "faces", "message"),
    [
        (np.empty((0, 3)), np.empty((0, 3), dtype=int), "no triangles"),
        (np.zeros((3, 3)), np.array([[0, 1, 2]]), "zero size"),
        (np.array([[0, 0, 0], [1, 0, 0], [np.nan, 1, 0]]), np.array([[0, 1, 2]]), "NaN"),
        (np.eye(3), np.array([[0, 1, 3]]), "index vertices"),
        (np.eye(4)[:, :2], np.array([[0, 1, 2]]), r"\(N, 3\)"),
    ],
)
def test_bad_meshes(vertices, faces, message):
    with pytest.raises(InputError, match=message):
        build_rig(vertices, faces)


def test_bad_settings_are_refused_before_the_rig_is_built():
    with pytest.raises(InputError, match="root must be one of hips, center or a point"):
        RigOptions(root="feet")
    with pytest.raises(InputError, match="limb_bones must be at least 1"):
        RigOptions(limb_bones=0)


def test_weights_on_another_limb_are_implausible():
    ch, rig = character("human"), rigged("human")
    w = rig.weights.astype(np.float64).copy()
    arm = ch.limb_of("arm.L")
    leg = np.flatnonzero(rig.bones.chains == rig.chain_names.index("leg.R"))
    w[arm] = 0.0
    w[np.ix_(arm, leg[:1])] = 1.0  # the left arm given to the right thigh
    bad = implausible_weights(rig, w)
    assert bad[arm].mean() > 0.95 and not bad[~arm].any()


def test_component_roots_pick_the_largest_sphere_per_part():
    skel = SkeletalMesh(np.eye(4)[:, :3], [0.1, 0.3, 0.2, 0.5], [[0, 1], [2, 3]])
    assert sorted(component_roots(skel).tolist()) == [1, 3]
