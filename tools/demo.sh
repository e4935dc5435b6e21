#!/usr/bin/env bash
# The main job on the bundled sample: skeletonize -> skeletal mesh + envelope + picture in out/.
source "$(dirname "$0")/env.sh"
cd "$ROOT"
.venv/bin/python -m point2skeleton_addon skeletonize tools/samples/chair.ply \
  --output out/chair_skeleton.ply --envelope out/chair_envelope.ply
.venv/bin/python -m tools.render --points tools/samples/chair.ply --skeleton out/chair_skeleton.ply \
  --envelope out/chair_envelope.ply --output out/chair.png 2>&1 | grep -v "EGL Error"
