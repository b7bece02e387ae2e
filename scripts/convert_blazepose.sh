#!/usr/bin/env bash
# Convert MediaPipe's BlazePose landmark models (.tflite) to ONNX under pacerplus/models/.
#
# Reproducible: pinned package versions, in a throwaway virtual environment under /tmp (the
# project venv is never touched). Sources: the PyPI wheel mediapipe==0.10.21 (full model) and
# the npm package @mediapipe/pose@0.5.1675469404 (lite, full, heavy). Both are Apache-2.0.
#
# Usage: bash scripts/convert_blazepose.sh [lite full heavy]   (default: lite full)
set -euo pipefail

REPO="$(cd "$(dirname "$0")/.." && pwd)"
# shellcheck source=scripts/blazepose_env.sh
source "$REPO/scripts/blazepose_env.sh"
VARIANTS=("${@:-lite full}")
read -r -a VARIANTS <<< "${VARIANTS[*]}"
NPM_VERSION="0.5.1675469404"
WHEEL_MODEL="mediapipe/modules/pose_landmark/pose_landmark_full.tflite"

blazepose_venv
# The tflite models: npm package (all three variants) and the PyPI wheel (full, cross-check).
if [ ! -f "$WORK/src/package/pose_landmark_full.tflite" ]; then
  (cd "$WORK/src" && npm pack "@mediapipe/pose@${NPM_VERSION}" >/dev/null 2>&1 && tar xzf "mediapipe-pose-${NPM_VERSION}.tgz")
fi
blazepose_wheel "$WHEEL_MODEL"

"$WORK/venv/bin/python" "$REPO/scripts/convert_blazepose.py" \
  --npm-dir "$WORK/src/package" \
  --wheel-model "$WORK/src/wheel/$WHEEL_MODEL" \
  --out-dir "$REPO/pacerplus/models" --variants "${VARIANTS[@]}" \
  --npm-version "$NPM_VERSION" --wheel-version "$WHEEL_VERSION"
