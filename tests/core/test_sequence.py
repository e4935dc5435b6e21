"""One skeleton across poses (``core.sequence``): on the captured dancer and the wolf (the same
vertices in every pose, the truth of the correspondence) and a procedural bending capsule, the
spheres keep more surface vertices than the rigid carry of their cells, the centers stay inside
every pose, the skeleton is one piece with the same links in every pose, the rig reproduces the
poses, and bad sequences are refused with the problem named."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh

from point2skeleton_addon.core.cli import main
from point2skeleton_addon.core.errors import InputError
from point2skeleton_addon.core.sequence import SequenceOptions, skeletonize_sequence
from point2skeleton_addon.core.sequence.measure import mesh_winding, pieces, vertex_agreement
from tools.evaluate_sequence import DATA, bent_capsule, rigid_carry
from tools.evaluate_sequence import read_mesh as load_mesh

POSES = {"crane": ("crane", "mesh_*.obj", 4), "wolf": ("wolf", "wolf-*.obj", 4)}


def _poses(name: str) -> list[trimesh.Trimesh]:
    folder, pattern, count = POSES[name]
    files = sorted((DATA / folder).glob(pattern))[:count]
    if not files:
        pytest.skip(f"the {name} poses are not under {DATA / folder} (the shared character data)")
    return [load_mesh(f) for f in files]


@pytest.mark.parametrize("name", list(POSES))
def test_real_sequence_keeps_vertices_on_their_spheres(name: str) -> None:
    meshes = _poses(name)
    v = np.stack([m.vertices for m in meshes])
    seq = skeletonize_sequence(meshes, SequenceOptions(correspondence="vertices"))
    assert seq.centers.shape[0] == len(meshes) and seq.radii.shape == seq.centers.shape[:2]
    others = np.arange(len(meshes)) != seq.reference
    agree = vertex_agreement(v, seq.centers, seq.radii, seq.reference)[others]
    ref = seq.pose(seq.reference)
    base_c = rigid_carry(v, seq.reference, ref.centers, ref.radii)
    base = vertex_agreement(v, base_c, np.broadcast_to(ref.radii, base_c.shape[:2]), seq.reference)[others]
    assert agree.mean() >= 0.8 and agree.mean() > base.mean(), (agree, base)
    for p, mesh in enumerate(meshes):
        inside = mesh_winding(mesh.vertices, mesh.faces, seq.centers[p], exact=True) > 0.5
        assert inside.mean() >= 0.95, (p, inside.mean())
        assert (seq.radii[p] > 0).all()
    assert pieces(seq.centers.shape[1], seq.edges, seq.faces) == 1


def test_rig_reproduces_the_poses() -> None:
    meshes = _poses("wolf")[:3]
    seq = skeletonize_sequence(meshes, SequenceOptions(correspondence="vertices", rig=True, rig_iterations=4))
    rig = seq.rig
    assert rig is not None
    b = len(rig.names)
    assert rig.transforms.shape == (3, b, 4, 4) and rig.weights.shape == (len(meshes[0].vertices), b)
    w = rig.weights.astype(np.float64)
    assert (w >= 0).all() and np.allclose(w.sum(1), 1, atol=1e-5) and ((w > 0).sum(1) <= 4).all()
    rot = rig.transforms[..., :3, :3]
    assert np.allclose(rot @ np.swapaxes(rot, -1, -2), np.eye(3), atol=1e-6)  # rigid bones
    rest = np.asarray(meshes[seq.reference].vertices, np.float64)
    diag = np.linalg.norm(np.ptp(rest, axis=0))
    for p, mesh in enumerate(meshes):
        error = np.linalg.norm(rig.posed(rest, p) - mesh.vertices, axis=1).mean() / diag
        assert error <= 0.01 and np.isclose(error, rig.errors[p])


def test_bending_capsule_follows_its_bend() -> None:
    meshes = bent_capsule(3)
    v = np.stack([m.vertices for m in meshes])
    seq = skeletonize_sequence(meshes, SequenceOptions(reference=0))
    assert seq.correspondence == "vertices" and seq.reference == 0
    agree = vertex_agreement(v, seq.centers, seq.radii, 0)
    assert agree.min() >= 0.9, agree
    # the spheres of the upper half turn with it: at 90 degrees their centers lie along -y, at z ~ 0
    top = seq.centers[0][:, 2] > 0.4
    assert top.any() and (seq.centers[-1][top, 1] < -0.3).all() and (np.abs(seq.centers[-1][top, 2]) < 0.1).all()
    for p, mesh in enumerate(meshes):
        assert (mesh_winding(mesh.vertices, mesh.faces, seq.centers[p], exact=True) > 0.5).all()


def test_registration_without_shared_vertices() -> None:
    """Poses resampled to different vertex counts are registered frame to frame (no vertex order)."""
    meshes = bent_capsule(3)
    finer = trimesh.remesh.subdivide(meshes[1].vertices, meshes[1].faces)
    resampled = [trimesh.Trimesh(finer[0], finer[1])]
    seq = skeletonize_sequence([meshes[0], *resampled], SequenceOptions(reference=0))
    assert seq.correspondence == "registration"
    inside = mesh_winding(meshes[1].vertices, meshes[1].faces, seq.centers[1], exact=True) > 0.5
    assert inside.mean() >= 0.95
    # each sphere stays on its own half: the upper half's spheres above the joint, the lower ones below
    lower = seq.centers[0][:, 2] < -0.2
    assert (seq.centers[1][lower, 2] < 0).all()


def test_bad_sequences_are_refused(tmp_path: Path) -> None:
    capsule = bent_capsule(2)
    with pytest.raises(InputError, match="at least two poses"):
        skeletonize_sequence(capsule[:1])
    other = trimesh.creation.icosphere(3)
    with pytest.raises(InputError, match="vertices"):
        skeletonize_sequence([capsule[0], other], SequenceOptions(correspondence="vertices"))
    shuffled = trimesh.Trimesh(capsule[1].vertices, capsule[1].faces[::-1], process=False)
    with pytest.raises(InputError, match="triangles differ"):
        skeletonize_sequence([capsule[0], shuffled], SequenceOptions(correspondence="vertices"))
    with pytest.raises(InputError, match="NaN"):
        skeletonize_sequence([capsule[0].vertices, np.full((50, 3), np.nan)])
    with pytest.raises(InputError, match="out of range"):
        skeletonize_sequence(capsule, SequenceOptions(reference=5))
    with pytest.raises(InputError, match="correspondence"):
        SequenceOptions(correspondence="magic")
    bad = tmp_path / "bad.obj"
    bad.write_text("not a mesh\n")
    good = tmp_path / "good.obj"
    capsule[0].export(good)
    assert main(["sequence", str(good), "-o", str(tmp_path / "out.npz")]) == 2
    assert main(["sequence", str(good), str(bad), "-o", str(tmp_path / "out.npz")]) == 2


def test_cli_writes_one_skeleton_for_all_poses(tmp_path: Path) -> None:
    paths = []
    for i, mesh in enumerate(bent_capsule(3)):
        paths.append(tmp_path / f"pose{i}.obj")
        mesh.export(paths[-1])
    out = tmp_path / "seq.npz"
    assert main(["sequence", *map(str, paths), "--output", str(out), "--rig", "--rig-iterations", "2"]) == 0
    with np.load(out) as d:
        p, n = d["radii"].shape
        assert p == 3 and d["centers"].shape == (p, n, 3) and d["edges"].shape[1] == 2 and d["faces"].shape[1] == 3
        assert d["bone_transforms"].shape[:2] == (3, len(d["bone_names"]))
        assert d["weights"].shape[1] == len(d["bone_names"])
