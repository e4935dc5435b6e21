"""The rig from a surface (core.rig): chains, names, roots, weights, on the procedural characters."""

import itertools
from functools import cache

import numpy as np
import pytest
import trimesh

from point2skeleton_addon.core.errors import InputError
from point2skeleton_addon.core.rig import RigOptions, build_rig, component_roots, implausible_weights, missed_limbs
from point2skeleton_addon.core.rig.frame import character_frame, geodesic_extremities
from point2skeleton_addon.core.skeleton.skeletal_mesh import SkeletalMesh
from tests.support import characters
from tests.support.posing import pose_limb, posed_limbs
from tests.support.real import real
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
    assert np.allclose(w.sum(1), 1, atol=1e-5) and (w >= 0).all() and ((w > 0).sum(1) <= 4).all()
    assert implausible_weights(rig, w).mean() <= 0.01  # the bar bone heat is held to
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


def test_legs_start_where_they_leave_the_body():
    """A leg's first ring lies past the junction (down the thigh, under the belly); its chain
    starts back up its axis, at the hip: the human's above its crotch, the cow's within a
    tenth of the belly's height of its underside."""
    for name in ("human", "cow"):
        ch, rig = character(name), rigged(name)
        v = ch.mesh.vertices
        for c, role in enumerate(rig.chain_roles):
            if role != "leg":
                continue
            head = rig.bones.heads[np.flatnonzero(rig.bones.chains == c)[0]]
            near = (np.abs(v[:, 0]) < 0.02 * diag(ch)) & (np.abs(v[:, 1] - head[1]) < 0.03 * diag(ch))
            under = float(v[near, 2].min())  # the crotch, the belly
            assert head[2] > 0.9 * under, (name, rig.chain_names[c], head, under)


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
    skel = SkeletalMesh(np.eye(4)[:, :3], np.array([0.1, 0.3, 0.2, 0.5]), np.array([[0, 1], [2, 3]]))
    assert sorted(component_roots(skel).tolist()) == [1, 3]


ROT_X = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])  # 90 degrees about X: up +Z becomes -Y
ROT_Z = np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]])  # 90 degrees about Z: facing -Y becomes +X


def test_up_and_forward_are_found_on_the_procedural_characters():
    for name in characters.NAMES:
        rig = rigged(name)
        assert np.allclose(rig.up, [0, 0, 1]) and np.allclose(rig.forward, [0, -1, 0]), name


def assert_same_rig_rotated(vertices, faces, rot):
    base = build_rig(vertices, faces)
    turned = build_rig(vertices @ rot.T, faces)
    d = float(np.linalg.norm(np.ptp(vertices, 0)))
    assert np.allclose(turned.up, rot @ base.up) and np.allclose(turned.forward, rot @ base.forward)
    assert turned.bones.names == base.bones.names
    assert np.abs(turned.bones.heads @ rot - base.bones.heads).max() < 1e-6 * d
    assert np.abs(turned.bones.tails @ rot - base.bones.tails).max() < 1e-6 * d


@pytest.mark.parametrize("rot", [ROT_X, ROT_Z], ids=["about-x", "about-z"])
@pytest.mark.parametrize("name", ["human", "cow"])
def test_a_character_rigs_the_same_whichever_way_it_was_imported(name, rot):
    ch = character(name)
    assert_same_rig_rotated(ch.mesh.vertices, ch.mesh.faces, rot)


def test_up_and_forward_can_be_given():
    ch = character("cow")
    v = ch.mesh.vertices @ ROT_X.T  # up is now -Y, facing -Z
    given = build_rig(v, ch.mesh.faces, RigOptions(up="-Y", forward="-Z"))
    assert np.allclose(given.up, [0, -1, 0]) and np.allclose(given.forward, [0, 0, -1])
    assert np.abs(given.bones.heads @ ROT_X - rigged("cow").bones.heads).max() < 1e-6 * diag(ch)
    with pytest.raises(InputError, match="up -Y and forward \\+Y must be perpendicular"):
        RigOptions(up="-Y", forward="+Y")


