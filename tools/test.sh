#!/usr/bin/env bash
# Every test: lint, format and type checks, the engine (plain pytest), then the extension zip
# installed into bpy.
NEED_BLENDER_VENV=1 source "$(dirname "$0")/env.sh"
cd "$ROOT"
.venv/bin/ruff check .
.venv/bin/ruff format --check .
.venv/bin/basedpyright
.venv/bin/python -m pytest -q tests/core
cd tests/blender && ../../.venv-blender/bin/python -m pytest -q -p no:cacheprovider .
