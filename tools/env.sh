# Sourced by tools/demo.sh and tools/test.sh: create the two virtual environments once.
#   .venv          runtime + bpy + test tools (the engine, CLI, render, benchmarks), and this
#                  project installed editable (pip install -e .), so tests and tools import it
#   .venv-blender  bpy + pytest only, no torch: the extension must bring its own wheels
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
PY="${PYTHON:-python3.11}"
command -v "$PY" >/dev/null || PY=python3
[ -x "$ROOT/.venv/bin/python" ] || "$PY" -m venv "$ROOT/.venv"
# (Re)install the pins whenever the requirement files change (a new tool in requirements-dev.txt).
WANT="$(cat "$ROOT/tools/requirements-dev.txt" "$ROOT/tools/requirements-runtime.txt" | sha256sum | cut -c1-16)"
if [ "$(cat "$ROOT/.venv/.requirements" 2>/dev/null)" != "$WANT" ]; then
  "$ROOT/.venv/bin/pip" install --quiet -r "$ROOT/tools/requirements-dev.txt"
  echo "$WANT" > "$ROOT/.venv/.requirements"
fi
if [ ! -f "$ROOT/.venv/.editable" ]; then  # the dependencies are pinned above; no resolver, no download
  "$ROOT/.venv/bin/pip" install --quiet --no-deps --no-build-isolation -e "$ROOT"
  touch "$ROOT/.venv/.editable"
fi
if [ "${NEED_BLENDER_VENV:-0}" = 1 ] && [ ! -x "$ROOT/.venv-blender/bin/python" ]; then
  "$PY" -m venv "$ROOT/.venv-blender"
  "$ROOT/.venv-blender/bin/pip" install --quiet bpy==5.0.1 pytest==9.2.0
fi