STANDARD = {  # role -> (Mixamo name, Rigify name, the character's limb label its vertices belong to)
    "hand.L": ("LeftHand", "hand.L", "arm.L"),
    "hand.R": ("RightHand", "hand.R", "arm.R"),
    "forearm.L": ("LeftForeArm", "forearm.L", "arm.L"),
    "forearm.R": ("RightForeArm", "forearm.R", "arm.R"),
    "thigh.L": ("LeftUpLeg", "thigh.L", "leg.L"),
    "thigh.R": ("RightUpLeg", "thigh.R", "leg.R"),
    "foot.L": ("LeftFoot", "foot.L", "leg.L"),
    "foot.R": ("RightFoot", "foot.R", "leg.R"),
}


@pytest.mark.parametrize("naming", ["MIXAMO", "RIGIFY"])
def test_the_standing_human_gets_standard_names_on_the_right_parts(naming):
    ch, rig = character("human"), rigged("human", naming=naming)
    b, d = rig.bones, diag(ch)
    col = 0 if naming == "MIXAMO" else 1
    owner = rig.weights.argmax(1)
    for names in STANDARD.values():
        assert names[col] in b.names, (names[col], b.names)
    for role, names in STANDARD.items():
        i = b.names.index(names[col])
        mine = owner == i
        assert mine.any() and ch.limbs[np.bincount(ch.labels[mine]).argmax()] == names[2], role
        assert (b.heads[i, 0] > 0) == role.endswith(".L")  # the character's left is +X (it faces -Y)
    for side in ("L", "R"):
        hand = b.tails[b.names.index(STANDARD[f"hand.{side}"][col])]
        foot = b.tails[b.names.index(STANDARD[f"foot.{side}"][col])]
        assert np.linalg.norm(hand - ch.ends[f"hand.{side}"]) < 0.08 * d
        assert np.linalg.norm(foot - ch.ends[f"foot.{side}"]) < 0.08 * d
    hips = b.names.index("Hips" if naming == "MIXAMO" else "spine")
    assert b.parents[hips] == -1 and 0.6 < b.heads[hips, 2] < 1.0
    spine = np.flatnonzero(b.chains == 0)
    head = b.names.index("Head") if naming == "MIXAMO" else spine[-1]
    assert head == spine[-1] and np.linalg.norm(b.tails[head] - ch.ends["head"]) < 0.05 * d
    if naming == "MIXAMO":
        assert b.names[: len(spine)][-2] == "Neck" and b.names[1] == "Spine"
    last = max(k for k in rig.roles if k.startswith("arm.L"))  # the shoulder bone comes first
    assert rig.roles["arm.L"] == ("LeftShoulder" if naming == "MIXAMO" else "shoulder.L")
    assert rig.roles[last] == STANDARD["hand.L"][col] and rig.roles["spine"] == b.names[hips]


def test_the_mixamo_prefix():
    rig = rigged("human", naming="MIXAMO", mixamo_prefix=True)
    assert all(n.startswith("mixamorig:") for n in rig.bones.names) and "mixamorig:LeftHand" in rig.bones.names


def assert_mirrored_pairs_on_opposite_sides(rig, lefts):
    b = rig.bones
    left_axis = np.cross(-rig.forward, rig.up)
    middle = b.heads[b.chains == 0].mean(0) @ left_axis
    for left in lefts:
        right = left.replace("Left", "Right").replace(".L", ".R")
        assert left in b.names and right in b.names, (left, b.names)
        side_l = b.tails[b.names.index(left)] @ left_axis - middle
        side_r = b.tails[b.names.index(right)] @ left_axis - middle
        assert side_l > 0 > side_r, (left, side_l, side_r)


def test_a_quadruped_gets_left_and_right_forelegs_and_hind_legs():
    ch = character("cow")
    rig = rigged("cow", naming="MIXAMO")
    assert_mirrored_pairs_on_opposite_sides(rig, ["LeftUpLeg", "LeftFoot", "LeftArm", "LeftHand", "LeftEar"])
    b = rig.bones
    fore, hind = b.tails[b.names.index("LeftHand")], b.tails[b.names.index("LeftFoot")]
    assert np.linalg.norm(fore - ch.ends["leg.fore.L"]) < 0.08 * diag(ch)
    assert np.linalg.norm(hind - ch.ends["leg.hind.L"]) < 0.08 * diag(ch)
    rigify = rigged("cow")
    assert {"front_thigh.L", "front_foot.R", "thigh.L", "foot.R", "tail", "ear.L"} <= set(rigify.bones.names)


