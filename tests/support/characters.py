"""Procedural test characters: smooth unions of capsules and ellipsoids, meshed by marching cubes.

Frame: metres, +Z up with the feet (or the lowest point) at z = 0, the character facing -Y
(Blender's front view), its left side at +X (where Blender's ``.L`` bones go).

Each character is a list of primitives (tapered capsules and ellipsoids), each belonging to a
*limb* (``"spine"``, ``"head"``, ``"arm.L"``, ``"tail"`` ...), and the limbs form a tree rooted
at ``"spine"``. The signed distance of the whole is the polynomial smooth-min of the primitives'
signed distances (negative inside). For each character the module gives:

- ``make(name, faces)``: the watertight, outward-wound mesh (about ``faces`` triangles);
- ``build(name, faces)``: the same mesh with its ground truth: named extremity points (hands,
  feet, head, tail tip, ears ...), a per-vertex limb label and the limb tree;
- ``sdf(name)``: the signed distance function ``(N, 3) -> (N,)`` (metres, negative inside).

Marching cubes is scikit-image's (a development dependency, see tools/requirements-dev.txt).
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import trimesh

DEFAULT_FACES = 40_000


@dataclass(frozen=True)
class Capsule:
    """A tapered capsule from ``a`` (radius ``ra``) to ``b`` (radius ``rb``), metres."""

    a: tuple[float, float, float]
    b: tuple[float, float, float]
    ra: float
    rb: float
    limb: str

    def distance(self, p: np.ndarray) -> np.ndarray:
        a, b = np.asarray(self.a), np.asarray(self.b)
        ab = b - a
        t = np.clip(((p - a) @ ab) / (ab @ ab), 0.0, 1.0)
        closest = a + t[..., None] * ab
        return np.linalg.norm(p - closest, axis=-1) - (self.ra + (self.rb - self.ra) * t)

    def bounds(self) -> np.ndarray:
        r = max(self.ra, self.rb)
        pts = np.array([self.a, self.b])
        return np.array([pts.min(0) - r, pts.max(0) + r])


@dataclass(frozen=True)
class Ellipsoid:
    """An ellipsoid at ``center`` with semi-axes ``radii`` along the rows of ``axes`` (world
    directions of its local x, y, z; default the world axes)."""

    center: tuple[float, float, float]
    radii: tuple[float, float, float]
    limb: str
    axes: tuple[tuple[float, float, float], ...] | None = None  # rows: local x, y, z in world

    def _frame(self) -> np.ndarray:
        return np.eye(3) if self.axes is None else np.asarray(self.axes, dtype=float)

    def distance(self, p: np.ndarray) -> np.ndarray:
        q = (p - np.asarray(self.center)) @ self._frame().T
        r = np.asarray(self.radii)
        k0 = np.linalg.norm(q / r, axis=-1)
        k1 = np.linalg.norm(q / (r * r), axis=-1)
        return k0 * (k0 - 1.0) / np.maximum(k1, 1e-12)

    def bounds(self) -> np.ndarray:
        half = np.abs(self._frame().T * np.asarray(self.radii)).sum(axis=1)
        c = np.asarray(self.center)
        return np.array([c - half, c + half])


Primitive = Capsule | Ellipsoid


@dataclass(frozen=True)
class Spec:
    """A character's recipe: its primitives, the smooth-min radius ``blend`` (metres), the limb
    tree (``parents``; the root ``"spine"`` has none) and the named extremity points."""

    primitives: tuple[Primitive, ...]
    blend: float
    parents: dict[str, str | None]
    ends: dict[str, tuple[float, float, float]]


@dataclass(frozen=True)
class Character:
    """A built character: ``mesh`` (watertight, outward), ``ends`` (name -> (3,) point on or
    near the surface, metres), ``labels`` ``(V,) int`` indices into ``limbs``, and ``parents``
    (limb -> parent limb, ``None`` for ``"spine"``)."""

    name: str
    mesh: trimesh.Trimesh
    ends: dict[str, np.ndarray]
    labels: np.ndarray
    limbs: tuple[str, ...]
    parents: dict[str, str | None]

    def limb_of(self, name: str) -> np.ndarray:
        """``(V,) bool``: the vertices of limb ``name``."""
        return self.labels == self.limbs.index(name)

    def subtree(self, name: str) -> set[str]:
        """``name`` and every limb hanging from it (a tail's tuft, a head's ears)."""
        out = {name}
        changed = True
        while changed:
            grown = out | {c for c, p in self.parents.items() if p in out}
            changed, out = grown != out, grown
        return out


# --------------------------------------------------------------------------------------------
# helpers for writing the recipes


def _mirror(prims: list[Primitive]) -> list[Primitive]:
    """The primitives of a ``.L`` limb and their mirror images (x -> -x) as ``.R``."""
    out = list(prims)
    for p in prims:
        limb = p.limb.replace(".L", ".R")
        if isinstance(p, Capsule):
            out.append(Capsule((-p.a[0], p.a[1], p.a[2]), (-p.b[0], p.b[1], p.b[2]), p.ra, p.rb, limb))
        else:
            axes = None
            if p.axes is not None:
                m = np.diag([-1.0, 1.0, 1.0])
                axes = tuple(map(tuple, (np.asarray(p.axes) @ m)))
            out.append(Ellipsoid((-p.center[0], p.center[1], p.center[2]), p.radii, limb, axes))
    return out


def _mirror_ends(ends: dict[str, tuple[float, float, float]]) -> dict[str, tuple[float, float, float]]:
    out = dict(ends)
    for k, v in ends.items():
        if k.endswith(".L"):
            out[k[:-2] + ".R"] = (-v[0], v[1], v[2])
    return out


def _tip(c: Capsule) -> tuple[float, float, float]:
    """The surface point at the ``b`` end of a capsule, along its axis."""
    a, b = np.asarray(c.a), np.asarray(c.b)
    d = (b - a) / np.linalg.norm(b - a)
    return tuple(float(x) for x in b + c.rb * d)


def _chain(points: list[tuple[float, float, float]], radii: list[float], limb: str) -> list[Capsule]:
    """Tapered capsules through ``points`` with ``radii`` at each point."""
    return [Capsule(points[i], points[i + 1], radii[i], radii[i + 1], limb) for i in range(len(points) - 1)]


def _frame_along(d: tuple[float, float, float], up: tuple[float, float, float] = (0.0, 0.0, 1.0)):
    """Rows (x along ``d``, y, z) of an orthonormal frame whose x is ``d`` and z is near ``up``."""
    x = np.asarray(d, float)
    x /= np.linalg.norm(x)
    y = np.cross(np.asarray(up, float), x)
    y /= np.linalg.norm(y)
    z = np.cross(x, y)
    return tuple(map(tuple, np.array([x, y, z])))


def _hand(wrist: np.ndarray, direction: np.ndarray, limb: str) -> tuple[list[Primitive], tuple]:
    """A palm and five two-segment fingers (palm down, thumb forward) leaving ``wrist`` along
    ``direction``; returns the primitives and the middle finger's tip."""
    d = direction / np.linalg.norm(direction)
    fwd = np.array([0.0, -1.0, 0.0])
    side = fwd - d * (fwd @ d)
    side /= np.linalg.norm(side)  # across the palm, toward the thumb
    palm_c = wrist + 0.055 * d
    prims: list[Primitive] = [Ellipsoid(tuple(palm_c), (0.06, 0.05, 0.022), limb, _frame_along(d, np.cross(d, side)))]
    tip_mid = None
    for k, (off, ang, length) in enumerate(
        [(-0.033, -0.25, 0.07), (-0.011, -0.08, 0.085), (0.011, 0.08, 0.08), (0.033, 0.25, 0.065)]
    ):
        base = palm_c + 0.045 * d + off * side
        fd = np.cos(ang) * d + np.sin(ang) * side
        mid = base + 0.5 * length * fd
        end = base + length * fd
        prims += _chain([tuple(base), tuple(mid), tuple(end)], [0.014, 0.013, 0.011], limb)
        if k == 1:
            tip_mid = _tip(Capsule(tuple(mid), tuple(end), 0.013, 0.011, limb))
    tb = palm_c + 0.01 * d - 0.045 * side
    td = 0.6 * d - 0.8 * side
    prims += _chain([tuple(tb), tuple(tb + 0.035 * td), tuple(tb + 0.07 * td)], [0.017, 0.015, 0.012], limb)
    return prims, tip_mid


