"""Measure "Armature from Skeleton" on the procedural characters (tests/support/characters.py), with the
extension's own operator in bpy, as a user would run it.

    .venv/bin/python -m tools.eval_rig [--faces 40000] [--skinning AUTO|SURFACE] [--only human cow] [--write-docs]
    .venv/bin/python -m tools.eval_rig --real [--turns 6] [--write-docs]
    .venv/bin/python -m tools.eval_rig --frames [--write-docs]
    .venv/bin/python -m tools.eval_rig --dense [--write-docs]

With ``--real``, the real characters of ``../shared/data/characters`` (alligator, beast, crane
frame 0, wolf pose 0) are rigged by ``core.rig.build_rig``: the top-6 reach with the up and
facing found from the shape; the same mesh turned on import by each of the 24 rotations between
the axes (how many find the same up and facing), and rigged for ``--turns`` of them (the worst
one's reach, and how many give the same chains, roles and bones); and each limb posed 45
degrees with the rig's surface weights (``pose_checks``: linear blend skinning in numpy):
vertices without weight, the worst leak outside the limb, the share of the chains hanging from a
limb that do not follow it, and the worst edge stretch.

With ``--frames``, every frame of the captured dancer's walk (``crane/mesh_*.obj``) is rigged
the same way (without the turned imports): its chains, how many are sided (``.L`` / ``.R``), their
names, the top-6 reach and the worst leak and stretch of ``pose_checks``.

With ``--dense``, dense, open and several-shell meshes made from the real characters
(``dense_cases``): their shells and open edges, ``pose_checks``, and the CPU seconds of the rig
and of its weights.

Per character:
- ends: the share of its named extremities (hands, feet, head, tail tip, ears...) within 8 % of
  the bounding-box diagonal of a chain end (the last tail of a chain of bones);
- top-6: of the 6 most prominent geodesic extremities (farthest-point sampling of the distance
  along the surface, from the vertex nearest the centroid), how many lie that close to a chain end;
- leak: the worst limb chain's share of the vertices outside its limb (the character's own limb
  labels, a limb with what hangs from it) that move more than 0.5 % of the diagonal when its first
  bone is rotated by 45 degrees;
- unweighted: vertices without weight on a deforming bone; weights: what the operator used.
"""

from __future__ import annotations

import argparse
import itertools
import json
import re
from pathlib import Path

import bpy
import networkx as nx
import numpy as np
from mathutils import Matrix

from point2skeleton_addon import blender
from point2skeleton_addon.blender.geometry import new_mesh
from point2skeleton_addon.blender.rigging import vertex_group_weights
from tests.support import characters
from tests.support.posing import pose_limb
from tools import docs_page

NEAR = 0.08  # a chain end reaches an extremity within this fraction of the diagonal
MOVES = 0.005  # a vertex moves when displaced by more than this fraction of the diagonal
ANGLE = np.pi / 4


def geodesic_extremities(mesh, count: int = 6) -> np.ndarray:
    """``(count, 3)``: farthest-point samples of the surface distance, from the vertex nearest
    the centroid (the first sample is the farthest from it)."""
    e = mesh.edges_unique
    g = nx.Graph()
    g.add_weighted_edges_from(zip(e[:, 0].tolist(), e[:, 1].tolist(), mesh.edges_unique_length.tolist()))
    start = int(np.linalg.norm(mesh.vertices - mesh.vertices.mean(0), axis=1).argmin())

    def dist(src: int) -> np.ndarray:
        d = nx.single_source_dijkstra_path_length(g, src)
        out = np.full(len(mesh.vertices), np.inf)
        out[list(d)] = list(d.values())
        return out

    nearest = dist(start)
    picks = []
    for _ in range(count):
        k = int(np.argmax(np.where(np.isfinite(nearest), nearest, -1)))
        picks.append(k)
        nearest = np.minimum(nearest, dist(k))
    return mesh.vertices[picks]