def test_the_captured_dancer_gets_mirrored_left_and_right_limbs():
    v, f = real("crane/mesh_0000.obj")
    rig = build_rig(v, f, RigOptions(naming="MIXAMO"))
    lefts = [n for n in rig.bones.names if n.startswith("Left")]
    assert len(lefts) >= 4, rig.bones.names
    assert_mirrored_pairs_on_opposite_sides(rig, lefts)


def test_the_captured_dancer_has_shoulders_upper_arms_elbows_and_knees_on_the_right_parts():
    v, f = real("crane/mesh_0000.obj")
    rig = build_rig(v, f)
    b = rig.bones
    left, up = np.cross(-rig.forward, rig.up), rig.up
    d = float(np.linalg.norm(np.ptp(v, 0)))
    middle = b.heads[b.chains == 0].mean(0)
    side, height = (v - middle) @ left, (v - v.min(0)) @ up
    tall = float(height.max())

    def at(name, end="heads"):
        p = getattr(b, end)[b.names.index(name)]
        return float((p - middle) @ left), float((p - v.min(0)) @ up)

    for name in ("shoulder.L", "upper_arm.L", "forearm.L", "hand.L", "thigh.L", "shin.L", "foot.L"):
        assert at(name, "tails")[0] > 0 and at(name.replace(".L", ".R"), "tails")[0] < 0, name
    # The upper arm starts at the shoulder, on the torso's side, not half way down the arm.
    lateral, shoulder = at("upper_arm.L")
    assert lateral < 0.13 * d and shoulder > 0.73 * tall, (lateral / d, shoulder / tall)
    assert at("shoulder.L")[0] < 0.04 * d  # the shoulder bone starts beside the spine
    arm = sum(
        np.linalg.norm(b.tails[i] - b.heads[i]) for i in map(b.names.index, ("upper_arm.L", "forearm.L", "hand.L"))
    )
    assert arm > 0.23 * d, arm / d  # shoulder to hand
    # The skin of the upper arm above the armpit follows the arm, not the spine.
    upper_arm = (side > 0.12 * d) & (height > 0.68 * tall) & (height < 0.78 * tall)
    arm_bones = np.flatnonzero(b.chains == rig.chain_names.index("arm.L"))
    assert upper_arm.sum() > 100 and np.isin(rig.weights[upper_arm].argmax(1), arm_bones).mean() > 0.9
    # The spine stays in the middle (it does not run across a shoulder).
    assert np.abs((b.tails[b.chains == 0] - middle) @ left).max() < 0.04 * d
    # A straight leg gets its knee between the hip and the ankle.
    thigh, shin = (np.linalg.norm(b.tails[i] - b.heads[i]) for i in map(b.names.index, ("thigh.L", "shin.L")))
    assert 0.35 < thigh / (thigh + shin) < 0.65, thigh / (thigh + shin)


REAL = ["alligator.obj", "beast.obj", "crane/mesh_0000.obj", "wolf/wolf-1.obj"]


@pytest.mark.parametrize("path", REAL)
def test_chains_reach_the_extremities_of_the_real_characters(path):
    v, f = real(path)
    rig = build_rig(v, f)
    tips = geodesic_extremities(v, f, 6)
    d = float(np.linalg.norm(np.ptp(v, 0)))
    reached = np.linalg.norm(tips[:, None] - chain_ends(rig)[None], axis=-1).min(1) < 0.08 * d
    assert reached.sum() >= 4, (path, reached)