# --------------------------------------------------------------------------------------------
# the characters


def _human() -> Spec:
    P: list[Primitive] = [
        Ellipsoid((0, 0, 0.95), (0.16, 0.11, 0.12), "spine"),
        Capsule((0, 0, 1.0), (0, 0.005, 1.22), 0.13, 0.14, "spine"),
        Ellipsoid((0, 0.005, 1.3), (0.18, 0.115, 0.15), "spine"),
        Capsule((0, 0, 1.42), (0, -0.005, 1.55), 0.055, 0.05, "head"),
        Ellipsoid((0, -0.01, 1.65), (0.085, 0.1, 0.115), "head"),
        Ellipsoid((0, -0.1, 1.63), (0.015, 0.02, 0.025), "head"),  # nose
    ]
    shoulder, elbow, wrist = np.array([0.17, 0.0, 1.4]), np.array([0.43, 0.01, 1.27]), np.array([0.67, 0.0, 1.15])
    arm = _chain([tuple(shoulder), tuple(elbow), tuple(wrist)], [0.055, 0.043, 0.033], "arm.L")
    hand, tip = _hand(wrist, wrist - elbow, "arm.L")
    leg = _chain([(0.09, 0.0, 0.9), (0.1, -0.01, 0.5), (0.1, 0.02, 0.1)], [0.08, 0.058, 0.042], "leg.L")
    foot = Capsule((0.1, 0.015, 0.045), (0.11, -0.16, 0.04), 0.045, 0.04, "leg.L")
    P += _mirror(arm + hand + leg + [foot])
    ends = _mirror_ends({"head": (0.0, -0.01, 1.765), "hand.L": tip, "foot.L": _tip(foot)})
    parents = {"spine": None, "head": "spine", "arm.L": "spine", "arm.R": "spine", "leg.L": "spine", "leg.R": "spine"}
    return Spec(tuple(P), 0.04, parents, ends)


