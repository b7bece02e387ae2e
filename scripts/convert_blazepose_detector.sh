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
# shellcheck source=scripts/blazepose_env.sh
source "$REPO/scripts/blazepose_env.sh"
MODEL="mediapipe/modules/pose_detection/pose_detection.tflite"

blazepose_venv
blazepose_wheel "$MODEL"

"$WORK/venv/bin/python" "$REPO/scripts/convert_blazepose_detector.py" \
  --tflite "$WORK/src/wheel/$MODEL" --out-dir "$REPO/pacerplus/models" --wheel-version "$WHEEL_VERSION"
