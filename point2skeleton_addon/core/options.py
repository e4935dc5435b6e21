"""The options of each operation, one dataclass each, with every setting's default, label,
description and limits: ``SkeletonizeOptions`` here, ``core.rig.RigOptions`` for the rig.

The one source for the settings: the command line (``Options.add_arguments`` /
``Options.from_arguments``), the batch script and the Blender properties are all generated from
these fields. A new setting is one new field with ``setting(...)``; the front ends pick it up.
Light to import (no torch, no numpy).
"""

from __future__ import annotations

import argparse
import math
from dataclasses import Field, dataclass, field, fields
from typing import Any, ClassVar, cast

from .errors import InputError

MODEL = "model"  # a ``Setting.max`` that the model decides (its number of skeletal points)


@dataclass(frozen=True)
class Setting:
    """How a field shows up: ``label`` (the panel's name), ``doc`` (tooltip and ``--help``),
    ``off`` (for a bool that is on by default: what turning it off does, the ``--no-...``
    flag's help), ``min`` / ``max`` (``MODEL``: the model's), ``choices`` (``(value,
    description)`` pairs), ``point`` (a point ``(x, y, z)`` is allowed besides the choices),
    ``group`` (of the operation's settings, e.g. "skeleton" or "envelope") and ``cli`` (the
    flag, if not ``--field-name``; "" for none)."""

    label: str
    doc: str
    off: str = ""
    min: float | None = None
    max: float | str | None = None
    choices: tuple[tuple[str, str], ...] = ()
    point: bool = False
    group: str = "skeleton"
    cli: str | None = None


def setting(default: Any, label: str, doc: str, **kw: Any) -> Any:
    """A dataclass field with its ``Setting``."""
    return field(default=default, metadata={"setting": Setting(label, doc, **kw)})


class Options:
    """The base of the options dataclasses (frozen, every field declared with ``setting``):
    values are checked on construction, ``InputError`` naming the setting; the command line's
    flags come from the fields."""

    GROUPS: ClassVar[tuple[str, ...]] = ("skeleton",)  # the groups the fields may belong to

    def __post_init__(self) -> None:
        for f, s in self.settings():
            value = _checked(f, s, getattr(self, f.name))
            if value is not getattr(self, f.name):
                object.__setattr__(self, f.name, value)

    @classmethod
    def settings(cls, group: str | None = None) -> list[tuple[Field[Any], Setting]]:
        """The ``(dataclasses.Field, Setting)`` pairs of the fields, in order, of one group or all."""
        out = [(f, cast(Setting, f.metadata["setting"])) for f in fields(cast(Any, cls))]
        return [(f, s) for f, s in out if group is None or s.group == group]

    @classmethod
    def add_arguments(cls, parser: argparse.ArgumentParser, group: str | None = None) -> None:
        """Command-line flags for the settings (of one group): ``--name`` (a bool that is on by
        default becomes ``--no-name``, with the setting's ``off`` as its help), with the field's
        default, limits and doc."""
        for f, s in cls.settings(group):
            if s.cli == "":
                continue
            flag = s.cli or "--" + f.name.replace("_", "-")
            if isinstance(f.default, bool):
                if f.default:
                    no = flag.replace("--", "--no-", 1)
                    parser.add_argument(no, dest=f.name, action="store_false", help=_help(s.off))
                else:
                    parser.add_argument(flag, dest=f.name, action="store_true", help=_help(s.doc))
                continue
            limits = f" ({s.min}-{s.max})" if s.min is not None and isinstance(s.max, int | float) else ""
            default = "" if f.default is None else f" (default {_shown(f.default)})"
            if s.point:
                kinds = "|".join(c for c, _ in s.choices)
                parser.add_argument(
                    flag,
                    dest=f.name,
                    type=_choice_or_point,
                    default=f.default,
                    metavar=f"{{{kinds}|X,Y,Z}}",
                    help=f"{_help(s.doc)}{default}",
                )
                continue
            parser.add_argument(
                flag,
                dest=f.name,
                type=type(f.default) if f.default is not None else int,
                default=f.default,
                choices=[c for c, _ in s.choices] or None,
                help=f"{_help(s.doc)}{limits}{default}",
            )

    @classmethod
    def from_arguments(cls, args: argparse.Namespace, **values: Any) -> Any:
        """The options from parsed ``add_arguments`` flags (those present), updated with
        ``values``; ``InputError`` for a value out of range."""
        given = {f.name: getattr(args, f.name) for f, _ in cls.settings() if hasattr(args, f.name)}
        return cls(**{**given, **values})


