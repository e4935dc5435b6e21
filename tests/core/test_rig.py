import numpy as np
import pytest

from point2skeleton_addon.core.rig import (
    RigOptions,
    build_bones,
    component_roots,
    implausible_weights,
    radius_weights,
)
from point2skeleton_addon.core.skeletal_mesh import SkeletalMesh


def _polylines(lines, radius=0.08, joins=()):
    """A curve skeleton from polylines (each ``(a, b, n)``), plus extra joining edges."""
    pts, edges, starts = [], [], []
    for a, b, n in lines:
        starts.append(sum(map(len, pts)))
        p = np.linspace(a, b, n)
        edges += [[starts[-1] + i, starts[-1] + i + 1] for i in range(n - 1)]
        pts.append(p)
    for (la, ia), (lb, ib) in joins:
        ends = lambda li, i: starts[li] + (0 if i == 0 else len(pts[li]) - 1)  # noqa: E731
        edges.append([ends(la, ia), ends(lb, ib)])
    c = np.vstack(pts)
    return SkeletalMesh(c, np.full(len(c), radius), edges)


def _junctions(bones):
    """Points where three or more chains meet."""
    ends = np.vstack(
        [
            bones.heads[np.r_[0, np.flatnonzero(np.diff(bones.chains)) + 1]],
            bones.tails[np.r_[np.flatnonzero(np.diff(bones.chains)), len(bones) - 1]],
        ]
    )
    keys, counts = np.unique(np.round(ends, 6), axis=0, return_counts=True)
    return keys[counts >= 3]


def stick_figure():
    return _polylines(
        [
            ((0, 0, 1), (0, 0, 1.9), 8),
            ((0, 0, 2.0), (0, 0, 2.4), 3),
            ((0.1, 0, 1.9), (1, 0, 1.9), 6),
            ((-0.1, 0, 1.9), (-1, 0, 1.9), 6),
            ((0.1, 0, 0.95), (0.35, 0, 0), 6),
            ((-0.1, 0, 0.95), (-0.35, 0, 0), 6),
        ],
        joins=[((0, 1), (1, 0)), ((0, 1), (2, 0)), ((0, 1), (3, 0)), ((0, 0), (4, 0)), ((0, 0), (5, 0))],
    )


def test_stick_figure_gives_six_chains_meeting_at_two_junctions():
    bones = build_bones(stick_figure())
    assert len(set(bones.chains.tolist())) == 6
    assert len(_junctions(bones)) == 2
    assert (bones.parents < np.arange(len(bones))).all()  # parents come first
    assert all(n.startswith("branch_") for n in bones.names)
    roots = np.flatnonzero(bones.parents < 0)
    np.testing.assert_allclose(bones.heads[roots], bones.heads[roots[:1]].repeat(len(roots), 0))


def test_disconnected_parts_are_joined():
    skel = stick_figure()
    keep = ~((skel.edges[:, 0] == 7) & (skel.edges[:, 1] == 8))  # cut the head off the torso
    skel = SkeletalMesh(skel.centers, skel.radii, skel.edges[keep])
    assert len(set(build_bones(skel).chains.tolist())) == 6


def test_u_tube_is_one_chain():
    t = np.linspace(0, np.pi, 30)
    u = np.column_stack([np.cos(t), np.zeros(30), -np.sin(t)])
    skel = SkeletalMesh(u, np.full(30, 0.05), np.column_stack([np.arange(29), np.arange(1, 30)]))
    bones = build_bones(skel)
    assert len(set(bones.chains.tolist())) == 1
    assert len(bones) >= 3  # the bend is followed by several bones


def test_plate_gets_a_bone_along_its_long_axis():
    g = np.stack(np.meshgrid(np.linspace(0, 2, 9), np.linspace(0, 0.5, 3)), -1).reshape(-1, 2)
    c = np.column_stack([g, np.zeros(len(g))])
    idx = np.arange(len(g)).reshape(3, 9)
    faces = [[idx[i, j], idx[i, j + 1], idx[i + 1, j + 1]] for i in range(2) for j in range(8)]
    faces += [[idx[i, j], idx[i + 1, j + 1], idx[i + 1, j]] for i in range(2) for j in range(8)]
    bones = build_bones(SkeletalMesh(c, np.full(len(c), 0.05), faces=faces))
    d = bones.tails - bones.heads
    assert len(bones) >= 1
    assert (np.abs(d[:, 0]) > 3 * np.abs(d[:, 1])).all()
    assert np.ptp(np.concatenate([bones.heads[:, 0], bones.tails[:, 0]])) > 1.5


