#!/usr/bin/env bash
# The one list of Debian 12 packages argraph needs, plus the Python test tools.
# Idempotent: installs only what is missing; returns in seconds when everything is there.
# Usage: scripts/install-deps.sh [BUILD_DIR]   (run as root, or with sudo available)
set -euo pipefail

build_dir=${1:-build}

packages=(
  # toolchain
  build-essential cmake ninja-build pkg-config git clang-format python3 python3-venv python3-pip
  # images, calibration, markers, stereo
  libopencv-dev libopencv-contrib-dev opencv-doc
  # point clouds, nearest neighbours, least squares, pose solvers
  libpcl-dev libflann-dev libceres-dev libopengv-dev libeigen3-dev
  # headless rendering
  libegl-dev libgl-dev libegl-mesa0 libgl1-mesa-dri libepoxy-dev libglm-dev
  # models, simplification, collision
  libassimp-dev libmeshoptimizer-dev libfcl-dev
  # cameras
  libaravis-dev aravis-tools libcamera-dev libglib2.0-dev
  # messages, compression, launch files, CLI, logging
  libflatbuffers-dev flatbuffers-compiler libzstd-dev liblz4-dev libyaml-cpp-dev libcli11-dev
  libspdlog-dev libfmt-dev
  # multi-host
  cyclonedds-dev
  # tests, benchmarks and their peers
  libgtest-dev libgmock-dev libbenchmark-dev iceoryx libiceoryx-posh-dev libzmq3-dev
  # real test data (Middlebury Motorcycle) and its loader
  python3-skimage python3-numpy
)

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q '^install ok installed$'; then
    missing+=("$p")
  fi
done

SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO=sudo; fi

if [ ${#missing[@]} -gt 0 ]; then
  echo "install-deps: installing ${#missing[@]} Debian packages: ${missing[*]}"
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get update -q
  $SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
fi

# Python test tools (the reference MCAP reader) in a virtual environment under the build folder.
here=$(cd "$(dirname "$0")/.." && pwd)
venv="$build_dir/venv"
req="$here/scripts/requirements.txt"
stamp="$venv/.requirements.sha256"
want=$(sha256sum "$req" | cut -d' ' -f1)
if [ ! -x "$venv/bin/python" ] || [ "$(cat "$stamp" 2>/dev/null)" != "$want" ]; then
  echo "install-deps: creating Python environment $venv"
  mkdir -p "$build_dir"
  /usr/bin/python3 -m venv --system-site-packages "$venv"
  "$venv/bin/python" -m pip install -q --upgrade pip >/dev/null
  "$venv/bin/python" -m pip install -q -r "$req"
  echo "$want" >"$stamp"
fi
echo "install-deps: all dependencies present"