def _evaluated(obj) -> np.ndarray:
    dg = bpy.context.evaluated_depsgraph_get()
    ev = obj.evaluated_get(dg)
    m = ev.to_mesh()
    co = np.empty(len(m.vertices) * 3)
    m.vertices.foreach_get("co", co)
    ev.to_mesh_clear()
    return co.reshape(-1, 3)


def _chains(arm) -> dict[str, list]:
    """Each chain's bones, by their roles (generic names: ``arm.L``, ``arm.L.001``), in order."""
    role = {v: k for k, v in json.loads(arm["p2s_roles"]).items()}
    out: dict[str, list] = {}
    for b in arm.data.bones:
        out.setdefault(re.sub(r"\.\d{3}$", "", role[b.name]), []).append(b)
    return {k: sorted(v, key=lambda b: role[b.name]) for k, v in out.items()}


def evaluate(name: str, faces: int, skinning: str) -> dict:
    for obj in list(bpy.data.objects):
        bpy.data.objects.remove(obj)
    ch = characters.build(name, faces)
    mesh = ch.mesh
    obj = bpy.data.objects.new(name, new_mesh(name, mesh.vertices, faces=mesh.faces))
    bpy.context.scene.collection.objects.link(obj)
    for o in bpy.context.scene.objects:
        o.select_set(False)
    obj.select_set(True)
    bpy.context.view_layer.objects.active = obj
    assert bpy.ops.point2skeleton.armature(skinning=skinning) == {"FINISHED"}
    arm = bpy.data.objects[f"{name}_rig"]
    diag = float(np.linalg.norm(mesh.extents))
    chains = _chains(arm)
    ends = np.array([arm.matrix_world @ bones[-1].tail_local for bones in chains.values()])

    def reached(points: np.ndarray) -> np.ndarray:
        return np.linalg.norm(points[:, None] - ends[None], axis=-1).min(1) < NEAR * diag

    named = reached(np.array(list(ch.ends.values())))
    top = reached(geodesic_extremities(mesh))
    names = [b.name for b in arm.data.bones]
    w = vertex_group_weights(obj, names)
    deform = np.array([b.use_deform for b in arm.data.bones])
    unweighted = int(((w * deform).sum(1) <= 0).sum())
    rest = _evaluated(obj)
    best_bone = w.argmax(1)
    leaks = {}
    for chain, bones in chains.items():
        if chain == "spine":
            continue
        ids = [names.index(b.name) for b in bones]
        mine = np.isin(best_bone, ids)
        if not mine.any():
            continue
        limb = ch.limbs[np.bincount(ch.labels[mine], minlength=len(ch.limbs)).argmax()]
        outside = ~np.isin(ch.labels, [ch.limbs.index(x) for x in ch.subtree(limb)])
        pb = arm.pose.bones[bones[0].name]
        pb.rotation_mode = "QUATERNION"
        pb.rotation_quaternion = Matrix.Rotation(ANGLE, 4, "X").to_quaternion()
        bpy.context.view_layer.update()
        moved = np.linalg.norm(_evaluated(obj) - rest, axis=1) > MOVES * diag
        pb.rotation_quaternion = (1, 0, 0, 0)
        bpy.context.view_layer.update()
        leaks[chain] = float(moved[outside].mean()) if outside.any() else 0.0
    worst = max(leaks, key=leaks.get) if leaks else "-"
    return {
        "name": name,
        "faces": len(mesh.faces),
        "chains": len(chains),
        "bones": len(names),
        "ends": f"{named.sum()}/{len(named)}",
        "ends_share": float(named.mean()),
        "top6": int(top.sum()),
        "leak": leaks.get(worst, 0.0),
        "leak_chain": worst,
        "unweighted": unweighted,
        "weights": arm["p2s_skinning"],
        "chain_names": sorted(chains),
        "heat_off": arm.get("p2s_heat_off_limb", float("nan")),
    }


REAL = ("alligator.obj", "beast.obj", "crane/mesh_0000.obj", "wolf/wolf-1.obj")