# The limb tree of an eared, tailed quadruped (the cow and the cat).
QUADRUPED_PARENTS: dict[str, str | None] = {
    "spine": None,
    "head": "spine",
    "ear.L": "head",
    "ear.R": "head",
    "tail": "spine",
    **{k: "spine" for k in ("leg.fore.L", "leg.fore.R", "leg.hind.L", "leg.hind.R")},
}


def _quadruped_legs(x: float, y_front: float, y_hind: float, z_body: float, r: float) -> tuple[list[Primitive], dict]:
    """Four legs (``.L`` built and mirrored) hanging from ``z_body`` to hooves at z = 0."""
    prims: list[Primitive] = []
    ends = {}
    for name, y, bend in (("leg.fore.L", y_front, -0.035 * z_body), ("leg.hind.L", y_hind, 0.06 * z_body)):
        pts = [(x, y, z_body), (x, y + bend, 0.55 * z_body), (x, y - 0.01, r * 0.8)]
        prims += _chain(pts, [r * 1.5, r, r * 0.8], name)
        ends[name] = (x, y - 0.01, 0.0)
    return prims, ends


def _cow() -> Spec:
    P: list[Primitive] = [
        Ellipsoid((0, 0.05, 1.0), (0.3, 0.72, 0.33), "spine"),
        Capsule((0, -0.55, 1.12), (0, -0.8, 1.38), 0.2, 0.14, "head"),
        Capsule((0, -0.85, 1.42), (0, -1.12, 1.2), 0.13, 0.1, "head"),  # head to muzzle
        Ellipsoid((0, -1.14, 1.17), (0.11, 0.08, 0.09), "head"),
    ]
    ear = Capsule((0.1, -0.86, 1.5), (0.27, -0.84, 1.56), 0.04, 0.022, "ear.L")
    horn = Capsule((0.07, -0.83, 1.54), (0.13, -0.82, 1.66), 0.025, 0.012, "head")
    legs, leg_ends = _quadruped_legs(0.18, -0.45, 0.52, 0.88, 0.065)
    P += _mirror([ear, horn] + legs)
    tail = _chain([(0, 0.75, 1.18), (0, 0.86, 0.95), (0, 0.88, 0.6)], [0.035, 0.025, 0.02], "tail")
    tuft = Ellipsoid((0, 0.885, 0.53), (0.045, 0.045, 0.08), "tail")
    P += tail + [tuft]
    ends = _mirror_ends({"head": (0.0, -1.25, 1.17), "ear.L": _tip(ear), "tail": (0.0, 0.885, 0.45), **leg_ends})
    return Spec(tuple(P), 0.05, dict(QUADRUPED_PARENTS), ends)


