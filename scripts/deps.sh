#!/usr/bin/env bash
# The one list of the project's Debian 12 packages. Installs whatever is missing with apt-get.
# Usage: scripts/deps.sh            (build, test and demo dependencies)
set -euo pipefail

PACKAGES=(
  # toolchain
  build-essential g++ cmake make pkg-config git
  clang libclang-rt-14-dev        # sanitizers and libFuzzer targets
  # libraries
  libopencv-dev                   # imgproc, calib3d, imgcodecs, videoio (CMake config only ships here)
  libeigen3-dev
  libzxing-dev                    # QR decoding (Debian's OpenCV has no quirc)
  libqrencode-dev                 # QR encoding
  libcairo2-dev                   # PDF / SVG / PNG vector output
  nlohmann-json3-dev libcli11-dev libyaml-cpp-dev
  libgtest-dev libgmock-dev googletest libbenchmark-dev
  libapriltag-dev                 # peer detector in evaluations and benchmarks
  pybind11-dev python3-dev        # the Python module (python/)
  python3-pytest python3-numpy    # its tests (tests/python)
  # tools used by tests and reports
  gnuplot-nox                     # plots
  poppler-utils                   # pdftoppm / pdfinfo: tests render the generated PDF back
)

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  exit 0
fi

echo "deps: installing ${#missing[@]} missing Debian packages: ${missing[*]}" >&2
SUDO=""
if [ "$(id -u)" -ne 0 ]; then
  if command -v sudo >/dev/null 2>&1; then SUDO="sudo"; else
    echo "deps: need root (or sudo) to install: ${missing[*]}" >&2; exit 1
  fi
fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >&2
