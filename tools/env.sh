# Sourced by tools/demo.sh and tools/test.sh: create the virtual environments, and reinstall their
# pins whenever the requirement files change.
#   .venv            runtime + bpy 5.0.1 + test tools (the engine, CLI, render, benchmarks), and this
#                    project installed editable (pip install -e .), so tests and tools import it
#   .venv-blender    bpy 5.0.1 (Python 3.11) + tools/requirements-blender.txt only, no torch: the
#                    extension must bring its own wheels
#   .venv-blender42  bpy 4.2 LTS (Python 3.11), the same   (NEED_BLENDER_LTS=1)
#   .venv-blender52  bpy 5.2 LTS (Python 3.13), the same   (NEED_BLENDER_LTS=1): the zip without torch
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
PY="${PYTHON:-python3.11}"
command -v "$PY" >/dev/null || PY=python3
# Python 3.13 for Blender 5.2's bpy: $PYTHON313, python3.13 on the PATH if it runs (a pyenv shim
# may exist without 3.13 being selected), or any pyenv-installed 3.13.
find_python313() {
  local c
  for c in "${PYTHON313:-}" python3.13 "${PYENV_ROOT:-$HOME/.pyenv}"/versions/3.13*/bin/python3.13; do
    if [ -n "$c" ] && "$c" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 13))' >/dev/null 2>&1; then
      echo "$c"
      return 0
    fi
  done
  return 1
}
blender_venv() {  # folder, python, bpy requirement; (re)installs when the pins change
  local want
  want="$(echo "$3" | cat - "$ROOT/tools/requirements-blender.txt" | sha256sum | cut -c1-16)"
  [ -x "$ROOT/$1/bin/python" ] || "$2" -m venv "$ROOT/$1"
  if [ "$(cat "$ROOT/$1/.requirements" 2>/dev/null)" != "$want" ]; then
    "$ROOT/$1/bin/pip" install --quiet "$3" -r "$ROOT/tools/requirements-blender.txt"
    echo "$want" > "$ROOT/$1/.requirements"
  fi
}
[ -x "$ROOT/.venv/bin/python" ] || "$PY" -m venv "$ROOT/.venv"
# (Re)install the pins whenever the requirement files change (a new tool in requirements-dev.txt).
WANT="$(cat "$ROOT"/tools/requirements-*.txt | sha256sum | cut -c1-16)"
if [ "$(cat "$ROOT/.venv/.requirements" 2>/dev/null)" != "$WANT" ]; then
  "$ROOT/.venv/bin/pip" install --quiet -r "$ROOT/tools/requirements-dev.txt"
  echo "$WANT" > "$ROOT/.venv/.requirements"
fi
if [ ! -f "$ROOT/.venv/.editable" ]; then  # the dependencies are pinned above; no resolver, no download
  "$ROOT/.venv/bin/pip" install --quiet --no-deps --no-build-isolation -e "$ROOT"
  touch "$ROOT/.venv/.editable"
fi
if [ "${NEED_BLENDER_VENV:-0}" = 1 ]; then
  blender_venv .venv-blender "$PY" bpy==5.0.1
fi
if [ "${NEED_BLENDER_LTS:-0}" = 1 ]; then
  blender_venv .venv-blender42 "$PY" bpy==4.2.23
  PY313="$(find_python313)" || { echo "error: Blender 5.2's tests need Python 3.13 (set PYTHON313)" >&2; exit 1; }
  blender_venv .venv-blender52 "$PY313" bpy==5.2.3
fi