def _cat() -> Spec:
    P: list[Primitive] = [
        Ellipsoid((0, 0.0, 0.3), (0.1, 0.24, 0.1), "spine"),
        Capsule((0, -0.2, 0.33), (0, -0.27, 0.42), 0.075, 0.06, "head"),
        Ellipsoid((0, -0.3, 0.45), (0.075, 0.07, 0.065), "head"),
        Ellipsoid((0, -0.36, 0.43), (0.035, 0.03, 0.028), "head"),  # muzzle
    ]
    ear = Capsule((0.035, -0.29, 0.49), (0.06, -0.3, 0.6), 0.028, 0.006, "ear.L")
    legs, leg_ends = _quadruped_legs(0.06, -0.16, 0.17, 0.27, 0.025)
    P += _mirror([ear] + legs)
    tail = _chain(
        [(0, 0.22, 0.33), (0, 0.34, 0.38), (0, 0.4, 0.5), (0, 0.37, 0.62)], [0.025, 0.02, 0.018, 0.015], "tail"
    )
    P += tail
    ends = _mirror_ends({"head": (0.0, -0.39, 0.43), "ear.L": _tip(ear), "tail": _tip(tail[-1]), **leg_ends})
    return Spec(tuple(P), 0.02, dict(QUADRUPED_PARENTS), ends)


def _bear() -> Spec:
    """A standing teddy bear: big head with round ears, short arms and legs, a stub tail."""
    P: list[Primitive] = [
        Ellipsoid((0, 0, 0.42), (0.19, 0.16, 0.23), "spine"),
        Ellipsoid((0, -0.01, 0.8), (0.16, 0.14, 0.14), "head"),
        Ellipsoid((0, -0.14, 0.77), (0.06, 0.05, 0.045), "head"),  # snout
    ]
    ear = Capsule((0.1, 0.0, 0.9), (0.14, 0.0, 0.96), 0.045, 0.045, "ear.L")
    arm = _chain([(0.14, 0, 0.58), (0.28, -0.03, 0.5), (0.36, -0.06, 0.4)], [0.065, 0.055, 0.05], "arm.L")
    leg = _chain([(0.1, 0, 0.26), (0.12, -0.01, 0.14), (0.13, -0.04, 0.06)], [0.08, 0.07, 0.06], "leg.L")
    foot = Ellipsoid((0.13, -0.08, 0.05), (0.065, 0.1, 0.05), "leg.L")
    P += _mirror([ear] + arm + leg + [foot])
    tail = Capsule((0, 0.14, 0.3), (0, 0.2, 0.28), 0.04, 0.035, "tail")
    P.append(tail)
    ends = _mirror_ends(
        {
            "head": (0.0, -0.01, 0.94),
            "ear.L": _tip(ear),
            "hand.L": _tip(arm[-1]),
            "foot.L": (0.13, -0.18, 0.05),
            "tail": _tip(tail),
        }
    )
    parents = {
        "spine": None,
        "head": "spine",
        "ear.L": "head",
        "ear.R": "head",
        "tail": "spine",
        "arm.L": "spine",
        "arm.R": "spine",
        "leg.L": "spine",
        "leg.R": "spine",
    }
    return Spec(tuple(P), 0.03, parents, ends)


