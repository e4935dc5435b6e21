"""Draw the engine's architecture: "the house" (the modules of ``core/`` and their imports) and
"the walk" (the modules a ``skeletonize`` call passes through), and print their counts.

The house reads every ``.py`` file under ``<root>/point2skeleton_addon/core`` with ``ast`` and
keeps the imports between them (relative or absolute, at any depth of the file). A module's
**floor** is the length of the longest chain of imports below it: floor 0 imports no other
module of ``core``, and a module stands one floor above the highest module it imports (modules
that import each other share a floor). The walk traces one warm ``skeletonize`` call on the
bundled sample (``tools/samples/chair.ply``: 2000 points with normals) with ``sys.setprofile``,
in a fresh interpreter that imports the package from ``<root>``: each Python call and return
that changes the ``core`` module being executed is a **move**; a move **up** goes to a module
on a higher floor (back to a caller, or up to a module that a lower one imports). The walk's
picture shows the moves in the order they are first made; the counts are of every move and of
the distinct ones.

    .venv/bin/python -m tools.house              # this tree -> docs/house_after.png, docs/walk_after.png
    git worktree add ../house-before <commit>    # an older tree, for comparison
    .venv/bin/python -m tools.house --root ../house-before --label before

Prints one line per picture: modules, packages, imports and floors; the moves, distinct moves
and the distinct moves that go up a floor.
"""

from __future__ import annotations

import argparse
import ast
import json
import subprocess
import sys
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

from PIL import Image, ImageDraw, ImageFont

from tools import docs_page

REPO = Path(__file__).resolve().parent.parent
CORE = Path("point2skeleton_addon") / "core"
PACKAGE = "point2skeleton_addon.core"
SAMPLE = REPO / "tools" / "samples" / "chair.ply"

PALETTE = [
    (230, 159, 0),
    (86, 180, 233),
    (0, 158, 115),
    (204, 121, 167),
    (213, 94, 0),
    (0, 114, 178),
    (170, 170, 60),
    (120, 120, 120),
]
TOP = "(core)"  # the package name of the modules directly in core/


@dataclass
class House:
    """The modules of ``core`` (dotted names relative to it; a package's ``__init__`` by the
    package's name, core's own as ``__init__``), what each imports, and its floor."""

    imports: dict[str, set[str]]
    floors: dict[str, int]

    def package(self, module: str) -> str:
        """The package a module belongs to: its first name part when that is a package, else ``TOP``."""
        head = module.split(".")[0]
        return head if any(m.startswith(head + ".") for m in self.imports) else TOP


def module_names(root: Path) -> dict[str, Path]:
    """Every module of ``<root>/point2skeleton_addon/core`` by its dotted name relative to core."""
    base = root / CORE
    out = {}
    for path in sorted(base.rglob("*.py")):
        parts = list(path.relative_to(base).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1] or ["__init__"]
        out[".".join(parts)] = path
    return out


def _resolve(module: str, is_package: bool, node: ast.ImportFrom | ast.Import, known: set[str]) -> set[str]:
    """The modules of ``core`` that one import statement of ``module`` names."""
    targets = []
    if isinstance(node, ast.Import):
        targets = [a.name for a in node.names]
    elif node.level == 0:
        targets = [f"{node.module}.{a.name}" for a in node.names] + [node.module or ""]
    else:
        here = [] if module == "__init__" else module.split(".")
        package = here if is_package else here[:-1]
        up = node.level - 1
        if up > len(package):
            return set()  # above core: the extension's other layers
        base = package[: len(package) - up] + (node.module.split(".") if node.module else [])
        targets = [".".join(base + [a.name]) for a in node.names] + [".".join(base)]
        targets = [f"{PACKAGE}.{t}" if t else PACKAGE for t in targets]
    found = set()
    for t in targets:
        if t == PACKAGE:
            name = "__init__"
        elif t.startswith(PACKAGE + "."):
            name = t[len(PACKAGE) + 1 :]
        else:
            continue
        if name in known:
            found.add(name)
            if isinstance(node, ast.ImportFrom) and name != t:
                break  # ``from .pkg import module`` names the module, not also its package
    return found


def read_house(root: Path) -> House:
    """Parse the imports of every module of ``core`` in ``root`` and give each its floor."""
    names = module_names(root)
    known = set(names)
    imports: dict[str, set[str]] = {}
    for name, path in names.items():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        is_package = path.name == "__init__.py"
        found: set[str] = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.Import | ast.ImportFrom):
                found |= _resolve(name, is_package, node, known)
        imports[name] = found - {name}
    return House(imports, _floors(imports))