def axis_turns() -> list[np.ndarray]:
    """The 24 rotations ``(3, 3)`` that carry each axis onto an axis (the ways a mesh can be
    imported with its axes swapped), the identity first."""
    turns = [
        np.eye(3)[list(p)] * np.array(s)[:, None]
        for p in itertools.permutations(range(3))
        for s in itertools.product((1.0, -1.0), repeat=3)
    ]
    return [t for t in turns if np.linalg.det(t) > 0]


def evaluate_real(path: Path, rigged_turns: int = 6) -> dict:
    """The top-6 reach of the rig of one real character with the frame found, and the same mesh
    turned on import by each of the 24 ``axis_turns``: how many find the same up and facing,
    and for ``rigged_turns`` of them (spread over the 24, the identity left out) the worst
    top-6 and how many give the same rig (chain names and roles, bone names, and heads and
    tails within 1e-6 of the diagonal once turned back)."""
    import trimesh

    from point2skeleton_addon.core.rig import build_rig
    from point2skeleton_addon.core.rig.frame import axis_name, character_frame

    mesh = trimesh.load_mesh(path, process=False)
    v, f = np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces)
    diag = float(np.linalg.norm(mesh.extents))
    tips = geodesic_extremities(mesh)
    out: dict = {"name": path.stem if path.parent.name == "characters" else f"{path.parent.name}/{path.stem}"}

    def reach(rig, points: np.ndarray) -> int:
        last = [np.flatnonzero(rig.bones.chains == c)[-1] for c in range(len(rig.chain_names))]
        ends = rig.bones.tails[last]
        return int((np.linalg.norm(points[:, None] - ends[None], axis=-1).min(1) < NEAR * diag).sum())

    rig = build_rig(v, f)
    out["found"], out["found_chains"] = reach(rig, tips), len(rig.chain_names)
    out["frame"] = f"up {axis_name(rig.up)}, facing {axis_name(rig.forward)}"
    out["sided"] = sum(n.endswith((".L", ".R")) for n in rig.chain_names)
    out.update(pose_checks(rig, v, f))
    turns = axis_turns()
    out["turns"] = len(turns)
    out["same_frame"] = 0
    for rot in turns:
        g = character_frame(v @ rot.T, f)
        out["same_frame"] += int(np.allclose(g.up @ rot, rig.up) and np.allclose(g.forward @ rot, rig.forward))
    picked = np.unique(np.linspace(1, len(turns) - 1, max(1, min(rigged_turns, len(turns) - 1))).round().astype(int))
    turned_reach, same = [], 0
    for rot in (turns[i] for i in picked):
        t = build_rig(v @ rot.T, f)
        turned_reach.append(reach(t, tips @ rot.T))
        same += int(
            t.chain_names == rig.chain_names
            and t.chain_roles == rig.chain_roles
            and t.bones.names == rig.bones.names
            and np.abs(t.bones.heads @ rot - rig.bones.heads).max() < 1e-6 * diag
            and np.abs(t.bones.tails @ rot - rig.bones.tails).max() < 1e-6 * diag
        )
    out["turned"], out["same"], out["rigged_turns"] = min(turned_reach), same, len(picked)
    out["faces"] = len(mesh.faces)
    return out