def _bird() -> Spec:
    """A standing bird with spread wings, a fanned tail and a beak."""
    P: list[Primitive] = [
        Ellipsoid((0, 0.02, 0.3), (0.16, 0.09, 0.1), "spine", _frame_along((0, 1, -0.35), (0, 0, 1))),
        Capsule((0, -0.1, 0.36), (0, -0.14, 0.45), 0.055, 0.045, "head"),
        Ellipsoid((0, -0.15, 0.48), (0.05, 0.06, 0.05), "head"),
    ]
    beak = Capsule((0, -0.2, 0.475), (0, -0.28, 0.465), 0.02, 0.004, "head")
    P.append(beak)
    span = _frame_along((1, 0.05, 0.1), (0, 0, 1))
    wing = [
        Capsule((0.06, 0.0, 0.36), (0.2, 0.0, 0.38), 0.03, 0.022, "wing.L"),
        Ellipsoid((0.22, 0.04, 0.375), (0.16, 0.075, 0.014), "wing.L", span),
        Ellipsoid((0.46, 0.07, 0.4), (0.14, 0.06, 0.011), "wing.L", _frame_along((1, 0.2, 0.15), (0, 0, 1))),
    ]
    leg = _chain([(0.04, 0.04, 0.24), (0.045, 0.05, 0.12), (0.045, 0.03, 0.012)], [0.03, 0.013, 0.011], "leg.L")
    toe = Capsule((0.045, 0.03, 0.012), (0.06, -0.06, 0.01), 0.011, 0.009, "leg.L")
    P += _mirror(wing + leg + [toe])
    tail = [
        Capsule((0, 0.14, 0.27), (0, 0.22, 0.24), 0.035, 0.025, "tail"),
        Ellipsoid((0, 0.3, 0.22), (0.12, 0.07, 0.012), "tail", _frame_along((0, 1, -0.25), (0, 0, 1))),
    ]
    P += tail
    ends = _mirror_ends(
        {"head": _tip(beak), "wing.L": (0.598, 0.097, 0.421), "foot.L": _tip(toe), "tail": (0.0, 0.416, 0.19)}
    )
    parents = {
        "spine": None,
        "head": "spine",
        "tail": "spine",
        "wing.L": "spine",
        "wing.R": "spine",
        "leg.L": "spine",
        "leg.R": "spine",
    }
    return Spec(tuple(P), 0.025, parents, ends)


SPECS: dict[str, Callable[[], Spec]] = {
    "human": _human,
    "cow": _cow,
    "cat": _cat,
    "bear": _bear,
    "bird": _bird,
}
NAMES: tuple[str, ...] = tuple(SPECS)


# --------------------------------------------------------------------------------------------
# evaluation and meshing


def _smin(a: np.ndarray, b: np.ndarray, k: float) -> np.ndarray:
    """Polynomial smooth minimum of two distances with blend radius ``k``."""
    h = np.maximum(k - np.abs(a - b), 0.0) / k
    return np.minimum(a, b) - h * h * k * 0.25


def _evaluate(spec: Spec, p: np.ndarray) -> np.ndarray:
    d = np.full(p.shape[:-1], np.inf)
    for prim in spec.primitives:
        d = _smin(d, prim.distance(p), spec.blend) if np.isfinite(d).any() else prim.distance(p)
    return d


@functools.cache
def _ground(name: str) -> float:
    """The lowest z of the character's zero set (its recipe's frame): the lowest vertex of a
    coarse mesh, then bisection along z there."""
    spec = SPECS[name]()
    boxes = np.array([p.bounds() for p in spec.primitives])
    coarse = _mesh(spec, float(np.linalg.norm(boxes[:, 1].max(0) - boxes[:, 0].min(0))) / 80)
    x, y, z = coarse.vertices[coarse.vertices[:, 2].argmin()]
    lo, hi = z - 0.05, z + 0.05  # outside below, inside above (the coarse mesh is within a step)
    while _evaluate(spec, np.array([x, y, hi])) >= 0:
        hi += 0.01
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _evaluate(spec, np.array([x, y, mid])) > 0 else (lo, mid)
    return float(hi)


