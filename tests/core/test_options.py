"""The one source of the settings: checks, the command line generated from it, bpy-free imports."""

import argparse
import subprocess
import sys

import pytest

from point2skeleton_addon.core.envelope.primitives import EDGE_FRACTION
from point2skeleton_addon.core.errors import InputError
from point2skeleton_addon.core.options import (
    Options,
    SkeletonizeOptions,
    add_arguments,
    from_arguments,
    settings,
    surface_points_hint,
)
from point2skeleton_addon.core.rig import RigOptions

OPTIONS = [SkeletonizeOptions, RigOptions]


@pytest.mark.parametrize(
    "bad",
    [
        {"seed": -1},
        {"envelope_mode": "blobs"},
        {"envelope_resolution": 6},
        {"skeletal_points": 0},
        {"refine": "yes"},
        {"envelope_edge_fraction": 2.0},
    ],
)
def test_out_of_range_settings_are_refused(bad):
    with pytest.raises(InputError, match=next(iter(bad))):
        SkeletonizeOptions(**bad)


@pytest.mark.parametrize(
    "bad",
    [
        {"max_bones": 0},
        {"max_bones": 2.5},
        {"limb_bones": 17},
        {"spine_bones": True},
        {"min_bone_length": -0.1},
        {"min_limb_length": float("nan")},
        {"root": "feet"},
        {"root": (1.0, 2.0)},
        {"root": (0.0, float("inf"), 0.0)},
    ],
)
def test_out_of_range_rig_settings_are_refused(bad):
    with pytest.raises(InputError, match=next(iter(bad))):
        RigOptions(**bad)


def test_a_rig_root_is_a_choice_or_a_point():
    assert RigOptions(root="center").root == "center"
    assert RigOptions(root=[0, 1, 2]).root == (0.0, 1.0, 2.0)
    assert RigOptions(min_bone_length=0).min_bone_length == 0.0


def _flags(parser):
    return {a.dest: a for a in parser._actions if a.dest != "help"}


@pytest.mark.parametrize("options", OPTIONS)
def test_every_field_has_a_flag_and_the_flags_give_the_defaults(options: type[Options]):
    p = argparse.ArgumentParser()
    options.add_arguments(p)
    assert set(_flags(p)) == {f.name for f, s in options.settings() if s.cli != ""}
    assert options.from_arguments(p.parse_args([])) == options()


@pytest.mark.parametrize("options", OPTIONS)
def test_a_negative_flag_says_what_turning_the_setting_off_does(options: type[Options]):
    p = argparse.ArgumentParser()
    options.add_arguments(p)
    flags = _flags(p)
    for f, s in options.settings():
        if f.default is True and s.cli != "":
            action = flags[f.name]
            assert action.option_strings == ["--no-" + f.name.replace("_", "-")]
            assert s.off and s.off != s.doc and action.help == s.off.replace("%", "%%"), f.name
        elif isinstance(f.default, bool):
            assert not s.off, f"{f.name} is off by default: its flag turns it on"


def test_rig_flags_parse_and_bad_values_are_refused():
    p = argparse.ArgumentParser()
    RigOptions.add_arguments(p)
    args = p.parse_args(["--max-bones", "20", "--root", "0,0.5,1", "--min-limb-length", "0.1"])
    assert RigOptions.from_arguments(args) == RigOptions(max_bones=20, root=(0.0, 0.5, 1.0), min_limb_length=0.1)
    assert RigOptions.from_arguments(p.parse_args(["--root", "center"])).root == "center"
    with pytest.raises(InputError, match="max_bones"):
        RigOptions.from_arguments(p.parse_args(["--max-bones", "0"]))
    with pytest.raises(InputError, match="root"):
        RigOptions.from_arguments(p.parse_args(["--root", "feet"]))
    with pytest.raises(SystemExit):
        p.parse_args(["--root", "1,a,2"])


def test_the_model_bounds_the_skeletal_points():
    assert SkeletonizeOptions().network_spheres(100) == 100
    assert SkeletonizeOptions(skeletal_points=30).network_spheres(100) == 30
    with pytest.raises(InputError, match="between 1 and 64"):
        SkeletonizeOptions(skeletal_points=65).network_spheres(64)


@pytest.mark.parametrize("options", OPTIONS)
def test_every_setting_has_a_label_a_doc_and_a_group(options: type[Options]):
    for f, s in options.settings():
        assert s.label and len(s.doc) > 20 and s.group in options.GROUPS, f.name
    assert {s.group for _, s in settings()} == {"skeleton", "envelope"}
    assert SkeletonizeOptions().envelope_edge_fraction == EDGE_FRACTION


def test_command_line_flags_follow_the_fields():
    p = argparse.ArgumentParser()
    add_arguments(p)
    assert from_arguments(p.parse_args([])) == SkeletonizeOptions()
    args = p.parse_args(
        [
            "--no-refine",
            "--vertices-only",
            "--skeletal-points",
            "40",
            "--seed",
            "3",
            "--envelope-mode",
            "primitives",
            "--resolution",
            "2",
            "--edge-fraction",
            "0",
        ]
    )
    assert from_arguments(args, envelope=True) == SkeletonizeOptions(
        refine=False,
        vertices_only=True,
        skeletal_points=40,
        seed=3,
        envelope=True,
        envelope_mode="primitives",
        envelope_resolution=2,
        envelope_edge_fraction=0.0,
    )
    with pytest.raises(SystemExit):
        p.parse_args(["--envelope-mode", "blobs"])
    only = argparse.ArgumentParser()
    add_arguments(only, "envelope")
    assert {a.dest for a in only._actions} == {"help", "envelope_mode", "envelope_resolution", "envelope_edge_fraction"}


def test_core_imports_without_bpy_and_options_without_torch():
    """Every core module imports with bpy unavailable; the settings need neither bpy nor torch."""
    code = """
import importlib, pkgutil, sys
sys.modules["bpy"] = None
import point2skeleton_addon.core.options
import point2skeleton_addon.core.rig.options
assert "torch" not in sys.modules, "core.options imported torch"
assert "networkx" not in sys.modules and "numpy" not in sys.modules, "core.rig.options imported the rig's engine"
import point2skeleton_addon.core as core
for m in pkgutil.walk_packages(core.__path__, core.__name__ + "."):
    importlib.import_module(m.name)
core.skeletonize
print("ok")
"""
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0 and r.stdout.strip() == "ok", r.stderr[-2000:]


def test_a_dense_cloud_gets_a_hint_to_read_more_surface_points():
    assert surface_points_hint(2000, 2000) is None and surface_points_hint(7999, 2000) is None
    hint = surface_points_hint(20000, 2000)
    assert hint is not None and "2000 of the cloud's 20000 points" in hint and "up to 20000" in hint
    assert surface_points_hint(100000, 20000) is None  # already at the most