def pose_checks(rig, vertices: np.ndarray, faces: np.ndarray) -> dict:
    """Each limb chain's first bone turned 45 degrees (about its roll's up vector crossed with
    it), the mesh deformed by linear blend skinning with the rig's weights; the worst over the
    limbs of: the share of the vertices outside the limb (the rig's own chains other than the
    limb and those hanging from it) that move more than MOVES of the diagonal; the share of the
    vertices of the chains hanging from it (fingers, toes) that do not follow it rigidly; the
    longest edge over its rest length. Also the vertices without weight."""
    diag = float(np.linalg.norm(np.ptp(vertices, 0)))
    edges = np.unique(np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1), axis=0)
    rest_len = np.maximum(np.linalg.norm(vertices[edges[:, 0]] - vertices[edges[:, 1]], axis=1), 1e-12 * diag)
    w = rig.weights.astype(np.float64)
    worst = {"leak": 0.0, "leak_chain": "-", "behind": 0.0, "stretch": 1.0, "stretch_chain": "-"}
    for c in range(1, len(rig.chain_names)):
        limb = pose_limb(rig, vertices, c, w, ANGLE)
        if limb is None:
            continue
        sub, turned, posed = limb
        moves = np.linalg.norm(posed - vertices, axis=1) > MOVES * diag
        outside = ~np.isin(rig.vertex_chain, sorted(sub))
        leak = float(moves[outside].mean()) if outside.any() else 0.0
        hanging = np.isin(rig.vertex_chain, sorted(sub - {c}))
        behind = (
            float((np.linalg.norm(posed - turned, axis=1)[hanging] > MOVES * diag).mean()) if hanging.any() else 0.0
        )
        stretch = float((np.linalg.norm(posed[edges[:, 0]] - posed[edges[:, 1]], axis=1) / rest_len).max())
        name = rig.chain_names[c]
        if leak > worst["leak"]:
            worst["leak"], worst["leak_chain"] = leak, name
        if stretch > worst["stretch"]:
            worst["stretch"], worst["stretch_chain"] = stretch, name
        worst["behind"] = max(worst["behind"], behind)
    worst["unweighted"] = int((w.sum(1) <= 0).sum())
    return worst


def main_real(args) -> None:
    """The table of the real characters (``--real``)."""
    root = Path(__file__).resolve().parents[2] / "shared" / "data" / "characters"
    rows = [evaluate_real(root / p, args.turns) for p in REAL if (root / p).exists()]
    with docs_page.capture() as out:
        print(
            "| character | faces | up and facing found | top-6 reached | chains (sided) | same frame turned | "
            "same rig turned | top-6 reached turned (worst) | unweighted | worst leak (chain) | "
            "hanging chains behind | worst stretch (chain) |"
        )
        print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
        for r in rows:
            print(
                f"| {r['name']} | {r['faces']} | {r['frame']} | {r['found']}/6 | {r['found_chains']} ({r['sided']}) | "
                f"{r['same_frame']}/{r['turns']} | {r['same']}/{r['rigged_turns']} | {r['turned']}/6 | "
                f"{r['unweighted']} | {100 * r['leak']:.2f} % ({r['leak_chain']}) | {100 * r['behind']:.2f} % | "
                f"{r['stretch']:.2f}x ({r['stretch_chain']}) |"
            )
        if rows:
            found = np.mean([r["found"] / 6 for r in rows])
            turned = np.mean([r["turned"] / 6 for r in rows])
            print(f"\ntop-6 reached: {100 * found:.0f} % on average ({100 * turned:.0f} % turned, each one's worst)")
    docs_page.publish(args, "eval_rig", "real-characters", out.getvalue(), "core.rig.build_rig")


def evaluate_frame(path: Path) -> dict:
    """The rig of one frame of a captured sequence: its up and facing, chain names, sided
    chains, top-6 reach and ``pose_checks``."""
    import trimesh

    from point2skeleton_addon.core.rig import build_rig, frame

    mesh = trimesh.load_mesh(path, process=False)
    v, f = np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces)
    diag = float(np.linalg.norm(mesh.extents))
    rig = build_rig(v, f)
    last = [np.flatnonzero(rig.bones.chains == c)[-1] for c in range(len(rig.chain_names))]
    gap = np.linalg.norm(geodesic_extremities(mesh)[:, None] - rig.bones.tails[last][None], axis=-1)
    out = {"name": path.stem, "chain_names": list(rig.chain_names), "found": int((gap.min(1) < NEAR * diag).sum())}
    out["sided"] = sum(n.endswith((".L", ".R")) for n in rig.chain_names)
    out["frame"] = f"up {frame.axis_name(rig.up)}, facing {frame.axis_name(rig.forward)}"
    out.update(pose_checks(rig, v, f))
    return out


