"""The rig (core.rig) on real meshes as they come: dense, open, with loose vertices, of several shells."""

import numpy as np
import pytest
import trimesh

from point2skeleton_addon.core.rig import build_rig
from point2skeleton_addon.core.rig.frame import character_frame
from point2skeleton_addon.core.rig.surface import CELLS, components
from tests.support.posing import posed_limbs
from tests.support.real import real


def test_a_dense_real_mesh_is_weighted_everywhere_and_its_limbs_turn_alone():
    """The dancer subdivided twice (320k triangles): every vertex weighted, and each limb turned
    45 degrees moves under 2 % of the vertices outside it and stretches no edge past 3x (weights
    cut in a step would tear its short edges)."""
    v, f = real("crane/mesh_0000.obj")
    dense_v, dense_f = trimesh.remesh.subdivide(*trimesh.remesh.subdivide(v, f)[:2])[:2]
    dense = build_rig(dense_v, dense_f)
    assert len(dense_f) >= 100_000 and (dense.weights.sum(1) > 0.999).all()
    assert {"arm.L", "arm.R", "leg.L", "leg.R"} <= set(dense.chain_names), dense.chain_names
    for name, leak, stretch in posed_limbs(dense, dense_v, dense_f):
        assert leak < 0.02 and stretch < 3.0, (name, leak, stretch)


def test_an_open_mesh_with_loose_vertices_rigs_as_the_closed_one():
    """The dancer with the crown of its head cut off, the vertices there left in no triangle (as
    deleting faces leaves them): the same chains as the whole dancer, not limbs at the loose
    vertices or round the hole's rim, and every vertex weighted."""
    v, f = real("crane/mesh_0000.obj")
    h = v[:, 1]
    cut = f[~(h[f] > h.max() - 0.03 * np.ptp(h)).all(1)]
    assert len(np.unique(cut)) < len(v)
    rig = build_rig(v, cut)
    assert rig.chain_names == build_rig(v, f).chain_names
    assert rig.weights.shape[0] == len(v) and (rig.weights.sum(1) > 0.999).all()
    for name, leak, _ in posed_limbs(rig, v, cut):
        assert leak < 0.02, (name, leak)


def test_a_mesh_of_several_shells_is_weighted_everywhere():
    wv, wf = real("wolf/wolf-1.obj")
    d = float(np.linalg.norm(np.ptp(wv, 0)))
    ball = trimesh.creation.icosphere(subdivisions=2, radius=0.03 * d)  # a separate shell above the back
    top = wv[wv[:, 1].argmax()] + [0, 0.06 * d, 0]
    sv = np.vstack([wv, ball.vertices + top])
    sf = np.vstack([wf, ball.faces + len(wv)])
    rig = build_rig(sv, sf)
    assert (rig.weights.sum(1) > 0.999).all() and ((rig.weights > 0).sum(1) <= 4).all()
    assert len(rig.chain_names) >= 6  # the wolf's own chains are still found


BODY = ("spine", "arm", "leg", "tail", "jaw")  # the roles an animator poses the body by
CELL_SHIFTS = [(0.25, 0, 0), (0.5, 0, 0), (0, 0.25, 0), (0, 0.5, 0), (0, 0, 0.25), (0, 0, 0.5), (0.25, 0.25, 0.25)]


def body_chains(rig) -> list[str]:
    """The sorted names of ``rig``'s spine, arms, legs, tails and jaw."""
    return sorted(n for n, r in zip(rig.chain_names, rig.chain_roles) if r in BODY)


def subdivided_beast():
    """The beast (open, its feet shells of their own) and it subdivided once (258k triangles)."""
    v, f = real("beast.obj")
    sv, sf = trimesh.remesh.subdivide(v, f)[:2]
    return (v, f), (np.asarray(sv, dtype=np.float64), np.asarray(sf, dtype=np.int64))


