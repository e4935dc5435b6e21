"""Evaluate the engine on procedural test shapes whose medial axis is known, each given as a mesh
(``skeletonize(mesh)``: face normals, refined) and as a bare cloud of 2000 surface samples
(``skeletonize(points)``).

Shapes: a capsule (radius 0.12, 1.6 long tip to tip), a plate (1.6 x 1.0 x 0.06), a torus
(radii 0.5 and 0.12), a box (1.0 x 0.6 x 0.4), a U-shaped tube (radius 0.1), two separate parts
(a capsule beside a block: two skeletons expected), man-made shapes of parts thinner than the
point spacing joined to thicker ones (``thin_part_shapes``: an airplane, a table, a sheet-metal
bracket) and the organic characters of ``tests/support/characters.py`` (smooth unions of capsules and
ellipsoids). Every shape
is moved into the validation data's frame (bounding box centered, longest side [-1, 1]) first.

Per shape and input: connected pieces, isolated spheres, free ends (``metrics.free_ends``:
spheres with one link), curve-edge share, faces, crossing
triangle pairs, sheet holes and open loops (``metrics``), the median kink of the curves (the
turning angle in degrees at each sphere inside a chain, ``curves.kinks``: 0 straight, 30-40 for a
zigzag between crowded spheres; "-" for a shape with fewer than ``MIN_CHAIN`` such spheres),
median r / dist(center, surface) (exact distance to the mesh), share of spheres poking out by
more than 2 % of the diagonal, share of centers inside (the mesh's winding number), CD-MAT /
HD-MAT against the reference medial axis (``tools/medial_reference.py``: analytic for the
capsule, plate, torus, box and U, the parts' own for the thin-part shapes; inner Voronoi poles
for the characters), the authors' CD / HD-Recon against the 2000 samples, and the seconds
``skeletonize`` took.

    python -m tools.evaluate_shapes                       # all shapes, markdown table
    python -m tools.evaluate_shapes --shapes capsule plate --json out/shapes.json
    python -m tools.evaluate_shapes --noise 0.005       # as scans (0.5 % of the diagonal): bare clouds
                                                        # scattered, meshes bumpy (metrics.bumpy)
    python -m tools.evaluate_shapes --floaters 20       # bare clouds with 20 floaters (metrics.floaters);
                                                        # --keep-strays: the engine not told to ignore them
    python -m tools.evaluate_shapes --flip 0.1          # meshes with a tenth of their faces wound the other way
    python -m tools.evaluate_shapes --assembled --shapes airplane table bracket figure   # overlapping parts
    python -m tools.evaluate_shapes --cad               # a gear, a drilled block, a cup, a coil spring
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import trimesh

from point2skeleton_addon.core import SkeletonizeOptions, skeletonize
from point2skeleton_addon.core.skeleton.curves import kinks
from tools import docs_page, medial_reference, metrics

try:
    from tests.support import characters  # tests/support/characters.py (smooth unions of capsules and ellipsoids)
except ImportError:  # not on this checkout: the analytic shapes still run
    characters = None

BARE_POINTS = 2000
MIN_CHAIN = 5  # spheres inside curve chains that a shape's median kink is taken over (a sheet has none or a few)
CHARACTER_FACES = 20000


def _from_manifold(m) -> trimesh.Trimesh:
    mesh = m.to_mesh()
    return trimesh.Trimesh(np.asarray(mesh.vert_properties)[:, :3], np.asarray(mesh.tri_verts), process=True)


def capsule_solids(ends: np.ndarray, radius: float, segments: int) -> list:
    """manifold3d solids of the capsules of ``radius`` between end pairs ``(C, 2, 3)``: the hull
    of two copies of one ball of ``segments`` segments."""
    from manifold3d import Manifold

    ball = Manifold.sphere(radius, segments)
    return [Manifold.batch_hull([ball.translate(tuple(a)), ball.translate(tuple(b))]) for a, b in np.asarray(ends)]


def tube(path: np.ndarray, radius: float, segments: int = 48) -> trimesh.Trimesh:
    """The watertight union of capsules of ``radius`` along a polyline ``path`` ``(P, 3)``."""
    from manifold3d import Manifold, OpType

    caps = capsule_solids(np.stack([path[:-1], path[1:]], 1), radius, segments)
    return _from_manifold(Manifold.batch_boolean(caps, OpType.Add))


def u_path(half_gap: float = 0.35, arm: float = 1.0, count: int = 64) -> np.ndarray:
    """The center curve ``(P, 3)`` of the U: two vertical arms ``arm`` long at x = +-half_gap,
    joined below by a half circle of radius ``half_gap``."""
    u = np.linspace(np.pi, 2 * np.pi, count)
    bend = np.stack([half_gap * np.cos(u), np.zeros_like(u), half_gap * np.sin(u)], 1)
    return np.vstack([[[-half_gap, 0, arm]], bend, [[half_gap, 0, arm]]])


def analytic_shapes() -> dict[str, Callable[[], tuple[trimesh.Trimesh, Callable]]]:
    """name -> () -> (mesh, reference(count) -> (K, 3) medial-axis samples), in the shape's units."""

    def capsule():
        r, length = 0.12, 1.6
        mesh = trimesh.creation.capsule(height=length - 2 * r, radius=r, count=[48, 48])
        h = length / 2 - r
        return mesh, lambda n: medial_reference.segment([0, 0, -h], [0, 0, h], n)

    def plate():
        ext = (1.6, 1.0, 0.06)
        return trimesh.creation.box(extents=ext), lambda n: medial_reference.box_medial_surface(ext, n)

    def torus():
        mesh = trimesh.creation.torus(major_radius=0.5, minor_radius=0.12, major_sections=96, minor_sections=32)
        return mesh, lambda n: medial_reference.circle(0.5, n)

    def box():
        ext = (1.0, 0.6, 0.4)
        return trimesh.creation.box(extents=ext), lambda n: medial_reference.box_medial_surface(ext, n)

    def u_shape():
        path = u_path()
        return tube(path, 0.1), lambda n: medial_reference.polyline(path, n)

    def two_parts():  # a capsule beside a smaller box: two skeletons expected
        r = 0.1
        cap = trimesh.creation.capsule(height=1.0 - 2 * r, radius=r, count=[32, 32])
        cap.apply_translation([-0.4, 0, 0])
        ext = (0.4, 0.4, 0.3)
        block = trimesh.creation.box(extents=ext)
        block.apply_translation([0.4, 0, 0])
        mesh = trimesh.util.concatenate([cap, block])
        h = 0.5 - r

        def reference(n):
            axis = medial_reference.segment([-0.4, 0, -h], [-0.4, 0, h], n // 2)
            return np.vstack([axis, medial_reference.box_medial_surface(ext, n - n // 2) + [0.4, 0, 0]])

        return mesh, reference

    return {"capsule": capsule, "plate": plate, "torus": torus, "box": box, "U": u_shape, "two parts": two_parts}


Box = tuple[tuple[float, float, float], tuple[float, float, float]]  # center, extents
Capsule = tuple[tuple[float, float, float], tuple[float, float, float], float]  # end, end, radius

# man-made shapes of parts thinner than a bare cloud's spacing (about 0.05 once normalized) joined
# to thicker ones, as in ShapeNet's airplanes, tables and sheet metal: (boxes, capsules)
THIN_PARTS: dict[str, tuple[list[Box], list[Capsule]]] = {
    # a fuselage, wings and a tail of sheets 0.02 thick (about 0.4 spacings)
    "airplane": (
        [((0, 0, 0), (0.45, 1.9, 0.02)), ((-0.8, 0, 0.25), (0.25, 0.02, 0.35)), ((-0.8, 0, 0.02), (0.2, 0.6, 0.02))],
        [((-0.8, 0, 0), (0.8, 0, 0), 0.12)],
    ),
    # a top 0.03 thick on four legs 0.06 across
    "table": (
        [((0, 0, 0.4), (1.6, 1.0, 0.03))],
        [((x, y, -0.45), (x, y, 0.4), 0.03) for x in (-0.7, 0.7) for y in (-0.4, 0.4)],
    ),
    # a T of two sheets 0.01 thick (a fifth of a spacing)
    "bracket": ([((0, 0, 0.3), (2.0, 1.0, 0.01)), ((0, 0, -0.1), (2.0, 0.01, 0.8))], []),
}


# shapes met as assemblies (``--assembled``): a stick figure of capsules and a ball for a head,
# overlapping at the shoulders, hips and neck, as a kitbashed or game model gives it
ASSEMBLIES: dict[str, tuple[list[Box], list[Capsule]]] = {
    "figure": (
        [],
        [
            ((0, 0, 0.0), (0, 0, 0.9), 0.16),
            ((0, 0, 0.75), (0.6, 0, 0.6), 0.06),
            ((0, 0, 0.75), (-0.6, 0, 0.6), 0.06),
            ((0.1, 0, 0.05), (0.15, 0, -0.8), 0.08),
            ((-0.1, 0, 0.05), (-0.15, 0, -0.8), 0.08),
            ((0, 0, 1.12), (0, 0, 1.12), 0.14),
        ],
    ),
}


def part_solids(boxes: list[Box], capsules: list[Capsule]) -> list:
    """The manifold3d solids of axis-aligned boxes and capsules, one each."""
    from manifold3d import Manifold

    solids = [Manifold.cube(tuple(e), center=True).translate(tuple(c)) for c, e in boxes]
    for a, b, r in capsules:
        solids += capsule_solids(np.array([[a, b]], float), r, 32)
    return solids


def parts_union(boxes: list[Box], capsules: list[Capsule]) -> trimesh.Trimesh:
    """The watertight union (manifold3d) of axis-aligned boxes and capsules."""
    from manifold3d import Manifold, OpType

    return _from_manifold(Manifold.batch_boolean(part_solids(boxes, capsules), OpType.Add))


def parts_assembly(boxes: list[Box], capsules: list[Capsule]) -> trimesh.Trimesh:
    """The same parts as ``parts_union``, each a closed mesh of its own, overlapping where they
    join (as a CAD assembly or a kitbashed model gives them): one mesh, not their union."""
    return trimesh.util.concatenate([_from_manifold(m) for m in part_solids(boxes, capsules)])


def parts_medial(boxes: list[Box], capsules: list[Capsule], count: int) -> np.ndarray:
    """About ``count`` points ``(K, 3)`` on the parts' own medial axes (the boxes' medial
    surfaces, the capsules' axes), shared among the parts by size (area of a box's two larger
    sides, length times radius of a capsule): the reference medial axis of their union."""
    sizes = [np.prod(sorted(e)[1:]) for _, e in boxes] + [np.linalg.norm(np.subtract(b, a)) * r for a, b, r in capsules]
    take = np.maximum(1, np.round(count * np.asarray(sizes) / np.sum(sizes))).astype(int)
    parts = [medial_reference.box_medial_surface(e, k) + c for (c, e), k in zip(boxes, take)]
    parts += [medial_reference.segment(a, b, k) for (a, b, _), k in zip(capsules, take[len(boxes) :])]
    return np.vstack(parts)


def thin_part_shapes(table: dict | None = None) -> dict[str, Callable[[], tuple[trimesh.Trimesh, Callable]]]:
    """name -> () -> (mesh, reference) of the ``THIN_PARTS`` shapes, or of ``table``'s
    (``parts_union``, ``parts_medial``)."""
    table = THIN_PARTS if table is None else table

    def make(name):
        boxes, capsules = table[name]
        return parts_union(boxes, capsules), lambda n: parts_medial(boxes, capsules, n)

    return {name: (lambda name=name: make(name)) for name in table}


def cad_shapes() -> dict[str, Callable[[], tuple[trimesh.Trimesh, Callable]]]:
    """name -> () -> (mesh, reference) of machined and moulded parts (``--cad``), made with
    manifold3d's booleans: a gear (a disc with 12 teeth and a bore), a block with two drilled
    holes, a cup (wall and bottom 0.1 thick, about a bare cloud's spacing) and a coil spring
    (a helical tube); the reference is the inner Voronoi poles, as for the characters."""
    from manifold3d import Manifold

    def gear():
        body = Manifold.cylinder(0.3, 1.0, 1.0, 64)
        for k in range(12):
            a = 360.0 * k / 12
            tooth = Manifold.cube((0.25, 0.15, 0.3)).translate((-0.125, -0.075, 0)).translate((1.05, 0, 0))
            body = body + tooth.rotate((0, 0, a))
        return _from_manifold(body - Manifold.cylinder(0.4, 0.3, 0.3, 48).translate((0, 0, -0.05)))

    def block():
        solid = Manifold.cube((2, 1, 0.4), center=True)
        for x in (-0.5, 0.5):
            solid = solid - Manifold.cylinder(1, 0.2, 0.2, 48, center=True).translate((x, 0, 0))
        return _from_manifold(solid)

    def cup():
        outer, inner = Manifold.cylinder(1.5, 0.6, 0.8, 64), Manifold.cylinder(1.5, 0.5, 0.7, 64)
        return _from_manifold(outer - inner.translate((0, 0, 0.1)))

    def spring():
        t = np.linspace(0, 6 * np.pi, 400)
        return tube(np.c_[0.6 * np.cos(t), 0.6 * np.sin(t), t / (3 * np.pi)], 0.06)

    def with_poles(make):
        mesh = make()
        return mesh, lambda n, mesh=mesh: medial_reference.voronoi_poles(mesh, count=n)

    return {
        name: (lambda make=make: with_poles(make))
        for name, make in (("gear", gear), ("block", block), ("cup", cup), ("spring", spring))
    }


def character_shapes(faces: int) -> dict[str, Callable[[], tuple[trimesh.Trimesh, Callable]]]:
    if characters is None:
        return {}

    def make(name):
        mesh = characters.make(name, faces)
        return mesh, lambda n, mesh=mesh: medial_reference.voronoi_poles(mesh, count=n)

    return {name: (lambda name=name: make(name)) for name in characters.NAMES}


def count_parts(mesh: trimesh.Trimesh, min_share: float = 1e-3) -> int:
    """Connected parts of ``mesh`` holding at least ``min_share`` of its area (marching cubes
    can leave a few detached slivers, e.g. horn tips at coarse resolutions)."""
    comps = trimesh.graph.connected_components(mesh.face_adjacency, nodes=np.arange(len(mesh.faces)), min_len=1)
    areas = np.array([mesh.area_faces[c].sum() for c in comps])
    return int((areas >= min_share * mesh.area).sum())


def normalize(mesh: trimesh.Trimesh) -> np.ndarray:
    """The 4x4 similarity that centers ``mesh``'s bounding box and scales its longest side to 2."""
    lo, hi = mesh.bounds
    t = np.eye(4)
    t[:3, :3] *= 2 / (hi - lo).max()
    t[:3, 3] = -(lo + hi) / 2 * t[0, 0]
    return t


def score(skel, mesh: trimesh.Trimesh, points: np.ndarray, reference: np.ndarray, seed: int) -> dict:
    """The metrics of one skeleton of ``mesh`` (module docstring)."""
    count, isolated = metrics.pieces(skel)
    d = metrics.mesh_surface_distance(skel.centers, mesh.vertices, mesh.faces)
    inside = metrics.mesh_winding_number(skel.centers, mesh.vertices, mesh.faces) > 0.5
    fit = metrics.sphere_fit(skel.centers, skel.radii, d, inside, float(np.linalg.norm(np.ptp(mesh.vertices, 0))))
    mat_cd, mat_hd = metrics.chamfer_sum_hausdorff(metrics.sample_skeletal_mesh(skel, seed=seed)[:, :3], reference)
    acd, ahd = metrics.authors_recon(points, skel, seed=seed)
    turns = kinks(skel.centers, skel.edges, skel.faces)
    return {
        "spheres": skel.num_vertices,
        "pieces": count,
        "isolated": isolated,
        "ends": metrics.free_ends(skel),
        "curve_share": metrics.curve_share(skel),
        "faces": len(skel.faces),
        "crossing": len(metrics.crossing_triangles(skel.centers, skel.faces)),
        "holes": metrics.sheet_holes(skel),
        "open_loops": metrics.open_loops(skel),
        "unfilled": metrics.unfilled_share(skel),
        "kink": float(np.median(turns)) if len(turns) >= MIN_CHAIN else float("nan"),
        "ratio": fit["ratio"],
        "poke": fit["poke"],
        "inside": fit["inside"],
        "cd_mat": mat_cd,
        "hd_mat": mat_hd,
        "authors_cd": acd,
        "authors_hd": ahd,
    }


def unmet(row: dict) -> list[str]:
    """The acceptance conditions that a row misses: one piece per part, no isolated
    sphere, no crossing triangles, median r / d in [0.9, 1.1], <= 2 % poking out; a capsule
    >= 90 % curve edges, a plate some faces."""
    out = []
    if row["pieces"] != row.get("parts", 1):
        out.append(f"{row['pieces']} pieces for {row.get('parts', 1)} parts")
    if row["isolated"]:
        out.append(f"{row['isolated']} isolated")
    if row["crossing"]:
        out.append(f"{row['crossing']} crossing pairs")
    if not 0.9 <= row["ratio"] <= 1.1:
        out.append(f"r/d {row['ratio']:.2f}")
    if row["poke"] > 0.02:
        out.append(f"{row['poke']:.0%} poke out")
    if row["shape"] == "capsule" and row["curve_share"] < 0.9:
        out.append(f"{row['curve_share']:.0%} curve edges")
    if row["shape"] == "plate" and not row["faces"]:
        out.append("no faces")
    return out


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--shapes", nargs="*", help="names to run (default: all)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--character-faces", type=int, default=CHARACTER_FACES)
    p.add_argument("--reference-samples", type=int, default=10000)
    p.add_argument("--model-file", type=Path, help="model file (default: the bundled model)")
    p.add_argument(
        "--noise",
        type=float,
        default=0.0,
        help="the input as a scan's (Gaussian, this share of the diagonal): the bare samples scattered, the "
        "mesh's vertices moved along their normals (metrics.bumpy)",
    )
    p.add_argument(
        "--floaters", type=int, default=0, help="the bare samples with this many floaters (metrics.floaters)"
    )
    p.add_argument("--keep-strays", action="store_true", help="turn the engine's Ignore Strays off")
    p.add_argument(
        "--flip", type=float, default=0.0, help="the meshes with this share of their faces flipped (metrics.flip_faces)"
    )
    p.add_argument(
        "--assembled",
        action="store_true",
        help="the thin-part shapes' and the stick figure's (ASSEMBLIES) mesh input as their parts, each closed, "
        "overlapping (parts_assembly), not their union (which still scores, and gives the bare samples)",
    )
    p.add_argument(
        "--cad",
        action="store_true",
        help="the machined and moulded parts of cad_shapes instead (gear, block, cup, spring)",
    )
    p.add_argument("--bare-points", type=int, default=BARE_POINTS, help=f"bare input samples (default {BARE_POINTS})")
    p.add_argument(
        "--surface-points",
        type=int,
        default=SkeletonizeOptions.surface_points,
        help="the engine's Surface Points (SkeletonizeOptions.surface_points)",
    )
    p.add_argument("--json", type=Path, help="also write the results here")
    docs_page.add_options(p, "quality.md")
    args = p.parse_args(argv)

    shapes = analytic_shapes() | thin_part_shapes() | character_shapes(args.character_faces)
    assemblies = THIN_PARTS | ASSEMBLIES if args.assembled else {}
    shapes |= thin_part_shapes(ASSEMBLIES) if args.assembled else {}
    if characters is None:
        print("(tests/support/characters.py not found: the characters are left out)", file=sys.stderr)
    cad = cad_shapes()
    shapes |= cad
    names = args.shapes or [n for n in shapes if (n in cad) == args.cad]
    unknown = [n for n in names if n not in shapes]
    if unknown:
        p.error(f"unknown shapes {unknown}; known: {list(shapes)}")

    rows = []
    for name in names:
        mesh, reference = shapes[name]()
        t = normalize(mesh)
        mesh = mesh.copy()
        mesh.apply_transform(t)
        ref = trimesh.transform_points(reference(args.reference_samples), t)
        points = np.asarray(trimesh.sample.sample_surface(mesh, args.bare_points, seed=args.seed)[0])
        # the input as a scan gives it with --noise: a bumpy mesh and scattered samples; scored against the
        # clean mesh and samples (the true surface)
        diagonal = float(np.linalg.norm(np.ptp(mesh.vertices, 0)))
        scanned_mesh = metrics.flip_faces(metrics.bumpy(mesh, args.noise, diagonal, args.seed), args.flip, args.seed)
        scanned = metrics.floaters(metrics.scatter(points, args.noise, diagonal, args.seed), args.floaters, args.seed)
        parts = count_parts(mesh)
        if name in assemblies:  # the mesh input as overlapping parts; the union scores
            scanned_mesh = parts_assembly(*assemblies[name])
            scanned_mesh.apply_transform(t)
        for mode, data in (("mesh", scanned_mesh), ("bare", scanned)):
            start = time.perf_counter()
            options = SkeletonizeOptions(
                seed=args.seed, ignore_strays=not args.keep_strays, surface_points=args.surface_points
            )
            skel = skeletonize(data, options=options, model_file=args.model_file)
            seconds = time.perf_counter() - start
            row = {"shape": name, "input": mode, "parts": parts} | score(skel, mesh, points, ref, args.seed)
            rows.append(row | {"seconds": seconds})
            print(f"{name} {mode}: done", file=sys.stderr)

    cols = [
        ("pieces", "pieces", "d"),
        ("isolated", "isolated", "d"),
        ("ends", "ends", "d"),
        ("curve edges", "curve_share", "%"),
        ("faces", "faces", "d"),
        ("crossing pairs", "crossing", "d"),
        ("sheet holes", "holes", "d"),
        ("open loops", "open_loops", "d"),
        ("unfilled loops", "unfilled", "%"),
        ("kink", "kink", ".0f"),
        ("r / d", "ratio", ".2f"),
        ("poke out", "poke", "%"),
        ("inside", "inside", "%"),
        ("CD-MAT", "cd_mat", ".4f"),
        ("HD-MAT", "hd_mat", ".4f"),
        ("CD authors", "authors_cd", ".4f"),
        ("HD authors", "authors_hd", ".4f"),
        ("s", "seconds", ".2f"),
    ]

    def cell(v, f):
        if isinstance(v, float) and np.isnan(v):
            return "-"
        return f"{v:.0%}" if f == "%" else (f"{v:.1f}" if f == "d" and isinstance(v, float) else format(v, f))

    with docs_page.capture() as out:
        print("| shape | input | " + " | ".join(c[0] for c in cols) + " |")
        print("| --- | --- |" + " --- |" * len(cols))
        summary = {}
        for mode in ("mesh", "bare"):
            sel = [r for r in rows if r["input"] == mode]
            for r in sel:
                print(f"| {r['shape']} | {mode} | " + " | ".join(cell(r[k], f) for _, k, f in cols) + " |")
            summary[mode] = {k: float(np.mean([r[k] for r in sel])) for _, k, _ in cols}
            summary[mode]["ratio"] = float(np.median([r["ratio"] for r in sel]))
            summary[mode]["kink"] = float(np.nanmean([r["kink"] for r in sel]))  # over the shapes with curves
            print(f"| **mean** | {mode} | " + " | ".join(cell(summary[mode][k], f) for _, k, f in cols) + " |")
        for r in rows:
            r["unmet"] = unmet(r)
        missed = [r for r in rows if r["unmet"]]
        print(
            f"\n(r / d: the median over all shapes' medians)\n\nacceptance conditions: {len(rows) - len(missed)} of "
            f"{len(rows)} rows meet them all" + ("; not met:\n" if missed else "")
        )
        for r in missed:
            print(f"- {r['shape']} {r['input']}: {', '.join(r['unmet'])}")
    name = docs_page.slug(
        "cad" if args.cad else "shapes",
        args.shapes and "+".join(args.shapes),
        args.assembled and "assembled",
        args.noise and f"noise-{args.noise:g}",
        args.floaters and f"floaters-{args.floaters}",
        args.keep_strays and "keep-strays",
        args.flip and f"flip-{args.flip:g}",
        args.bare_points != BARE_POINTS and f"bare-{args.bare_points}",
        args.surface_points != SkeletonizeOptions.surface_points and f"surface-{args.surface_points}",
    )
    docs_page.publish(args, "evaluate_shapes", name, out.getvalue())
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"rows": rows, "summary": summary}, indent=1))


if __name__ == "__main__":
    main()
