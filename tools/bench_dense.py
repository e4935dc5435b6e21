"""Time skeletonize on dense bare scans at several Surface Points (``SkeletonizeOptions.surface_points``).

Each of the five characters (``tests/support/characters.py``) and the thin-part shapes of
``tools/evaluate_shapes.py`` is sampled bare at ``--points`` surface points (a scan's density)
and skeletonized at each ``--surface-points``; ``--busy`` runs a second process that calls
``skeletonize`` in a loop meanwhile, as ``tools/bench.py --busy`` does. Prints the median and
worst wall clock and the median of each stage.

    python -m tools.bench_dense --busy                      # 20000 points; 2000, 4000, 8000
    python -m tools.bench_dense --points 100000 --surface-points 2000 8000
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import time
import warnings

import numpy as np
import trimesh

from tools import bench, docs_page, evaluate_shapes, shapenet

STAGES = ("prepare", "network", "orient", "refine")


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--points", type=int, default=20000, help="bare samples of each shape (default 20000)")
    p.add_argument("--surface-points", type=int, nargs="+", default=[2000, 4000, 8000])
    p.add_argument("--repeats", type=int, default=2, help="calls per shape and setting (default 2)")
    p.add_argument("--busy", action="store_true", help="a second process calls skeletonize in a loop meanwhile")
    docs_page.add_options(p, "performance.md")
    args = p.parse_args(argv)

    from point2skeleton_addon.core import SkeletonizeOptions, skeletonize

    shapes = evaluate_shapes.thin_part_shapes() | evaluate_shapes.character_shapes(evaluate_shapes.CHARACTER_FACES)
    clouds = {}
    for name, make in shapes.items():
        mesh = make()[0].copy()
        mesh.apply_transform(evaluate_shapes.normalize(mesh))
        clouds[name] = np.asarray(trimesh.sample.sample_surface(mesh, args.points, seed=0)[0])
    stop, competitor = None, None
    if args.busy:
        ctx = mp.get_context("spawn")
        stop = ctx.Event()
        competitor = ctx.Process(target=bench._competitor, args=(shapenet.DEFAULT_DATA, stop), daemon=True)
        competitor.start()
        time.sleep(5)  # let it load the model and start working
    rows = []
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the orientation warnings of the thin parts
            skeletonize(clouds[next(iter(clouds))])  # load the model, warm up
            for k in args.surface_points:
                options = SkeletonizeOptions(surface_points=k)
                wall, stages = [], []
                for points in clouds.values():
                    for _ in range(args.repeats):
                        t: dict[str, float] = {}
                        start = time.perf_counter()
                        skeletonize(points, options=options, timings=t)
                        wall.append(1000 * (time.perf_counter() - start))
                        stages.append(t)
                rows.append((k, wall, stages))
    finally:
        if competitor is not None:
            stop.set()
            competitor.join(timeout=30)

    with docs_page.capture() as out:
        print(
            f"{len(clouds)} shapes ({', '.join(clouds)}), {args.points} bare points each, {args.repeats} calls each; "
            f"{'a second process calling skeletonize meanwhile' if args.busy else 'no competing process'}; ms"
        )
        print()
        print("| surface points | median | worst | " + " | ".join(f"{s} (median)" for s in STAGES) + " |")
        print("| --- | --- | --- | " + " | ".join("---" for _ in STAGES) + " |")
        for k, wall, stages in rows:
            medians = " | ".join(f"{np.median([t.get(s, 0.0) for t in stages]):.0f}" for s in STAGES)
            print(f"| {k} | {np.median(wall):.0f} | {np.max(wall):.0f} | {medians} |")
    name = docs_page.slug(f"points-{args.points}", args.busy and "busy")
    docs_page.publish(
        args, "bench_dense", name, out.getvalue(), f"{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f}"
    )


if __name__ == "__main__":
    main()