def test_the_beast_subdivided_keeps_its_head_on_the_spine_and_turns_its_limbs_alone():
    """The beast subdivided once: its spine ends on the mirror plane (x = 0 as imported), not at
    a hand whose fingers mirror the other hand's; it has a left and a right leg; every vertex is
    weighted, and each limb turned 45 degrees moves under 2 % of the vertices outside it and
    stretches no edge past 3x."""
    _, (v, f) = subdivided_beast()
    rig = build_rig(v, f)
    width = float(np.ptp(v[:, 0]))
    assert rig.chain_roles[0] == "spine" and abs(rig.extremities[0, 0]) < 0.05 * width, rig.extremities[0]
    assert {"leg.L", "leg.R"} <= set(rig.chain_names), rig.chain_names
    assert (rig.weights.sum(1) > 0.999).all()
    for name, leak, stretch in posed_limbs(rig, v, f):
        assert leak < 0.02 and stretch < 3.0, (name, leak, stretch)


def test_the_beast_subdivided_gets_the_beasts_body_chains():
    """Subdividing a mesh keeps its surface: the beast subdivided once has the beast's spine,
    arms and legs, no tail or jaw, however the cells fall on the finer triangles (its fingers
    and toes and the bumps of its chest may still part otherwise)."""
    (v, f), (sv, sf) = subdivided_beast()
    body = body_chains(build_rig(v, f))
    assert body == ["arm.L", "arm.R", "leg.L", "leg.R", "spine"]
    assert body_chains(build_rig(sv, sf)) == body


@pytest.mark.parametrize("path", ["wolf/wolf-1.obj", "alligator.obj", "crane/mesh_0140.obj"])
def test_a_moved_copy_rigs_as_the_character_does(path):
    """The character moved by a quarter and by half a clustering cell (the diagonal / CELLS)
    along each axis and along the three at once, so that the cells fall elsewhere on it: the
    same spine, legs, tail and jaw (the drawn alligator's front foot, whose rings end a little
    above the lowest point on some grids, is still a leg, not a second tail; the dancer's raised
    right arm, whose upper part the rings give to the torso on some, is still its right arm),
    and as many chains give or take one."""
    v, f = real(path)
    cell = float(np.linalg.norm(np.ptp(v, 0))) / CELLS
    rig = build_rig(v, f)
    for shift in CELL_SHIFTS:
        moved = build_rig(v + np.array(shift) * cell, f)
        assert body_chains(moved) == body_chains(rig), (shift, moved.chain_names, rig.chain_names)
        assert abs(len(moved.chain_names) - len(rig.chain_names)) <= 1, (shift, moved.chain_names)


@pytest.mark.parametrize("frame", ["0020", "0040"])
def test_the_dancers_arms_turn_from_their_shoulders_without_tearing_the_armpit(frame):
    """The captured dancer in its walk, an arm raised to the side (0020) and one swinging (0040):
    each arm turned 45 degrees from its shoulder bone stretches no edge past 3x (the skin above
    the armpit that follows the arm grows its weight from where it meets the torso, with no step
    there) and moves under 2 % of the vertices outside it."""
    v, f = real(f"crane/mesh_{frame}.obj")
    rig = build_rig(v, f)
    arms = [r for r in posed_limbs(rig, v, f) if r[0].startswith("arm")]
    assert len(arms) == 2, rig.chain_names
    for name, leak, stretch in arms:
        assert leak < 0.02 and stretch < 3.0, (name, leak, stretch)


@pytest.mark.parametrize("frame", ["0120", "0140"])
def test_the_dancers_legs_and_arms_pair_by_side_in_a_twisted_stride(frame):
    """The dancer in a stride that twists its hips (0120: both thighs leave from the left of the
    mirror plane) and with a knee raised high (0140: the foot hangs halfway up, no mirror image
    of the standing leg): both legs and both arms are found and sided, the left ones leaving the
    body to the left of the right ones (+X of the canonical frame), and nothing on an upright
    figure is a tail."""
    v, f = real(f"crane/mesh_{frame}.obj")
    rig = build_rig(v, f)
    assert {"leg.L", "leg.R", "arm.L", "arm.R"} <= set(rig.chain_names), rig.chain_names
    assert "tail" not in rig.chain_roles, rig.chain_names
    canonical = character_frame(v, f).canonical
    b = rig.bones
    for left, right in (("leg.L", "leg.R"), ("arm.L", "arm.R")):
        first = [np.flatnonzero(b.chains == rig.chain_names.index(name))[0] for name in (left, right)]
        x = canonical(b.heads[first])[:, 0]
        assert x[0] > x[1], (left, x)
    for name, leak, stretch in posed_limbs(rig, v, f):
        assert leak < 0.02 and stretch < 3.0, (name, leak, stretch)