def main_frames(args) -> None:
    """The table of the captured dancer's walk, one row a frame (``--frames``)."""
    root = Path(__file__).resolve().parents[2] / "shared" / "data" / "characters" / "crane"
    rows = [evaluate_frame(p) for p in sorted(root.glob("mesh_*.obj"))]
    with docs_page.capture() as out:
        print(
            "| frame | up and facing found | chains (sided) | chain names | top-6 reached | worst leak (chain) | "
            "worst stretch (chain) |"
        )
        print("| --- | --- | --- | --- | --- | --- | --- |")
        for r in rows:
            print(
                f"| {r['name']} | {r['frame']} | {len(r['chain_names'])} ({r['sided']}) | "
                f"{', '.join(r['chain_names'])} | "
                f"{r['found']}/6 | {100 * r['leak']:.2f} % ({r['leak_chain']}) | "
                f"{r['stretch']:.2f}x ({r['stretch_chain']}) |"
            )
        if rows:
            both = sum({"leg.L", "leg.R"} <= set(r["chain_names"]) for r in rows)
            print(f"\nframes with a left and a right leg: {both} of {len(rows)}")
    docs_page.publish(args, "eval_rig", "crane-frames", out.getvalue(), "core.rig.build_rig")


def dense_cases(root: Path) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """The meshes of ``--dense``, each a name, vertices ``(V, 3)`` and triangles ``(F, 3)``: the
    wolf subdivided twice (160k triangles), the beast (open, its feet shells of their own)
    subdivided once (260k), the dancer with the faces of the top of its head taken off (an open
    mesh with vertices in no triangle), and the wolf with a separate ball above its back."""
    import trimesh

    def load(path: str) -> tuple[np.ndarray, np.ndarray]:
        m = trimesh.load_mesh(root / path, process=False)
        return np.asarray(m.vertices, dtype=np.float64), np.asarray(m.faces, dtype=np.int64)

    def subdivided(v: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        sub = trimesh.remesh.subdivide(v, f)
        return np.asarray(sub[0], dtype=np.float64), np.asarray(sub[1], dtype=np.int64)

    out = []
    if (root / "wolf/wolf-1.obj").exists():
        v, f = load("wolf/wolf-1.obj")
        out.append(("wolf, subdivided twice", *subdivided(*subdivided(v, f))))
        d = float(np.linalg.norm(np.ptp(v, 0)))
        ball = trimesh.creation.icosphere(subdivisions=2, radius=0.03 * d)
        top = v[v[:, 1].argmax()] + [0, 0.06 * d, 0]
        out.append(
            ("wolf and a ball above it", np.vstack([v, ball.vertices + top]), np.vstack([f, ball.faces + len(v)]))
        )
    if (root / "beast.obj").exists():
        out.append(("beast (open, several shells), subdivided", *subdivided(*load("beast.obj"))))
    if (root / "crane/mesh_0000.obj").exists():
        v, f = load("crane/mesh_0000.obj")
        h = v[:, 1]
        cut = (h[f] > h.max() - 0.03 * np.ptp(h)).all(1)  # the crown's faces taken off, its vertices left loose
        loose = len(v) - len(np.unique(f[~cut]))
        out.append((f"dancer, head cut open ({loose} loose vertices)", v, f[~cut]))
    return out


def evaluate_dense(name: str, v: np.ndarray, f: np.ndarray) -> dict:
    """One ``--dense`` mesh: its shells and open edges, the rig's ``pose_checks`` and the CPU
    seconds (the process clock) of the whole rig and of its weights (``surface_weights`` and
    ``smoothed``, timed where ``core.rig.build`` calls them)."""
    import time

    from point2skeleton_addon.core.rig import build
    from point2skeleton_addon.core.rig.surface import components

    e = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    edges, uses = np.unique(e, axis=0, return_counts=True)
    used = np.unique(f)
    shells = len(np.unique(components(len(v), edges)[used]))
    spent = [0.0]

    def timed(fn):
        def run(*a, **k):
            start = time.process_time()
            try:
                return fn(*a, **k)
            finally:
                spent[0] += time.process_time() - start

        return run

    kept = build.surface_weights, build.smoothed
    build.surface_weights, build.smoothed = timed(kept[0]), timed(kept[1])
    try:
        start = time.process_time()
        rig = build.build_rig(v, f)
        total = time.process_time() - start
    finally:
        build.surface_weights, build.smoothed = kept
    out = {"name": name, "faces": len(f), "vertices": len(used), "shells": shells, "open_edges": int((uses == 1).sum())}
    out.update(pose_checks(rig, v, f))
    out.update(chains=len(rig.chain_names), seconds=total, weights_seconds=spent[0])
    return out


def main_dense(args) -> None:
    """The table of the dense, open and several-shell meshes (``--dense``)."""
    root = Path(__file__).resolve().parents[2] / "shared" / "data" / "characters"
    rows = [evaluate_dense(*case) for case in dense_cases(root)]
    with docs_page.capture() as out:
        print(
            "| mesh | faces | shells | open edges | chains | unweighted | worst leak (chain) | "
            "worst stretch (chain) | rig CPU s | weights CPU s |"
        )
        print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
        for r in rows:
            print(
                f"| {r['name']} | {r['faces']} | {r['shells']} | {r['open_edges']} | {r['chains']} | "
                f"{r['unweighted']} | "
                f"{100 * r['leak']:.2f} % ({r['leak_chain']}) | {r['stretch']:.2f}x ({r['stretch_chain']}) | "
                f"{r['seconds']:.1f} | {r['weights_seconds']:.1f} |"
            )
    docs_page.publish(args, "eval_rig", "dense-meshes", out.getvalue(), "core.rig.build_rig, process CPU time")


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--faces", type=int, default=40_000)
    p.add_argument("--skinning", choices=["AUTO", "SURFACE"], default="AUTO")
    p.add_argument("--only", nargs="*", default=None)
    p.add_argument("--real", action="store_true", help="the real characters of ../shared/data/characters")
    p.add_argument("--frames", action="store_true", help="every frame of the captured dancer's walk")
    p.add_argument("--dense", action="store_true", help="dense (100k+ faces), open and several-shell meshes")
    p.add_argument("--turns", type=int, default=6, help="with --real: how many of the 24 axis turns are rigged")
    docs_page.add_options(p, "quality.md")
    args = p.parse_args(argv)
    if args.frames:
        main_frames(args)
        return
    if args.dense:
        main_dense(args)
        return
    if args.real:
        main_real(args)
        return
    bpy.ops.wm.read_factory_settings(use_empty=True)
    blender.register("point2skeleton_addon")
    rows = [evaluate(n, args.faces, args.skinning) for n in (args.only or characters.NAMES)]
    with docs_page.capture() as out:
        print(
            "| character | faces | chains | bones | ends reached | top-6 reached | worst leak (chain) | unweighted "
            "| bone heat off-limb | weights |"
        )
        print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
        for r in rows:
            print(
                f"| {r['name']} | {r['faces']} | {r['chains']} | {r['bones']} | {r['ends']} | {r['top6']}/6 | "
                f"{100 * r['leak']:.2f} % ({r['leak_chain']}) | {r['unweighted']} | {100 * r['heat_off']:.1f} % "
                f"| {r['weights']} |"
            )
        share = np.mean([r["ends_share"] for r in rows])
        fallback = sum(r["weights"] != "automatic" for r in rows)
        print(
            f"\nends reached: {100 * share:.0f} % on average; surface weights used on {fallback} of {len(rows)}; "
            "the chains:\n"
        )
        for r in rows:
            print(f"- {r['name']}: {', '.join(r['chain_names'])}")
    name = docs_page.slug(
        "characters",
        args.only and "+".join(args.only),
        args.skinning != "AUTO" and args.skinning.lower(),
        args.faces != 40_000 and f"faces-{args.faces}",
    )
    docs_page.publish(args, "eval_rig", name, out.getvalue(), f"bpy {bpy.app.version_string}")


if __name__ == "__main__":
    main()