def test_a_drawn_side_view_stands_as_drawn_with_a_chain_to_each_foot():
    v, f = real("alligator.obj")  # flat in z: drawn in the XY plane, head at -X, feet at the bottom
    rig = build_rig(v, f)
    assert np.allclose(rig.up, [0, 1, 0]) and np.allclose(rig.forward, [-1, 0, 0])
    d = float(np.linalg.norm(np.ptp(v, 0)))
    ends = chain_ends(rig)
    for foot in ([346.5, 0.0, 0.0], [581.5, 16.5, 0.0]):  # the front and the hind foot
        k = int(np.linalg.norm(ends - foot, axis=1).argmin())
        assert np.linalg.norm(ends[k] - foot) < 0.03 * d
        assert rig.chain_roles[k] == "leg"
    hind = int(np.linalg.norm(ends - [581.5, 16.5, 0.0], axis=1).argmin())  # the limb the belt's field misses
    assert rig.bones.heads[np.flatnonzero(rig.bones.chains == hind)[0], 1] > 60.0  # from the belly, not the ankle
    assert np.allclose(rig.weights.sum(1), 1, atol=1e-5)


TURNS = [  # the 24 rotations carrying the axes onto the axes: a mesh imported with its axes swapped
    t
    for p in itertools.permutations(range(3))
    for sign in itertools.product((1.0, -1.0), repeat=3)
    if np.linalg.det(t := np.eye(3)[list(p)] * np.array(sign)[:, None]) > 0
]


@pytest.mark.parametrize("path", ["alligator.obj", "crane/mesh_0000.obj", "crane/mesh_0040.obj"])
def test_a_real_character_rigs_the_same_under_each_of_the_24_axis_turns(path):
    """The alligator (a low, long side view drawn flat) and the dancer, standing and in a stride
    (one foot lifted, a poor mirror), turned by each of the 24 rotations between the axes: the
    same up and facing are found, and (on five of the turns) the same chains, roles and bones,
    turned with the mesh."""
    v, f = real(path)
    rig, d = build_rig(v, f), float(np.linalg.norm(np.ptp(v, 0)))
    assert np.allclose(rig.up, [0, 1, 0])  # both drawn and captured Y-up
    for i, t in enumerate(TURNS):
        frame = character_frame(v @ t.T, f)
        assert np.allclose(frame.up, t @ rig.up) and np.allclose(frame.forward, t @ rig.forward), i
        if i % 5 == 1:
            turned = build_rig(v @ t.T, f)
            assert (turned.chain_names, turned.chain_roles) == (rig.chain_names, rig.chain_roles), i
            assert turned.bones.names == rig.bones.names, i
            assert np.abs(turned.bones.heads @ t - rig.bones.heads).max() < 1e-6 * d, i


def posed_stretch(rig, v, f):
    """The worst edge stretch (posed length over rest length) over every limb chain's first bone
    turned 45 degrees, the mesh deformed by linear blend skinning with the rig's weights."""
    return max([1.0, *(stretch for _, _, stretch in posed_limbs(rig, v, f))])


# The worst stretch measured on each (eval_rig --real), with a margin: the beast is known to
# exceed 3x on top of its head, where the back of the head (a chain from the neck) meets the
# face (another).
@pytest.mark.parametrize("path", REAL)
def test_real_characters_are_weighted_everywhere_and_do_not_tear_when_a_limb_turns(path):
    v, f = real(path)
    rig = build_rig(v, f)
    w = rig.weights
    assert (w.sum(1) > 0.999).all() and ((w > 0).sum(1) <= 4).all()
    assert posed_stretch(rig, v, f) < 3.0
    # What hangs from a turned limb (fingers, toes, a finger's own fingers) turns with it.
    d = float(np.linalg.norm(np.ptp(v, 0)))
    for c in range(1, len(rig.chain_names)):
        if (limb := pose_limb(rig, v, c)) is None:
            continue
        sub, turned, posed = limb
        hanging = np.isin(rig.vertex_chain, sorted(sub - {c}))
        behind = np.linalg.norm(posed - turned, axis=1)[hanging] > 0.005 * d
        assert not hanging.any() or behind.mean() < 0.02, (rig.chain_names[c], behind.mean())