def test_the_drawn_alligator_has_its_spine_from_the_hips_to_the_jaws_and_one_tail():
    """The alligator (a side view drawn flat, its head at -X): the spine runs from behind its
    hind legs (the body behind the front legs' junction is no rump) to the jaws, and its only
    tail is the tail, ending at the far +X end; the jaws are no tails."""
    v, f = real("alligator.obj")
    rig = build_rig(v, f)
    length = float(np.ptp(v[:, 0]))
    b = rig.bones
    spine = np.flatnonzero(b.chains == 0)
    assert rig.chain_roles[0] == "spine"
    assert rig.extremities[0, 0] < v[:, 0].min() + 0.05 * length, rig.extremities[0]  # the jaws
    assert b.heads[spine[0], 0] > 581.5, b.heads[spine[0]]  # behind the hind foot
    tails = [i for i, r in enumerate(rig.chain_roles) if r == "tail"]
    assert len(tails) == 1, rig.chain_names
    assert rig.extremities[tails[0], 0] > v[:, 0].max() - 0.05 * length, rig.extremities[tails[0]]
    for name, leak, stretch in posed_limbs(rig, v, f):
        assert leak < 0.02 and stretch < 3.0, (name, leak, stretch)


def test_the_drawn_alligators_lower_jaw_is_its_jaw():
    """Where the alligator's head forks in two, both ends reaching forward (-X as imported), the
    lower one is the jaw (Rigify's ``jaw``), hanging from the spine, whose end is the upper jaw:
    the jaw's tip at the front, below the spine's; it is no limb, and nothing else is a jaw."""
    v, f = real("alligator.obj")
    rig = build_rig(v, f)
    length = float(np.ptp(v[:, 0]))
    assert rig.chain_roles.count("jaw") == 1 and "limb" not in rig.chain_roles, rig.chain_names
    jaw = rig.chain_roles.index("jaw")
    assert rig.chain_names[jaw] == "jaw" and rig.chain_parents[jaw] == 0
    tip = rig.extremities[jaw]
    assert tip[0] < v[:, 0].min() + 0.05 * length, tip
    assert tip[1] < rig.extremities[0, 1] - 0.02 * length, (tip, rig.extremities[0])


@pytest.mark.parametrize("path", ["beast.obj", "wolf/wolf-1.obj", "crane/mesh_0000.obj"])
def test_a_head_that_does_not_fork_forward_has_no_jaw(path):
    """The beast, the wolf and the dancer: no branch off their heads is a jaw (an ear rises above
    the head's end, the dancer's head ends in one)."""
    v, f = real(path)
    assert "jaw" not in build_rig(v, f).chain_roles


def test_the_beasts_head_is_no_tail():
    """The beast stands upright: the back of its head, a branch from its neck that reaches up,
    is no tail (a tail leaves the hips away from the head); its legs are sided."""
    v, f = real("beast.obj")
    rig = build_rig(v, f)
    assert "tail" not in rig.chain_roles, rig.chain_names
    assert {"leg.L", "leg.R", "arm.L", "arm.R"} <= set(rig.chain_names), rig.chain_names


def test_the_beasts_spine_ends_in_its_head_and_its_nape_is_a_branch_of_its_own():
    """The beast's hunched head: the rings from its chest go on over the crown and down the back
    of its neck to a hump. The spine ends at the top of the head (above 85 % of the height, where
    it was at the hump, 58 %), and the hump behind the neck is the end of a chain of its own that
    leaves the spine, lower and behind the spine's end."""
    v, f = real("beast.obj")
    rig = build_rig(v, f)
    canonical = character_frame(v, f).canonical
    cv = canonical(v)
    zmin, height = cv[:, 2].min(), float(np.ptp(cv[:, 2]))
    b = rig.bones
    spine = np.flatnonzero(b.chains == 0)
    head = canonical(b.tails[spine[-1:]])[0]
    assert head[2] - zmin > 0.85 * height, head
    tips = canonical(rig.extremities)
    hump = [
        i
        for i in range(1, len(rig.chain_names))
        if rig.chain_parents[i] == 0 and tips[i, 1] > head[1] + 0.1 * height and tips[i, 2] < head[2] - 0.2 * height
    ]
    assert len(hump) == 1, [(n, t) for n, t in zip(rig.chain_names, tips.round(1))]
    assert abs(tips[hump[0], 0]) < 0.05 * float(np.ptp(cv[:, 0]))  # on the mirror plane


