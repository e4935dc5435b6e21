"""Draw the parts that ``segment`` finds, as an artist looks at them: each shape's surface
samples coloured by part, seen from the front and from the side (Pillow, no Blender). The shapes are Y-up.

    .venv/bin/python -m tools.render_parts --output docs/parts.png

The shapes: the real characters of the shared data folder (the wolf and the captured dancer as
meshes, the horned beast as a bare cloud of its vertices) and two ShapeNet validation clouds (a
chair and an airplane), bare. Each panel's caption names the shape and its part kinds.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import trimesh
from PIL import Image, ImageDraw, ImageFont

from point2skeleton_addon.core.parts import part_colors, segment
from tools import shapenet

CHARACTERS = shapenet.DEFAULT_DATA.parent / "characters"
PANEL = 360  # pixels of one view


def _shapes() -> list[tuple[str, object]]:
    """(name, input) pairs: meshes of the real characters and bare ShapeNet clouds."""
    shapes: list[tuple[str, object]] = []
    for name, path in (("wolf (mesh)", "wolf/wolf-1.obj"), ("dancer (mesh)", "crane/mesh_0000.obj")):
        file = CHARACTERS / path
        if file.is_file():
            shapes.append((name, trimesh.load(file, force="mesh", process=False)))
    beast = CHARACTERS / "beast.obj"
    if beast.is_file():
        shapes.append(("beast (bare cloud)", np.asarray(trimesh.load(beast, force="mesh").vertices)[::8]))  # pyright: ignore[reportAttributeAccessIssue]
    data = shapenet.load(shapenet.DEFAULT_DATA, "val")
    for category in ("chair", "airplane"):
        k = int(np.flatnonzero(data.categories == category)[0])
        shapes.append((f"{category} (bare cloud)", data.points[k]))
    return shapes


MESH_SAMPLES = 60000  # a mesh is drawn by this many area-uniform surface samples, each its face's part


def _points_and_labels(data, parts) -> tuple[np.ndarray, np.ndarray]:
    """The shape's samples and their parts: a mesh's dense surface samples by face, a cloud's points."""
    if isinstance(data, trimesh.Trimesh):
        points, face = trimesh.sample.sample_surface(data, MESH_SAMPLES, seed=0)[:2]
        return np.asarray(points), parts.face_labels[face]
    return np.asarray(data, np.float64), parts.point_labels


def _radius(points: np.ndarray, scale: float) -> int:
    """The disc radius in pixels that closes the gaps between neighbouring samples (their median
    spacing at ``scale`` pixels per unit), so that a surface hides what lies behind it."""
    from scipy.spatial import cKDTree  # pyright: ignore[reportAttributeAccessIssue]

    spacing = float(np.median(cKDTree(points).query(points, 2)[0][:, 1])) * scale
    return int(np.clip(np.ceil(spacing), 2, 8))


def _view(points: np.ndarray, colors: np.ndarray, axes: tuple[int, int, int]) -> Image.Image:
    """An orthographic view along ``axes[2]``, the shape filling the panel: each sample a disc of
    its part's colour, brighter when nearer; each pixel shows the nearest disc over it (a depth
    buffer), so the labels behind a surface do not show through it."""
    u, v, depth = points[:, axes[0]], points[:, axes[1]], points[:, axes[2]]
    scale = (PANEL - 30) / max(float(max(np.ptp(u), np.ptp(v))), 1e-9)
    x = np.round((u - u.min()) * scale + (PANEL - np.ptp(u) * scale) / 2).astype(int)
    y = np.round(PANEL - ((v - v.min()) * scale + (PANEL - np.ptp(v) * scale) / 2)).astype(int)
    shade = 0.55 + 0.45 * (depth - depth.min()) / max(float(np.ptp(depth)), 1e-9)
    rgb = np.clip(colors * shade[:, None] * 255, 0, 255).astype(np.uint8)
    r = _radius(points, scale)
    offsets = np.array([(dy, dx) for dy in range(-r, r + 1) for dx in range(-r, r + 1) if dx * dx + dy * dy <= r * r])
    py = np.clip(y[None] + offsets[:, :1], 0, PANEL - 1).ravel()
    px = np.clip(x[None] + offsets[:, 1:], 0, PANEL - 1).ravel()
    z = np.tile(depth, len(offsets))
    order = np.argsort(z, kind="stable")  # the nearest last: it is written over the others
    img = np.full((PANEL, PANEL, 3), 255, np.uint8)
    img[py[order], px[order]] = np.tile(rgb, (len(offsets), 1))[order]
    return Image.fromarray(img)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--output", type=Path, default=Path("docs/parts.png"))
    args = p.parse_args()
    shapes = _shapes()
    font = ImageFont.load_default()
    sheet = Image.new("RGB", (2 * PANEL, len(shapes) * (PANEL + 24)), "white")
    for row, (name, data) in enumerate(shapes):
        parts = segment(data)
        points, labels = _points_and_labels(data, parts)
        colors = part_colors(parts.count)[labels][:, :3].astype(np.float64)
        colors = colors / 255.0 if colors.max() > 1 else colors
        front = _view(points, colors, (0, 1, 2))  # every one of these shapes is Y-up, facing +Z
        profile = _view(points, colors, (2, 1, 0))
        y = row * (PANEL + 24)
        sheet.paste(front, (0, y + 24))
        sheet.paste(profile, (PANEL, y + 24))
        kinds = ", ".join(f"{parts.kinds.count(k)} {k}" for k in ("curve", "sheet", "blob") if k in parts.kinds)
        ImageDraw.Draw(sheet).text((8, y + 6), f"{name}: {parts.count} parts ({kinds})", fill="black", font=font)
        print(f"{name}: {parts.count} parts ({kinds})")
    args.output.parent.mkdir(parents=True, exist_ok=True)
    sheet.save(args.output)
    print(f"wrote {args.output}")


if __name__ == "__main__":
    main()