def test_weights_along_a_turned_limb_stretch_no_edge_past_3x():
    for name in ("human", "cow"):
        ch = character(name)
        assert posed_stretch(rigged(name), ch.mesh.vertices, ch.mesh.faces) < 3.0, name


def drawn_silhouette(step=0.1):
    """A flat side view in the XY plane, as a drawing: a long body, a head at -X, a tapering tail
    at +X and two short, wide legs below (feet at y = 0, x = 2.5 and 7), cells of ``step``."""
    xs, ys = np.arange(-2, 14 + step, step), np.arange(0, 2.4 + step, step)
    gx, gy = np.meshgrid(xs[:-1] + step / 2, ys[:-1] + step / 2, indexing="ij")
    body = (gx > 0) & (gx < 10) & (gy > 0.8) & (gy < 2.0)
    legs = ((np.abs(gx - 2.5) < 0.5) | (np.abs(gx - 7.0) < 0.5)) & (gy < 0.9)
    tail = (gx >= 10) & (np.abs(gy - 1.5) < 0.3 * (14 - gx) / 4)
    head = (gx <= 0) & (gx > -2) & (gy > 1.0) & (gy < 1.9)
    i, j = np.nonzero(body | legs | tail | head)
    n = len(ys)
    a, b, c, d = i * n + j, (i + 1) * n + j, (i + 1) * n + j + 1, i * n + j + 1
    faces = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    px, py = np.meshgrid(xs, ys, indexing="ij")
    used, local = np.unique(faces, return_inverse=True)
    return np.column_stack([px.ravel(), py.ravel(), np.zeros(px.size)])[used], local.reshape(-1, 3)


def test_a_drawn_silhouette_gets_a_chain_to_each_stubby_leg(monkeypatch):
    v, f = drawn_silhouette()
    rig = build_rig(v, f)
    assert np.allclose(rig.up, [0, 1, 0]) and np.allclose(rig.forward, [-1, 0, 0])
    d = float(np.linalg.norm(np.ptp(v, 0)))
    ends = chain_ends(rig)
    for foot in ([2.5, 0.0, 0.0], [7.0, 0.0, 0.0], [-2.0, 1.45, 0.0], [14.0, 1.5, 0.0]):
        assert np.linalg.norm(ends - foot, axis=1).min() < 0.06 * d, (foot, ends.round(2))
    assert sorted(r for r in rig.chain_roles) == ["leg", "leg", "spine", "tail"]
    # The leg beside the belt is the one the belt's field folds into the body: without the
    # limbs traced from unreached extremities, no chain reaches it.
    monkeypatch.setattr(missed_limbs, "REACHED", np.inf)
    ends = chain_ends(build_rig(v, f))
    gaps = [np.linalg.norm(ends - foot, axis=1).min() for foot in ([2.5, 0.0, 0.0], [7.0, 0.0, 0.0])]
    assert max(gaps) > 0.06 * d, gaps


def test_the_toes_of_a_foot_modelled_apart_follow_their_leg():
    """The beast's feet are shells of their own; each leg's chain runs from the hip to the foot,
    and its toes hang from it: turned at the hip, the leg carries 95 % of its toes' vertices
    rigidly."""
    v, f = real("beast.obj")
    rig = build_rig(v, f)
    b, d = rig.bones, float(np.linalg.norm(np.ptp(v, 0)))
    legs = 0
    for c in range(1, len(rig.chain_names)):
        if (limb := pose_limb(rig, v, c)) is None:
            continue
        sub, turned, posed = limb
        hanging = np.isin(rig.vertex_chain, sorted(sub - {c}))
        first = int(np.flatnonzero(b.chains == c)[0])
        if not hanging.any() or b.heads[first] @ rig.up < 0.25 * d:  # a limb from above the knee
            continue
        legs += 1
        behind = np.linalg.norm(posed - turned, axis=1)[hanging] > 0.005 * d
        assert behind.mean() < 0.05, (rig.chain_names[c], behind.mean())
    assert legs >= 2


def left_of(rig):
    """The character's left (+X of the rig's canonical frame) in the mesh's coordinates."""
    return np.cross(-rig.forward, rig.up)