def test_the_dancer_faces_the_way_it_walks():
    """The dancer's walk (frames 0000-0080, its legs apart front-back and its mirror plane poor):
    every frame faces within 30 degrees of the way its body moves from the first frame to the
    last (its toes point there, whichever foot is planted), and every frame of the take is
    upright the same way."""
    frames = [real(f"crane/mesh_{k:04d}.obj") for k in range(0, 160, 20)]
    found = [character_frame(v, f) for v, f in frames]
    assert all(np.allclose(fr.up, found[0].up) for fr in found), [fr.up for fr in found]
    up = found[0].up
    heading = frames[4][0].mean(0) - frames[0][0].mean(0)
    heading -= (heading @ up) * up
    heading /= np.linalg.norm(heading)
    cosines = np.array([fr.forward @ heading for fr in found[:5]])
    assert (cosines > np.cos(np.radians(30))).all(), cosines


def test_the_dancers_arms_start_at_its_shoulders_with_a_knee_raised():
    """The dancer with a knee raised and turned (0140): both arms start at the shoulders (above
    3/4 of its height, not at a forearm) and reach out to their own sides."""
    v, f = real("crane/mesh_0140.obj")
    rig = build_rig(v, f)
    c = character_frame(v, f).canonical
    low, height = c(v)[:, 2].min(), float(np.ptp(c(v)[:, 2]))
    b = rig.bones
    for name, side in (("arm.L", 1.0), ("arm.R", -1.0)):
        chain = np.flatnonzero(b.chains == rig.chain_names.index(name))
        head, tail = c(b.heads[chain[:1]])[0], c(b.tails[chain[-1:]])[0]
        assert head[2] - low > 0.75 * height, (name, (head[2] - low) / height)
        assert side * tail[0] > 0.2 * height, (name, tail[0] / height)


def tail_sections(v: np.ndarray, f: np.ndarray, back: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The centres ``(S, 3)`` and radii ``(S,)`` of the mesh's cross-sections through its tail,
    planes across ``back`` (unit, from the head toward the tail) 2 % of the length apart from
    the rearmost vertex forward: in each, the part (faces joined across edges) nearest the
    previous section's centre."""
    mesh = trimesh.Trimesh(v, f, process=False)
    along = v @ back
    adj = mesh.face_adjacency
    prev, centres, radii = v[along.argmax()], [], []
    for t in np.arange(along.max(), along.min(), -0.02 * np.ptp(along))[1:]:
        seg, faces = trimesh.intersections.mesh_plane(mesh, back, back * t, return_faces=True)
        on = np.zeros(len(f), dtype=bool)
        on[faces] = True
        label = components(len(f), adj[on[adj].all(1)])[faces]
        near = label[np.linalg.norm(seg.mean(1) - prev, axis=1).argmin()]
        part = seg[label == near].reshape(-1, 3)
        prev = part.mean(0)
        centres.append(prev)
        radii.append(np.linalg.norm(part - prev, axis=1).max())
    return np.array(centres), np.array(radii)


def test_the_wolfs_tail_starts_where_it_leaves_the_body():
    """The wolf's tail chain starts where the tail leaves the rump: within 1.5 tail radii of the
    centre of the last cross-section through the tail (from its tip forward) before the section
    widens abruptly (more than doubles) into the body, not a third of the way down the tail,
    whose upper part as thick as its root the rump's rings would keep for the spine."""
    v, f = real("wolf/wolf-1.obj")
    rig = build_rig(v, f)
    tails = [i for i, r in enumerate(rig.chain_roles) if r == "tail"]
    assert len(tails) == 1, rig.chain_names
    centres, radii = tail_sections(v, f, -rig.forward / np.linalg.norm(rig.forward))
    body = 1 + int(np.flatnonzero(radii[1:] > 2.0 * radii[:-1])[0])
    radius = float(np.median(radii[:body]))
    head = rig.bones.heads[np.flatnonzero(rig.bones.chains == tails[0])[0]]
    gap = float(np.linalg.norm(head - centres[body - 1]))
    assert gap < 1.5 * radius, (gap, radius, head, centres[body - 1])