def _help(doc: str) -> str:
    return doc.replace("%", "%%")  # argparse formats help with %


def _shown(value: Any) -> str:
    return ",".join(str(v) for v in value) if isinstance(value, tuple) else str(value)


def _choice_or_point(text: str) -> str | tuple[float, ...]:
    """A ``point`` setting's command-line value: a choice as it is, or ``X,Y,Z`` as floats."""
    if "," not in text:
        return text
    try:
        return tuple(float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a point X,Y,Z: {text!r}") from None


def _checked(f: Field[Any], s: Setting, value: Any) -> Any:
    """``value`` of field ``f`` once it fits its ``Setting`` (an int given for a float made a
    float, a point made a tuple of floats); else ``InputError`` naming the setting."""
    if value is None and f.default is None:
        return value
    if s.point and not isinstance(value, str):
        try:
            point = tuple(float(v) for v in cast(Any, value))
        except (TypeError, ValueError):
            point = ()
        if len(point) != 3 or not all(math.isfinite(v) for v in point):
            kinds = ", ".join(dict(s.choices))
            raise InputError(f"{f.name} must be one of {kinds} or a point (x, y, z), got {value!r}")
        return point
    kind = type(f.default) if f.default is not None else int
    if kind is float and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    if not isinstance(value, kind) or (kind is int and isinstance(value, bool)):
        raise InputError(f"{f.name} must be a {kind.__name__}, got {value!r}")
    if s.choices and value not in dict(s.choices):
        point = " or a point (x, y, z)" if s.point else ""
        raise InputError(f"{f.name} must be one of {', '.join(dict(s.choices))}{point}, got {value!r}")
    number = cast(float, value)
    if kind is float and not math.isfinite(number):
        raise InputError(f"{f.name} must be a finite number, got {value!r}")
    if s.min is not None and number < s.min:
        raise InputError(f"{f.name} must be at least {s.min}, got {value}")
    if isinstance(s.max, int | float) and number > s.max:
        raise InputError(f"{f.name} must be at most {s.max}, got {value}")
    return value


@dataclass(frozen=True)
class SkeletonizeOptions(Options):
    """What the user chooses for Skeletonize. ``skeletonize`` reads the "skeleton" group,
    ``envelope_arguments`` the "envelope" group. Values are checked on construction (``InputError``)."""

    GROUPS: ClassVar[tuple[str, ...]] = ("skeleton", "envelope")

    skeletal_points: int | None = setting(
        None,
        "Skeletal Points",
        "Number of skeletal spheres the network predicts (default: all of the model's); "
        "fewer are a farthest-point subset. Refine Spheres adds up to half as many again where the surface is "
        "uncovered",
        min=1,
        max=MODEL,
    )
    surface_points: int = setting(
        2000,
        "Surface Points",
        "Points of the surface the refinement reads (orientation, inscribed balls, links); the network "
        "always reads its own 2000. More resolve parts thinner or closer together than the spacing of 2000 "
        "points (a scan's sheet metal, fingers held together) and allow more added spheres, at more time "
        "(about 0.5 s for 4000, 1 s for 8000 and 3 s for 16000 of a scan); a mesh is sampled at 4 times this. A "
        "cloud of fewer points uses them all, a noisy scan as many as its noise allows (with a warning)",
        min=500,
        max=20000,
    )
    seed: int = setting(0, "Seed", "Seed of the point subsampling: the same input and seed give the same result", min=0)
    vertices_only: bool = setting(False, "Vertices Only", "Use a mesh's vertices instead of sampling its surface")
    ignore_strays: bool = setting(
        True,
        "Ignore Strays",
        "Leave out stray points far from the rest (a scan's floaters: fewer than 2 other points within 5 point "
        "spacings, when they are under 2 % of the points); a warning counts them",
        off="Keep stray points (under 2 % of the points, each with fewer than 2 other points within 5 point "
        "spacings: a scan's floaters), which are left out by default",
    )
    refine: bool = setting(
        True,
        "Refine Spheres",
        "Move each sphere onto the largest ball inside the surface, add spheres where the surface is uncovered and "
        "link them by where their cells meet on the surface, spurs pruned and curves straightened (a mesh's face "
        "normals are used; a point cloud without normals gets them estimated and oriented first). Off: the "
        "network's spheres and links alone, as in the paper (no sphere holds an input point)",
        off="Keep the network's spheres and links alone, as in the paper: no sphere is moved onto the largest "
        "inscribed ball, none is added where the surface is uncovered and no link is re-made (no sphere holds an "
        "input point)",
    )
    fill_missing: bool = setting(
        False,
        "Fill Missing",
        "For a partial scan (holes, missing rows, a side cut away): close its gaps from its mirror image, or "
        "across a hole from its rim, before refining (with a warning saying how much was missing), and also "
        "write the completed surface where the input has none, as points and a mesh patch cut from the "
        "watertight envelope, to merge with the scan",
        cli="",
    )
    envelope: bool = setting(
        False,
        "Envelope",
        "Also build the envelope: the interpolated sphere/cone/slab surface",
        group="envelope",
        cli="",
    )
    envelope_mode: str = setting(
        "watertight",
        "Mode",
        "Watertight: one closed surface; primitives: overlapping closed primitives (faster)",
        choices=(
            ("watertight", "One closed 2-manifold surface: the union of all spheres, cones and slabs"),
            ("primitives", "The closed spheres, cones and slabs, overlapping (fast)"),
        ),
        group="envelope",
        cli="--envelope-mode",
    )
    envelope_resolution: int = setting(
        3,
        "Resolution",
        "Finest icosphere subdivision of an envelope primitive; small spheres use coarser ones",
        min=0,
        max=5,
        group="envelope",
        cli="--resolution",
    )
    envelope_edge_fraction: float = setting(
        0.03,
        "Edge Fraction",
        "Longest edge on a primitive's spheres, as a fraction of the bounding-box diagonal "
        "(0: every primitive at the finest resolution)",
        min=0.0,
        max=1.0,
        group="envelope",
        cli="--edge-fraction",
    )

    def network_spheres(self, model_points: int) -> int:
        """The number of network spheres for a model of ``model_points`` (``InputError`` above it)."""
        n = model_points if self.skeletal_points is None else self.skeletal_points
        if not 1 <= n <= model_points:
            raise InputError(f"skeletal_points must be between 1 and {model_points} for this model, got {n}")
        return n

    def envelope_arguments(self) -> dict[str, Any]:
        """Keyword arguments of ``envelope.envelope`` for these settings."""
        return {
            "resolution": self.envelope_resolution,
            "edge_fraction": self.envelope_edge_fraction,
            "watertight": self.envelope_mode == "watertight",
        }


DENSE_CLOUD = 4  # a point cloud of this many times its surface points is dense enough for a hint to read more


def surface_points_hint(points: int, surface_points: int) -> str | None:
    """A one-line hint for a point cloud of ``points`` points refined at ``surface_points``
    (``SkeletonizeOptions.surface_points``): None unless the cloud has ``DENSE_CLOUD`` times as
    many and more can be read; the command line prints it, the panel shows it."""
    most = cast(int, next(s.max for f, s in settings() if f.name == "surface_points"))
    if points < DENSE_CLOUD * surface_points or surface_points >= most:
        return None
    return (
        f"refined on {surface_points} of the cloud's {points} points: more Surface Points (up to {most}) "
        "keep parts closer together or thinner than their spacing apart, at more time"
    )


def settings(group: str | None = None) -> list[tuple[Field[Any], Setting]]:
    """``SkeletonizeOptions.settings``: its fields and their ``Setting``, of one group or all."""
    return SkeletonizeOptions.settings(group)


def add_arguments(parser: argparse.ArgumentParser, group: str | None = None) -> None:
    """``SkeletonizeOptions.add_arguments``: the command-line flags of its settings (of one group)."""
    SkeletonizeOptions.add_arguments(parser, group)


def from_arguments(args: argparse.Namespace, **values: Any) -> SkeletonizeOptions:
    """``SkeletonizeOptions.from_arguments``: the options from parsed ``add_arguments`` flags."""
    return SkeletonizeOptions.from_arguments(args, **values)
