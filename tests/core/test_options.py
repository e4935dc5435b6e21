"""The one source of the settings: checks, the command line generated from it, bpy-free imports."""

import argparse
import subprocess
import sys

import pytest

from point2skeleton_addon.core.envelope.primitives import EDGE_FRACTION
from point2skeleton_addon.core.errors import InputError
from point2skeleton_addon.core.options import (
    SkeletonizeOptions,
    add_arguments,
    from_arguments,
    settings,
    surface_points_hint,
)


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


def test_the_model_bounds_the_skeletal_points():
    assert SkeletonizeOptions().network_spheres(100) == 100
    assert SkeletonizeOptions(skeletal_points=30).network_spheres(100) == 30
    with pytest.raises(InputError, match="between 1 and 64"):
        SkeletonizeOptions(skeletal_points=65).network_spheres(64)


def test_every_setting_has_a_label_a_doc_and_a_group():
    for f, s in settings():
        assert s.label and len(s.doc) > 20 and s.group in {"skeleton", "envelope"}, f.name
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
assert "torch" not in sys.modules, "core.options imported torch"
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
