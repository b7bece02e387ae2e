#!/usr/bin/env bash
# Regenerate pacerplus/io/waymo_v1/frame_pb2.py from frame.proto (a dev-time step: the generated
# module is committed, and pacerplus needs only the `protobuf` runtime, never protoc).
#
# protoc comes from the grpcio-tools PyPI package, installed into a throwaway folder so the
# project's venv keeps its own protobuf:  scripts/compile_waymo_v1_proto.sh [PYTHON]
# The generated code states the protobuf version it was made with; keep pyproject.toml's
# `protobuf>=` bound at or below the runtime it needs (the script prints it).
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
python="${1:-$here/.venv/bin/python}"
tools="$(mktemp -d)"
trap 'rm -rf "$tools"' EXIT
"$python" -m pip install --quiet --target "$tools" grpcio-tools
cd "$here"  # the descriptor's file name is the repository path (unique in protobuf's default pool)
PYTHONPATH="$tools" "$python" -m grpc_tools.protoc --proto_path=. --python_out=. pacerplus/io/waymo_v1/frame.proto
out=pacerplus/io/waymo_v1/frame_pb2.py
echo "generated with protobuf $(sed -n 's/^# Protobuf Python Version: //p' "$out"); runtime here: \
$("$python" -c 'import google.protobuf as p; print(p.__version__)')"
echo "wrote $here/$out"