def test_the_rings_around_a_deep_chest_are_torso_not_a_limb():
    """The wolf's belt (where the largest inscribed ball touches the surface) lies on the sides
    of its chest, off the spine: the rings around it are torso. Every chain leaves the spine,
    the four legs are legs, mirrored by side, and no chain hangs from a foreleg."""
    v, f = real("wolf/wolf-1.obj")
    rig = build_rig(v, f)
    assert (rig.chain_parents[1:] == 0).all(), list(zip(rig.chain_names, rig.chain_parents))
    legs = [c for c, r in enumerate(rig.chain_roles) if r == "leg"]
    assert sorted(rig.chain_names[c] for c in legs) == ["leg.L", "leg.R", "leg2.L", "leg2.R"]
    left = left_of(rig)
    for c in legs:
        assert (rig.extremities[c] @ left > 0) == rig.chain_names[c].endswith(".L")


def test_legs_that_part_into_toes_are_legs_and_what_hangs_from_a_limb_is_a_digit():
    """The beast's feet part into toes on the ground: its legs are the chains that leave the
    spine's lower end and end there (Rigify's thigh on its left leg, +X of its mirror plane);
    the chains that hang from a leg are toes, from an arm fingers."""
    v, f = real("beast.obj")
    rig = build_rig(v, f)
    legs = [c for c, r in enumerate(rig.chain_roles) if r == "leg"]
    assert sorted(rig.chain_names[c] for c in legs) == ["leg.L", "leg.R"]
    left = left_of(rig)
    for c in legs:
        assert (rig.extremities[c] @ left > 0) == rig.chain_names[c].endswith(".L")
        assert rig.chain_parents[c] == 0
    assert rig.roles["leg.L"] == "thigh.L" and rig.roles["leg.R"] == "thigh.R"
    for c in range(1, len(rig.chain_names)):
        p = rig.chain_roles[rig.chain_parents[c]]
        if p in ("leg", "toe"):
            assert rig.chain_roles[c] == "toe", rig.chain_names[c]
        if p in ("arm", "finger"):
            assert rig.chain_roles[c] == "finger", rig.chain_names[c]
    assert "toe" in rig.chain_roles and "finger" in rig.chain_roles


def test_chains_are_twins_only_where_their_roots_mirror_each_other_too():
    """A whole leg and the other foot's branch have mirrored tips but not mirrored roots."""
    from point2skeleton_addon.core.rig.chains import mirror_pairs

    tips = np.array([[1.0, 0, 0], [-1.0, 0, 0], [-1.1, 0.1, 0]])
    hip, ankle = [0.5, 0, 3.0], [-1.0, 0, 0.0]
    assert mirror_pairs(tips, 10.0, 2.0) == {0: 1, 1: 0}
    roots = np.array([hip, ankle, [-0.5, 0, 3.0]])
    assert mirror_pairs(tips, 10.0, 2.0, roots) == {0: 2, 2: 0}


@pytest.mark.parametrize("frame", ["0020", "0060", "0100"])
def test_a_walkers_legs_and_arms_pair_by_side_of_the_mirror_plane(frame):
    """In a stride the dancer's limbs are no mirror images (one leg forward, one back and its
    foot lifted, a hand raised), yet each leaves the body on its own side of the mirror plane:
    Rigify's thigh.L and upper_arm.L start on the left (+X of the canonical frame), thigh.R and
    upper_arm.R on the right."""
    v, f = real(f"crane/mesh_{frame}.obj")
    rig = build_rig(v, f)
    b = rig.bones
    assert {"leg.L", "leg.R", "arm.L", "arm.R"} <= set(rig.chain_names), rig.chain_names
    assert rig.roles["leg.L"] == "thigh.L" and rig.roles["leg.R"] == "thigh.R"
    canonical = character_frame(v, f).canonical
    for left, right in (("thigh.L", "thigh.R"), ("upper_arm.L", "upper_arm.R")):
        x = canonical(b.heads[[b.names.index(left), b.names.index(right)]])[:, 0]
        assert x[0] > 0 > x[1], (left, x)
