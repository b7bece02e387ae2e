# Sourced by scripts/convert_blazepose.sh and scripts/convert_blazepose_detector.sh: the one pinned
# throwaway conversion venv under /tmp (never the project's) and the mediapipe wheel both convert from.
# Sets WORK, PYTHON, WHEEL_VERSION; defines blazepose_venv and blazepose_wheel.

WORK="${BLAZEPOSE_WORK:-/tmp/blazepose_convert}"
PYTHON="${PYTHON:-python3.11}"
WHEEL_VERSION="0.10.21"

# Create $WORK/venv with the pinned converter packages (once; reused by both scripts).
blazepose_venv() {
  mkdir -p "$WORK/src"
  if [ ! -x "$WORK/venv/bin/python" ]; then
    "$PYTHON" -m venv "$WORK/venv"
    "$WORK/venv/bin/pip" install -q --upgrade "pip<25"
    "$WORK/venv/bin/pip" install -q "tensorflow-cpu==2.15.1" "tf2onnx==1.16.1" "onnx==1.16.2" \
      "onnxruntime==1.18.1" "numpy==1.26.4" "protobuf==3.20.3"
  fi
}

# Download and unpack mediapipe==$WHEEL_VERSION into $WORK/src/wheel unless $WORK/src/wheel/$1 exists.
blazepose_wheel() {
  if [ ! -f "$WORK/src/wheel/$1" ]; then
    "$WORK/venv/bin/pip" download -q --no-deps "mediapipe==${WHEEL_VERSION}" -d "$WORK/src/wheel"
    (cd "$WORK/src/wheel" && "$WORK/venv/bin/python" -m zipfile -e mediapipe-*.whl . )
  fi
}
