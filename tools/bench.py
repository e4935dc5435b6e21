"""Per-stage timings of skeletonize (wall clock and the process's CPU time) and envelope, over validation shapes.

The engine gets each shape's normals (the refinement runs, as for a mesh), or none with
``--bare`` (the normals are estimated and oriented first, as for a scan). ``--busy`` starts a
second process that calls ``skeletonize`` in a loop while this one measures, as a second batch
job or a batch beside Blender would: the speed a user sees on a machine that is never idle.

    python -m tools.bench                    # 30 shapes with normals, cores free
    python -m tools.bench --bare --busy      # bare clouds, a competing process
    python -m tools.bench --threads 2        # torch threads during a call (default: the engine's, 1)
    python -m tools.bench --backend torch    # torch's fused forward instead of the numpy network
    python -m tools.bench --characters --no-skeleton-rows   # envelopes of ~120-sphere skeletons:
                                             # the validation shapes' and the five characters'

The refinement's steps (``skeleton.medial.refine``: the partial-input check, the medial axis, the
gap spheres, the links, the curves and the topology) get rows of their own, after it.
Envelope rows give the wall clock and the process CPU time (which a busy machine distorts less)
and the skeletons' median sphere count (the refined skeletons have 100-125 spheres).
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import time
from pathlib import Path

import numpy as np

from tools import docs_page, shapenet

CHARACTERS = ("human", "cow", "cat", "bear", "bird")

STAGES = ("prepare", "network", "orient", "refine", "envelope radii")  # skeletonize's stages, in its timings
REFINE_STEPS = tuple(
    f"refine: {step}" for step in ("partial input", "medial axis", "gap spheres", "links", "curves", "topology")
)  # skeleton.medial.refine's steps, timed within its stage
ENGINE = "network+orient+refine+envelope radii"
FIXED_LEVEL_2 = {"resolution": 2, "edge_fraction": 0.0}  # every sphere an icosphere of level 2


def _competitor(data: Path, stop) -> None:
    """Call skeletonize on bare validation shapes until ``stop`` is set."""
    from point2skeleton_addon.core import skeletonize

    shapes = shapenet.load(data, "val").points
    i = 0
    while not stop.is_set():
        skeletonize(shapes[i % len(shapes)])
        i += 1


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", type=Path, default=shapenet.DEFAULT_DATA)
    p.add_argument("--shapes", type=int, default=30)
    p.add_argument("--threads", type=int, default=0, help="torch threads during a call (0: the engine's default)")
    p.add_argument("--backend", choices=("torch", "numpy"), help="network backend (default: numpy on the CPU)")
    p.add_argument("--bare", action="store_true", help="withhold the normals: bare clouds, oriented by the engine")
    p.add_argument("--busy", action="store_true", help="a second process calls skeletonize in a loop meanwhile")
    p.add_argument("--no-envelope", action="store_true", help="skip the envelope timings")
    p.add_argument(
        "--characters",
        action="store_true",
        help="also time the envelopes of the characters' skeletons (tests/support/characters.py)",
    )
    p.add_argument("--no-skeleton-rows", action="store_true", help="print only the envelope table")
    docs_page.add_options(p, "performance.md")
    args = p.parse_args(argv)
    if args.backend:
        os.environ["POINT2SKELETON_BACKEND"] = args.backend
    if args.threads:
        os.environ["POINT2SKELETON_THREADS"] = str(args.threads)

    from point2skeleton_addon.core import envelope, skeletonize
    from point2skeleton_addon.core.envelope.primitives import primitive_spheres
    from point2skeleton_addon.core.network.inference import load_network
    from point2skeleton_addon.core.threads import THREADS

    data = shapenet.load(args.data, "val")
    pick = np.random.default_rng(0).choice(len(data.points), args.shapes, replace=False)
    stop, competitor = None, None
    if args.busy:
        ctx = mp.get_context("spawn")
        stop = ctx.Event()
        competitor = ctx.Process(target=_competitor, args=(args.data, stop), daemon=True)
        competitor.start()
        time.sleep(5)  # let it load the model and start working
    try:
        normals = (lambda i: None) if args.bare else (lambda i: data.normals[i])
        skeletonize(data.points[pick[0]], normals(pick[0]))  # load the model, warm up
        rows, wall, spheres = [], [], []
        env: dict[str, list[tuple[float, float]]] = {"wt": [], "wt2": [], "prim": [], "characters": []}
        env_stages: list[dict[str, float]] = []  # the default watertight envelope's stages, per skeleton
        for i in pick:
            t: dict = {}
            start, cpu = time.perf_counter(), time.process_time()
            skel = skeletonize(data.points[i], normals(i), timings=t)
            wall.append(1000 * (time.perf_counter() - start))
            t["wall cpu"] = 1000 * (time.process_time() - cpu)
            for suffix in ("", " cpu"):
                t["total" + suffix] = sum(t.get(s + suffix, 0.0) for s in STAGES)
                t[ENGINE + suffix] = t["total" + suffix] - t["prepare" + suffix]
            rows.append(t)
            if args.no_envelope:
                continue
            spheres.append(skel.num_vertices)
            env_stages.append({"primitives": float(len(primitive_spheres(skel)))})
            for watertight, kw, key in ((True, {}, "wt"), (True, FIXED_LEVEL_2, "wt2"), (False, {}, "prim")):
                extra = {"timings": env_stages[-1]} if key == "wt" else {}
                env[key].append(_timed(envelope, skel, watertight=watertight, **kw, **extra))
        character_spheres = []
        if args.characters and not args.no_envelope:
            from tests.support import characters

            for name in CHARACTERS:
                skel = skeletonize(characters.make(name))
                character_spheres.append(skel.num_vertices)
                env["characters"].append(_timed(envelope, skel))
        big = np.random.default_rng(1).normal(size=(100_000, 3))
        t_big: dict = {}
        skeletonize(big, timings=t_big)
        scan = np.random.default_rng(2).normal(size=(5_000_000, 3)).astype(np.float32)  # a large scan's size
        t_scan: dict = {}
        start = time.perf_counter()
        skeletonize(scan, timings=t_scan)
        scan_ms = 1000 * (time.perf_counter() - start)
    finally:
        if competitor is not None and stop is not None:
            stop.set()
            competitor.join(timeout=30)

    with docs_page.capture() as out:
        kind = "bare" if args.bare else "with normals"
        print(
            f"backend: {load_network().backend}; torch threads per call: {args.threads or THREADS}; {len(rows)} "
            f"validation shapes of 2000 points, {kind}; "
            f"{'a second process calling skeletonize meanwhile' if args.busy else 'no competing process'}; "
            f"load average {os.getloadavg()[0]:.1f}; ms"
        )
        print(f"load average at the end: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
        if not args.no_skeleton_rows:
            print()
            print("| stage | median ms | p90 ms | max ms | CPU median ms | CPU max ms |")
            print("| --- | --- | --- | --- | --- | --- |")
            steps = [k for k in REFINE_STEPS if any(k in r for r in rows)]
            for key in (*STAGES[:4], *steps, *STAGES[4:], ENGINE, "total"):
                v, c = [r.get(key, 0.0) for r in rows], [r.get(key + " cpu", 0.0) for r in rows]
                print(
                    f"| {key} | {np.median(v):.1f} | {np.percentile(v, 90):.1f} | {np.max(v):.1f} "
                    f"| {np.median(c):.1f} | {np.max(c):.1f} |"
                )
            c = [r["wall cpu"] for r in rows]
            print(
                f"| skeletonize, wall clock | {np.median(wall):.1f} | {np.percentile(wall, 90):.1f} "
                f"| {np.max(wall):.1f} "
                f"| {np.median(c):.1f} | {np.max(c):.1f} |"
            )
            print(f"| prepare, 100k points | {t_big['prepare']:.1f} | | | {t_big['prepare cpu']:.1f} | |")
            print(
                f"| prepare, 5 million points (float32) | {t_scan['prepare']:.1f} | | | {t_scan['prepare cpu']:.1f} | |"
            )
            print(f"| skeletonize, 5 million points, wall clock | {scan_ms:.1f} | | | | |")
        if spheres:
            print()
            print(
                "| envelope | skeletons | spheres (median) | median ms | p90 ms | max ms | CPU median ms | CPU p90 ms |"
            )
            print("| --- | --- | --- | --- | --- | --- | --- | --- |")
            for name, key, count in (
                ("watertight (default levels)", "wt", spheres),
                ("watertight, every sphere level 2", "wt2", spheres),
                ("primitives", "prim", spheres),
                ("watertight, the characters", "characters", character_spheres),
            ):
                if env[key]:
                    w, c = np.array(env[key]).T
                    print(
                        f"| {name} | {len(w)} | {np.median(count):.0f} | {np.median(w):.1f} "
                        f"| {np.percentile(w, 90):.1f} "
                        f"| {np.max(w):.1f} | {np.median(c):.1f} | {np.percentile(c, 90):.1f} |"
                    )
            _print_envelope_stages(env_stages, np.array(env["wt"])[:, 0])
    docs_page.publish(
        args,
        "bench",
        docs_page.slug(
            "bare" if args.bare else "normals",
            args.busy and "busy",
            args.backend,
            args.threads and f"threads-{args.threads}",
            args.characters and "characters",
            args.no_skeleton_rows and "envelope-only",
            args.no_envelope and "no-envelope",
        ),
        out.getvalue(),
        f"{os.cpu_count()} CPUs",
    )


def _print_envelope_stages(stages: list[dict[str, float]], wall: np.ndarray) -> None:
    """Where the default watertight envelope's time goes: each stage's median, p90 and max over the
    skeletons, and the stages of the slowest one (with its primitive count)."""
    print()
    print("| watertight envelope stage | median ms | p90 ms | max ms | CPU median ms | slowest skeleton ms |")
    print("| --- | --- | --- | --- | --- | --- |")
    slow = stages[int(np.argmax(wall))]
    for key in ("cover", "hulls", "union", "weld"):
        v, c = [t[key] for t in stages], [t[key + " cpu"] for t in stages]
        print(
            f"| {key} | {np.median(v):.1f} | {np.percentile(v, 90):.1f} | {np.max(v):.1f} | {np.median(c):.1f} "
            f"| {slow[key]:.1f} |"
        )
    count = np.median([t["primitives"] for t in stages])
    print()
    print(f"(primitives per skeleton: median {count:.0f}, the slowest skeleton's {slow['primitives']:.0f})")


def _timed(call, *args, **kwargs) -> tuple[float, float]:
    """The wall clock and process CPU milliseconds of ``call(*args, **kwargs)``."""
    wall, cpu = time.perf_counter(), time.process_time()
    call(*args, **kwargs)
    return 1000 * (time.perf_counter() - wall), 1000 * (time.process_time() - cpu)


if __name__ == "__main__":
    main()
