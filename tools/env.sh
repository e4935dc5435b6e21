# Sourced by tools/demo.sh and tools/test.sh: create the virtual environments once.
#   .venv            runtime + bpy 5.0.1 + test tools (the engine, CLI, render, benchmarks)
#   .venv-blender    bpy 5.0.1 (Python 3.11) + pytest only, no torch: the extension must bring its own wheels
#   .venv-blender42  bpy 4.2 LTS (Python 3.11) + pytest        (NEED_BLENDER_LTS=1)
#   .venv-blender52  bpy 5.2 LTS (Python 3.13) + pytest        (NEED_BLENDER_LTS=1): the zip without torch
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
PY="${PYTHON:-python3.11}"
command -v "$PY" >/dev/null || PY=python3
PY313="${PYTHON313:-python3.13}"
blender_venv() {  # folder, python, bpy requirement
  if [ ! -x "$ROOT/$1/bin/python" ]; then
    "$2" -m venv "$ROOT/$1"
    "$ROOT/$1/bin/pip" install --quiet "$3" pytest==9.2.0
  fi
}
if [ ! -x "$ROOT/.venv/bin/python" ]; then
  "$PY" -m venv "$ROOT/.venv"
  "$ROOT/.venv/bin/pip" install --quiet -r "$ROOT/tools/requirements-dev.txt"
fi
if [ "${NEED_BLENDER_VENV:-0}" = 1 ]; then
  blender_venv .venv-blender "$PY" bpy==5.0.1
fi
if [ "${NEED_BLENDER_LTS:-0}" = 1 ]; then
  blender_venv .venv-blender42 "$PY" "bpy==4.2.*"
  command -v "$PY313" >/dev/null || { echo "error: Blender 5.2's tests need Python 3.13 ($PY313)" >&2; exit 1; }
  blender_venv .venv-blender52 "$PY313" bpy==5.2.3
fi
