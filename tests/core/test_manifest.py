"""The extension's manifest and entry point follow Blender's 4.2+ extension rules."""

import ast
import tomllib

from tests.support import ROOT


def test_manifest_fields():
    m = tomllib.loads((ROOT / "blender_manifest.toml").read_text())
    assert m["schema_version"] == "1.0.0" and m["id"] == "point2skeleton" and m["type"] == "add-on"
    assert m["blender_version_min"] == "4.2.0"
    assert m["license"] == ["SPDX:GPL-3.0-or-later"]
    assert len(m["tagline"]) <= 64 and not m["tagline"].endswith(".")
    assert m["permissions"]["files"]
    excluded = m["build"]["paths_exclude_pattern"]
    assert {"/tests/", "/tools/", "__pycache__/"} <= set(excluded)


def test_entry_point_only_registers_and_has_no_bl_info():
    tree = ast.parse((ROOT / "__init__.py").read_text())
    names = {n.name for n in tree.body if isinstance(n, ast.FunctionDef)}
    assert names == {"register", "unregister"}
    assert not any(
        isinstance(n, ast.Assign) and any(getattr(t, "id", "") == "bl_info" for t in n.targets) for n in tree.body
    )


def test_extension_imports_are_relative():
    for path in (ROOT / "point2skeleton_addon").rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                assert not node.module.startswith("point2skeleton_addon"), f"{path}: absolute import"
