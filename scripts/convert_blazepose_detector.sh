#!/usr/bin/env bash
# Convert MediaPipe's BlazePose person detector (.tflite) to pacerplus/models/blazepose_detector.onnx.
#
# Reproducible: the same pinned throwaway venv under /tmp as scripts/convert_blazepose.sh (shared
# when both run; the project venv is never touched). Source: the PyPI wheel mediapipe==0.10.21
# (mediapipe/modules/pose_detection/pose_detection.tflite, Apache-2.0).
#
# Usage: bash scripts/convert_blazepose_detector.sh
set -euo pipefail

REPO="$(cd "$(dirname "$0")/.." && pwd)"
WORK="${BLAZEPOSE_WORK:-/tmp/blazepose_convert}"
PYTHON="${PYTHON:-python3.11}"
WHEEL_VERSION="0.10.21"
MODEL="mediapipe/modules/pose_detection/pose_detection.tflite"

mkdir -p "$WORK/src"
if [ ! -x "$WORK/venv/bin/python" ]; then
  "$PYTHON" -m venv "$WORK/venv"
  "$WORK/venv/bin/pip" install -q --upgrade "pip<25"
  "$WORK/venv/bin/pip" install -q "tensorflow-cpu==2.15.1" "tf2onnx==1.16.1" "onnx==1.16.2" \
    "onnxruntime==1.18.1" "numpy==1.26.4" "protobuf==3.20.3"
fi
if [ ! -f "$WORK/src/wheel/$MODEL" ]; then
  "$WORK/venv/bin/pip" download -q --no-deps "mediapipe==${WHEEL_VERSION}" -d "$WORK/src/wheel"
  (cd "$WORK/src/wheel" && "$WORK/venv/bin/python" -m zipfile -e mediapipe-*.whl . )
fi

"$WORK/venv/bin/python" "$REPO/scripts/convert_blazepose_detector.py" \
  --tflite "$WORK/src/wheel/$MODEL" --out-dir "$REPO/pacerplus/models" --wheel-version "$WHEEL_VERSION"