def quadruped():
    return _polylines(
        [
            ((-1, 0, 1), (1, 0, 1), 12),  # body
            ((1, 0, 1), (1, 0.0, 0), 6),
            ((1, 0.3, 1), (1, 0.3, 0), 6),  # front legs
            ((-1, 0, 1), (-1, 0, 0), 6),
            ((-1, 0.3, 1), (-1, 0.3, 0), 6),  # hind legs
            ((1.1, 0.15, 1.1), (1.5, 0.15, 1.6), 5),  # neck and head
            ((-1.1, 0.15, 1.0), (-1.8, 0.15, 1.2), 5),
        ],  # tail
        joins=[
            ((0, 1), (1, 0)),
            ((0, 1), (2, 0)),
            ((0, 0), (3, 0)),
            ((0, 0), (4, 0)),
            ((0, 1), (5, 0)),
            ((0, 0), (6, 0)),
        ],
    )


def test_quadruped_gives_one_chain_per_limb():
    bones = build_bones(quadruped())
    chains = set(bones.chains.tolist())
    leaves = {int(bones.chains[i]) for i in range(len(bones)) if i not in set(bones.parents.tolist())}
    assert len(leaves) == 6  # four legs, head, tail
    assert len(chains) == 7  # ... and the body between the two junctions


def test_bone_count_and_length_controls():
    skel = stick_figure()
    many = build_bones(skel, RigOptions(min_bone_length=0.0))
    few = build_bones(skel, RigOptions(max_bones=8))
    assert len(many) > len(few) and len(few) <= 8
    assert len(set(few.chains.tolist())) == 6  # merging never removes a branch
    lengths = np.linalg.norm(
        build_bones(skel, RigOptions(min_bone_length=0.2)).tails
        - build_bones(skel, RigOptions(min_bone_length=0.2)).heads,
        axis=1,
    )
    assert lengths.min() > 0.05


def test_root_choice():
    skel = stick_figure()
    r = skel.radii.copy()
    r[0] = 0.12  # the hip becomes the largest sphere
    bones = build_bones(SkeletalMesh(skel.centers, r, skel.edges), RigOptions(root="radius"))
    np.testing.assert_allclose(bones.heads[bones.parents < 0][0], skel.centers[0])
    chosen = build_bones(skel, RigOptions(root=30))
    np.testing.assert_allclose(chosen.heads[chosen.parents < 0][0], skel.centers[30])


def test_rolls_are_consistent():
    bones = build_bones(stick_figure())
    d = bones.tails - bones.heads
    assert np.abs((bones.ups * d).sum(1)).max() < 1e-9
    np.testing.assert_allclose(np.linalg.norm(bones.ups, axis=1), 1)


def test_radius_weights():
    bones = build_bones(stick_figure())
    rng = np.random.default_rng(0)
    v = rng.uniform([-1, -0.1, 0], [1, 0.1, 2.4], size=(500, 3))
    w = radius_weights(v, bones)
    assert w.shape == (500, len(bones)) and (w >= 0).all()
    np.testing.assert_allclose(w.sum(1), 1)
    assert ((w > 0).sum(1) <= 4).all()
    hand = radius_weights(np.array([[0.95, 0, 1.9]]), bones)[0]
    assert bones.chains[hand.argmax()] == bones.chains[np.argmin(np.linalg.norm(bones.tails - [1, 0, 1.9], axis=1))]


def test_component_roots_pick_the_largest_sphere_per_part():
    skel = SkeletalMesh(np.eye(4)[:, :3], [0.1, 0.3, 0.2, 0.5], [[0, 1], [2, 3]])
    assert sorted(component_roots(skel).tolist()) == [1, 3]


@pytest.mark.parametrize(
    ("skel", "message"),
    [(SkeletalMesh(np.empty((0, 3)), []), "empty"), (SkeletalMesh(np.eye(3), [1, 1, 1]), "no edges")],
)
def test_bad_skeletons(skel, message):
    with pytest.raises(ValueError, match=message):
        build_bones(skel)


