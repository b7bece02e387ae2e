#!/usr/bin/env bash
# Set up pacerplus on a fresh Debian machine: system packages, a virtual environment,
# torch==2.13.0 (CPU build) first, then the project with its test and cluster extras.
# Idempotent: skips whatever is already there.
set -euo pipefail
VENV="${1:-.venv}"
cd "$(dirname "$0")/.."

DEB_PACKAGES=(libusb-1.0-0 libosmesa6 libegl1 libgl1 ffmpeg chromium)
missing=()
for pkg in "${DEB_PACKAGES[@]}"; do
  dpkg -s "$pkg" >/dev/null 2>&1 || missing+=("$pkg")
done
if [ "${#missing[@]}" -gt 0 ]; then
  if [ "$(id -u)" -ne 0 ]; then
    echo "setup: missing Debian packages ${missing[*]}; run as root or install them" >&2
    exit 1
  fi
  echo "setup: installing Debian packages: ${missing[*]}"
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

if [ ! -x "$VENV/bin/python" ]; then
  echo "setup: creating virtual environment $VENV"
  python3 -m venv "$VENV"
fi
PY="$VENV/bin/python"
"$PY" -m pip install -q --upgrade pip
# torch first, at the one version whose CPU build is on this machine's disk.
"$PY" -c "import torch" 2>/dev/null || "$PY" -m pip install -q "torch==2.13.0"
"$PY" -m pip install -q -e ".[test,cluster]"  # cluster: the SLURM / Kubernetes executor plugins the profiles name
echo "setup: done ($("$PY" -c 'import pacerplus; print(pacerplus.__version__)'))"