def sdf(name: str) -> Callable[[np.ndarray], np.ndarray]:
    """The character's signed distance ``(N, 3) -> (N,)``, metres, negative inside, in the
    frame of ``make(name)`` (lowest point at z = 0)."""
    spec = SPECS[name]()
    shift = np.array([0.0, 0.0, _ground(name)])

    def f(points: np.ndarray) -> np.ndarray:
        return _evaluate(spec, np.asarray(points, dtype=float) + shift)

    return f


def _grid_field(spec: Spec, step: float) -> tuple[np.ndarray, np.ndarray]:
    """The distance on a regular grid of spacing ``step``: each primitive is evaluated only in
    its box grown by the blend radius (farther, the smooth-min leaves it out)."""
    boxes = np.array([p.bounds() for p in spec.primitives])
    lo = boxes[:, 0].min(0) - 3 * step - spec.blend
    hi = boxes[:, 1].max(0) + 3 * step + spec.blend
    shape = np.ceil((hi - lo) / step).astype(int) + 1
    axes = [lo[i] + step * np.arange(shape[i]) for i in range(3)]
    field = np.full(tuple(shape), 1e3)
    for prim, box in zip(spec.primitives, boxes):
        i0 = np.floor((box[0] - spec.blend - lo) / step).astype(int).clip(0, shape - 1)
        i1 = np.ceil((box[1] + spec.blend - lo) / step).astype(int).clip(0, shape - 1) + 1
        sub = np.stack(np.meshgrid(*[axes[i][i0[i] : i1[i]] for i in range(3)], indexing="ij"), axis=-1)
        block = (slice(i0[0], i1[0]), slice(i0[1], i1[1]), slice(i0[2], i1[2]))
        field[block] = _smin(field[block], prim.distance(sub), spec.blend)
    return field, lo


def _mesh(spec: Spec, step: float) -> trimesh.Trimesh:
    from skimage.measure import marching_cubes

    field, lo = _grid_field(spec, step)
    verts, faces, _, _ = marching_cubes(field, level=0.0, spacing=(step, step, step))
    mesh = trimesh.Trimesh(verts + lo, faces, process=True)
    mesh.update_faces(mesh.nondegenerate_faces())
    mesh.remove_unreferenced_vertices()
    if mesh.volume < 0:
        mesh.invert()
    return mesh


def build(name: str, faces: int | None = None) -> Character:
    """The character ``name`` (one of ``NAMES``) meshed with about ``faces`` triangles
    (default 40k; 10k-100k is the intended range), with its ground truth."""
    spec = SPECS[name]()
    target = DEFAULT_FACES if faces is None else int(faces)
    boxes = np.array([p.bounds() for p in spec.primitives])
    diag = float(np.linalg.norm(boxes[:, 1].max(0) - boxes[:, 0].min(0)))
    coarse = diag / 120
    probe = _mesh(spec, coarse)
    step = coarse * np.sqrt(len(probe.faces) / target)
    mesh = _mesh(spec, step)
    shift = np.array([0.0, 0.0, -_ground(name)])
    mesh.apply_translation(shift)
    prim_d = np.stack([p.distance(mesh.vertices - shift) for p in spec.primitives], axis=1)
    limbs = tuple(spec.parents)
    prim_limb = np.array([limbs.index(p.limb) for p in spec.primitives])
    labels = prim_limb[np.argmin(prim_d, axis=1)]
    ends = {k: np.asarray(v, dtype=float) + shift for k, v in spec.ends.items()}
    return Character(name, mesh, ends, labels, limbs, dict(spec.parents))


def make(name: str, faces: int | None = None) -> trimesh.Trimesh:
    """The mesh of character ``name``: watertight, outward-wound, metres, feet at z = 0,
    facing -Y, about ``faces`` triangles (default 40k)."""
    return build(name, faces).mesh


CHARACTERS: dict[str, Callable[[], trimesh.Trimesh]] = {n: (lambda n=n: make(n)) for n in NAMES}