def _floors(imports: dict[str, set[str]]) -> dict[str, int]:
    """Each module's floor: the longest chain of imports below it, modules of one import cycle on one floor."""
    index, low, stack, on, order = {}, {}, [], set(), []
    comp: dict[str, int] = {}

    def visit(v: str) -> None:  # Tarjan's strongly connected components
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in imports[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            members = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp[w] = len(order)
                members.append(w)
                if w == v:
                    break
            order.append(members)

    sys.setrecursionlimit(10_000)
    for v in sorted(imports):
        if v not in index:
            visit(v)
    level: dict[int, int] = {}
    for c, members in enumerate(order):  # Tarjan's order: a component after every one it reaches
        below = [level[comp[w]] for m in members for w in imports[m] if comp[w] != c]
        level[c] = 1 + max(below) if below else 0
    return {m: level[comp[m]] for m in imports}


TRACE = r"""
import json, sys
root, sample = sys.argv[1], sys.argv[2]  # run with cwd=root: -c imports from there first
import numpy as np
import point2skeleton_addon.core as core
assert core.__file__.startswith(root), core.__file__
with open(sample, "rb") as f:
    header = b""
    while not header.endswith(b"end_header\n"):
        header += f.readline()
    count = int(header.split(b"element vertex ")[1].split()[0])
    data = np.frombuffer(f.read(), "<f4", count * 6).reshape(count, 6).astype(np.float64)
points, normals = data[:, :3], data[:, 3:]
core.skeletonize(points, normals)  # load the model: the walk is of a warm call
prefix = core.__name__ + "."
walk = []
def where(frame):
    name = frame.f_globals.get("__name__", "")
    if name == core.__name__:
        return "__init__"
    return name[len(prefix):] if name.startswith(prefix) else None
calls = []
def profile(frame, event, arg):
    if event == "call":
        here = where(frame)
        caller = where(frame.f_back) if frame.f_back is not None else None
        if caller == "engine" and here not in (None, "engine") and not frame.f_code.co_name.startswith("<"):
            calls.append(here + "." + frame.f_code.co_name)
    elif event == "return":
        here = where(frame.f_back) if frame.f_back is not None else None
    else:
        return
    if here is not None and (not walk or walk[-1] != here):
        walk.append(here)
sys.setprofile(profile)
core.skeletonize(points, normals)
sys.setprofile(None)
print("WALK " + json.dumps(walk))
print("CALLS " + json.dumps(calls))
"""


def trace_walk(root: Path, python: str = sys.executable) -> tuple[list[str], list[str]]:
    """The sequence of ``core`` modules (dotted names relative to core) one warm ``skeletonize``
    call on the bundled sample passes through, and the engine's own calls into other modules
    (``module.function``, in order), traced in a fresh interpreter importing ``root``'s package."""
    run = subprocess.run(
        [python, "-c", TRACE, str(root.resolve()), str(SAMPLE)],
        capture_output=True,
        text=True,
        check=True,
        cwd=root,
    )
    lines = {x.split(" ", 1)[0]: json.loads(x.split(" ", 1)[1]) for x in run.stdout.splitlines() if " " in x}
    return lines["WALK"], lines["CALLS"]


TOOLBOX = {"geometry", "timing", "threads", "errors", "options", "__init__"}  # shared by every room
OLD_ROOMS = {  # the flat core's modules, by the room that holds them now
    **dict.fromkeys(["io", "prepare", "denoise", "orient", "orient_head", "occlusion"], "surface"),
    **dict.fromkeys(["face_orientation", "inner_surfaces"], "surface"),
    **dict.fromkeys(["inference", "numpy_net", "torch_file", "net"], "network"),
    **dict.fromkeys(["medial", "power_links", "meshing", "curves", "skeletal_mesh"], "skeleton"),
    **dict.fromkeys(["neighbours", "numpy_ops"], "geometry"),
    **dict.fromkeys(["envelope", "weld"], "envelope"),
}


def room(module: str) -> str:
    """The room (package) of a module of ``core``, for an old flat module the one that holds it now."""
    top = module.split(".")[0]
    return OLD_ROOMS.get(top, top)


SETUP = {"model_card", "load_network"}  # the engine loads the model: it hands it no data


def trip(calls: list[str]) -> list[str]:
    """The rooms the engine hands the data to, in order: runs of one room, the toolbox and the
    model's loading (``SETUP``) left out."""
    rooms = [room(c.rsplit(".", 1)[0]) for c in calls if c.rsplit(".", 1)[1] not in SETUP]
    kept = [r for r in rooms if r not in TOOLBOX]
    return [r for i, r in enumerate(kept) if i == 0 or kept[i - 1] != r]


def _font(size: int) -> ImageFont.FreeTypeFont | ImageFont.ImageFont:
    return ImageFont.load_default(size=size)


def _colours(house: House) -> dict[str, tuple[int, int, int]]:
    packages = sorted({house.package(m) for m in house.imports} - {TOP})
    colours = {p: PALETTE[i % (len(PALETTE) - 1)] for i, p in enumerate(packages)}
    colours[TOP] = PALETTE[-1]
    return colours


def draw_house(house: House, title: str, out: Path) -> None:
    """The modules as boxes on their floors (ground floor at the bottom), coloured by package, and
    their imports as lines down to the imported module (red: an import between modules of one floor)."""
    floors: dict[int, list[str]] = defaultdict(list)
    for m in sorted(house.imports, key=lambda m: (house.package(m), m)):
        floors[house.floors[m]].append(m)
    box_w, box_h, gap_x, gap_y, margin = 150, 30, 14, 70, 40
    widest = max(len(v) for v in floors.values())
    width = max(2 * margin + widest * (box_w + gap_x), 900)
    height = 2 * margin + 60 + len(floors) * (box_h + gap_y) + 40
    img = Image.new("RGB", (width, height), "white")
    d = ImageDraw.Draw(img)
    small, big = _font(13), _font(20)
    colours = _colours(house)
    pos = {}
    top = max(floors)
    for f, mods in floors.items():
        y = margin + 60 + (top - f) * (box_h + gap_y)
        x0 = (width - len(mods) * (box_w + gap_x) + gap_x) / 2
        for i, m in enumerate(mods):
            pos[m] = (x0 + i * (box_w + gap_x), y)
        d.text((8, y + 8), f"floor {f}", fill=(90, 90, 90), font=small)
    for m, targets in house.imports.items():
        for t in targets:
            (x1, y1), (x2, y2) = pos[m], pos[t]
            flat = house.floors[m] == house.floors[t]
            d.line(
                [(x1 + box_w / 2, y1 + (box_h if not flat else box_h / 2)), (x2 + box_w / 2, y2)],
                fill=(200, 40, 40) if flat else (175, 175, 175),
                width=1,
            )
    for m, (x, y) in pos.items():
        c = colours[house.package(m)]
        d.rectangle([x, y, x + box_w, y + box_h], fill=tuple(int(v * 0.35 + 255 * 0.65) for v in c), outline=c, width=2)
        d.text((x + box_w / 2, y + box_h / 2), m, fill="black", font=small, anchor="mm")
    d.text((margin, 16), title, fill="black", font=big)
    x = margin
    for p, c in colours.items():
        d.rectangle([x, 46, x + 14, 60], fill=c)
        d.text((x + 20, 46), p, fill="black", font=small)
        x += 30 + int(d.textlength(p, font=small))
    img.save(out)


def distinct_moves(walk: list[str]) -> list[tuple[str, str]]:
    """The walk's moves (from, to), each kept once, in the order first made."""
    seen, out = set(), []
    for a, b in zip(walk, walk[1:], strict=False):
        if (a, b) not in seen:
            seen.add((a, b))
            out.append((a, b))
    return out


def draw_walk(house: House, walk: list[str], title: str, out: Path) -> None:
    """The distinct moves of the walk left to right, each module at its floor's height: a black
    line down, a red one up a floor, grey along a floor."""
    path = stops(walk)
    floors = {m: house.floors.get(m, 0) for m in path}
    top = max(floors.values(), default=0)
    step, row, margin = 40, 64, 60
    width = max(2 * margin + 120 + step * len(path), 900)
    height = 2 * margin + 60 + (top + 1) * row + 220
    img = Image.new("RGB", (width, height), "white")
    d = ImageDraw.Draw(img)
    small, big = _font(15), _font(24)
    colours = _colours(house)

    def at(i: int, m: str) -> tuple[float, float]:
        return margin + 90 + i * step, margin + 70 + (top - floors[m]) * row

    for f in range(top + 1):
        y = margin + 70 + (top - f) * row
        d.line([(margin + 80, y), (width - margin, y)], fill=(235, 235, 235))
        d.text((margin, y - 7), f"floor {f}", fill=(90, 90, 90), font=small)
    for i in range(1, len(path)):
        a, b = path[i - 1], path[i]
        up, flat = floors[b] > floors[a], floors[b] == floors[a]
        d.line([at(i - 1, a), at(i, b)], fill=(200, 40, 40) if up else (170, 170, 170) if flat else "black", width=2)
    for i, m in enumerate(path):
        x, y = at(i, m)
        d.ellipse([x - 6, y - 6, x + 6, y + 6], fill=colours[house.package(m)] if m in house.imports else "black")
        label = Image.new("RGBA", (230, 20), (255, 255, 255, 0))
        ImageDraw.Draw(label).text((0, 0), m, fill="black", font=small)
        label = label.rotate(-60, expand=True)
        img.paste(label, (int(x - 4), int(margin + 70 + top * row + 14)), label)
    d.text((margin, 16), title, fill="black", font=big)
    img.save(out)


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--root", type=Path, default=REPO, help="the tree to read and trace (default: this one)")
    p.add_argument("--label", default="after", help="names the pictures: docs/house_<label>.png, docs/walk_<label>.png")
    p.add_argument("--out", type=Path, default=REPO / "docs", help="folder for the pictures")
    p.add_argument("--python", default=sys.executable, help="the interpreter that traces the walk")
    docs_page.add_options(p, "development.md")
    args = p.parse_args(argv)

    house = read_house(args.root)
    walk, calls = trace_walk(args.root, args.python)
    c = counts(house, walk)
    args.out.mkdir(parents=True, exist_ok=True)
    house_png, walk_png = args.out / f"house_{args.label}.png", args.out / f"walk_{args.label}.png"
    draw_house(
        house,
        f"the house, {args.label}: {c['modules']} modules, {c['packages']} "
        f"package{'s' if c['packages'] != 1 else ''}, "
        f"{c['imports']} imports, {c['floors']} floors",
        house_png,
    )
    draw_walk(
        house,
        walk,
        f"the walk, {args.label}: skeletonize(chair) enters {c['entered']} modules; "
        f"{c['distinct']} distinct moves, {c['distinct_up']} of them up a floor",
        walk_png,
    )
    with docs_page.capture() as out:
        print(
            f"- the house, {args.label}: {c['modules']} modules in {c['packages']} "
            f"package{'s' if c['packages'] != 1 else ''} (and core's own), "
            f"{c['imports']} imports between them, {c['floors']} floors"
        )
        print(
            f"- the walk, {args.label}: {c['entered']} modules entered; {c['moves']} moves, {c['up']} of them up "
            f"a floor; {c['distinct']} distinct moves, {c['distinct_up']} of them up a floor"
        )
        print(f"\n![the house, {args.label}]({house_png.name})\n\n![the walk, {args.label}]({walk_png.name})\n")
        print("The walk's distinct moves, in order: " + " → ".join(stops(walk)))
        rooms = trip(calls)
        back = sum(r in rooms[:i] for i, r in enumerate(rooms))
        called = len({c.rsplit(".", 1)[0] for c in calls})
        print(
            f"\nThe data's trip, {args.label}: the engine makes {len(calls)} calls into {called} "
            f"modules; besides loading the model, it hands the data to the rooms {' → '.join(rooms)} "
            f"({back} returns to a room it had left). "
            "Its calls, in order: " + ", ".join(f"`{c}`" for c in calls)
        )
    shown = None  # another tree's path is this machine's, not the reader's
    if args.root.resolve() != REPO:
        shown = f".venv/bin/python -m tools.house --root <the tree> --label {args.label}"
    docs_page.publish(args, "house", args.label, out.getvalue(), command=shown)


def counts(house: House, walk: list[str]) -> dict[str, int]:
    """The house's modules, packages, imports and floors; the walk's modules entered, moves and
    moves up a floor, in all and distinct."""

    def up(moves: list[tuple[str, str]]) -> int:
        return sum(house.floors.get(b, 0) > house.floors.get(a, 0) for a, b in moves)

    moves = list(zip(walk, walk[1:], strict=False))
    distinct = distinct_moves(walk)
    return {
        "modules": len(house.imports),
        "packages": len({house.package(m) for m in house.imports} - {TOP}),
        "imports": sum(len(v) for v in house.imports.values()),
        "floors": max(house.floors.values()) + 1,
        "entered": len(set(walk)),
        "moves": len(moves),
        "up": up(moves),
        "distinct": len(distinct),
        "distinct_up": up(distinct),
    }


def stops(walk: list[str]) -> list[str]:
    """The modules of the walk's distinct moves, in order (the first move's start, then each end)."""
    distinct = distinct_moves(walk)
    return [distinct[0][0], *(b for _, b in distinct)] if distinct else walk[:1]


if __name__ == "__main__":
    main()
