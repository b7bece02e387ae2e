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
WORK="${BLAZEPOSE_WORK:-/tmp/blazepose_convert}"
PYTHON="${PYTHON:-python3.11}"
VARIANTS=("${@:-lite full}")
read -r -a VARIANTS <<< "${VARIANTS[*]}"
NPM_VERSION="0.5.1675469404"
WHEEL_VERSION="0.10.21"

mkdir -p "$WORK/src"
if [ ! -x "$WORK/venv/bin/python" ]; then
  "$PYTHON" -m venv "$WORK/venv"
  "$WORK/venv/bin/pip" install -q --upgrade "pip<25"
  "$WORK/venv/bin/pip" install -q "tensorflow-cpu==2.15.1" "tf2onnx==1.16.1" "onnx==1.16.2" \
    "onnxruntime==1.18.1" "numpy==1.26.4" "protobuf==3.20.3"
fi

# The tflite models: npm package (all three variants) and the PyPI wheel (full, cross-check).
if [ ! -f "$WORK/src/package/pose_landmark_full.tflite" ]; then
  (cd "$WORK/src" && npm pack "@mediapipe/pose@${NPM_VERSION}" >/dev/null 2>&1 && tar xzf "mediapipe-pose-${NPM_VERSION}.tgz")
fi
if [ ! -f "$WORK/src/wheel/mediapipe/modules/pose_landmark/pose_landmark_full.tflite" ]; then
  "$WORK/venv/bin/pip" download -q --no-deps "mediapipe==${WHEEL_VERSION}" -d "$WORK/src/wheel"
  (cd "$WORK/src/wheel" && "$WORK/venv/bin/python" -m zipfile -e mediapipe-*.whl . )
fi

"$WORK/venv/bin/python" "$REPO/scripts/convert_blazepose.py" \
  --npm-dir "$WORK/src/package" \
  --wheel-model "$WORK/src/wheel/mediapipe/modules/pose_landmark/pose_landmark_full.tflite" \
  --out-dir "$REPO/pacerplus/models" --variants "${VARIANTS[@]}" \
  --npm-version "$NPM_VERSION" --wheel-version "$WHEEL_VERSION"
