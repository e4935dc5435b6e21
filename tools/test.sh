#!/usr/bin/env bash
# Every test: lint, format and type checks, the engine (plain pytest), then the extension zip
# built for each Blender Python and installed into bpy 5.0.1, 4.2 LTS (Python 3.11 zip) and 5.2 LTS
# (Python 3.13 zip, no torch: numpy inference). BLENDERS="5.0" (or "4.2 5.2", ...) runs a subset.
# -rs: each skipped test prints its reason (what is missing: data, torch, a wheel ...).
NEED_BLENDER_VENV=1 NEED_BLENDER_LTS=1 source "$(dirname "$0")/env.sh"
cd "$ROOT"
.venv/bin/ruff check .
.venv/bin/ruff format --check .
.venv/bin/basedpyright
.venv/bin/python -m pytest -q -rs tests/core
declare -A VENV=([5.0]=.venv-blender [4.2]=.venv-blender42 [5.2]=.venv-blender52)
for version in ${BLENDERS:-5.0 4.2 5.2}; do
  echo "== Blender $version (bpy module) =="
  (cd tests/blender && "../../${VENV[$version]}/bin/python" -m pytest -q -rs -p no:cacheprovider .)
done