def test_a_split_junction_is_merged():
    """A shoulder split into two junctions 0.1 apart (radius 0.08) becomes one; far apart, both stay."""

    def figure(gap):
        return _polylines(
            [
                ((0, 0, 1), (0, 0, 1.9), 8),
                ((0, 0, 1.9 + gap), (0, 0, 2.9), 8),
                ((0.1, 0, 1.9), (1, 0, 1.9), 6),
                ((-0.1, 0, 1.9 + gap), (-1, 0, 1.9 + gap), 6),
            ],
            joins=[((0, 1), (1, 0)), ((0, 1), (2, 0)), ((1, 0), (3, 0))],
        )

    merged = build_bones(figure(0.1))
    assert len(set(merged.chains.tolist())) == 4 and len(_junctions(merged)) == 1
    kept = build_bones(figure(0.1), RigOptions(junction_merge=0.0))
    assert len(set(kept.chains.tolist())) == 5 and len(_junctions(kept)) == 2
    far = build_bones(figure(0.5))
    assert len(set(far.chains.tolist())) == 5 and len(_junctions(far)) == 2


def test_a_ribbon_around_a_curve_with_a_shortcut_is_one_chain():
    """The model's skeleton of a thin tube is often a ribbon of two zig-zag strands, with a few
    links that cut across the shape; it is one curve."""
    t = np.linspace(0, np.pi, 30)
    axis = np.column_stack([np.cos(t), np.zeros(30), -np.sin(t)])
    a = axis + [0, 0.02, 0]
    b = (axis[:-1] + axis[1:]) / 2 - [0, 0.02, 0]
    c = np.vstack([a, b])
    i = np.arange(29)
    faces = np.vstack([np.column_stack([i, i + 1, 30 + i]), np.column_stack([i + 1, 30 + i + 1, 30 + i])[:-1]])
    skel = SkeletalMesh(c, np.full(len(c), 0.08), edges=[[5, 24]], faces=faces)
    bones = build_bones(skel)
    assert len(set(bones.chains.tolist())) == 1
    ends = np.vstack([bones.heads, bones.tails])
    assert np.ptp(ends[:, 0]) > 1.8  # from one end of the U to the other
    assert np.abs(np.hypot(ends[:, 0], ends[:, 2]) - 1).max() < 0.01  # on the bend (a straight fit is 0.05 off)
    assert len(bones) >= 3


def test_limbs_start_with_a_non_deforming_connector_inside_the_junction_sphere():
    skel = stick_figure()
    big = skel.radii.copy()
    big[7] = 0.15  # the shoulder junction's sphere holds the first node of each chain from it
    assert build_bones(skel).deform.all()  # spheres smaller than the node spacing: no connectors
    bones = build_bones(SkeletalMesh(skel.centers, big, skel.edges))
    connectors = np.flatnonzero(~bones.deform)
    assert len(connectors) >= 3  # the head, both arms (and the torso, when rooted at the shoulder)
    shoulder = skel.centers[7]
    np.testing.assert_allclose(bones.heads[connectors], np.repeat(shoulder[None], len(connectors), 0))
    assert all(bones.names[i].endswith(".000") for i in connectors)
    assert (np.linalg.norm(bones.tails[connectors] - shoulder, axis=1) >= 0.15).all()  # they end outside it
    w = radius_weights(skel.centers + 0.01, bones)
    assert (w[:, connectors] == 0).all() and np.allclose(w.sum(1), 1)
    assert len(set(bones.chains.tolist())) == 6


def test_weights_given_to_a_far_bone_are_implausible():
    bones = build_bones(stick_figure())
    rng = np.random.default_rng(0)
    arm_tip = np.array([0.9, 0, 1.9]) + rng.normal(scale=0.03, size=(50, 3))
    w = radius_weights(arm_tip, bones)
    assert not implausible_weights(arm_tip, bones, w).any()
    far = np.zeros_like(w)
    far[:, np.argmin(bones.heads[:, 2])] = 1.0  # every vertex to a bone down the legs
    assert implausible_weights(arm_tip, bones, far).all()
    assert implausible_weights(arm_tip, bones, np.zeros_like(w)).all()  # unweighted
    split = 0.5 * w + 0.5 * far  # half the weight on the far bone
    assert implausible_weights(arm_tip, bones, split).all()
    assert not implausible_weights(arm_tip, bones, 0.9 * w + 0.1 * far).any()
