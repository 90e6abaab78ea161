#!/usr/bin/env bash
# Installs every Debian package teleintent needs (only those missing), then
# configures and builds a Release tree in build/ (override with BUILD_DIR).
#   scripts/setup.sh            install + build
#   scripts/setup.sh --deps     install only
#   scripts/setup.sh --bench    also the benchmark/development packages (BENCH_PKGS), then build
#   scripts/setup.sh --fuzz     also clang and libFuzzer (FUZZ_PKGS, scripts/fuzz.sh), then build
#   scripts/setup.sh --list     print the package lists (core+ROS, bench, fuzz), install nothing
# Installs with --no-install-recommends: a package is here either because the
# build or a command needs it, or it is reached through Depends of one that is
# (scripts/check_deps.sh proves that on every CI run). docs/development.md
# explains each group.
set -euo pipefail
cd "$(dirname "$0")/.."

PKGS=(
  # core: toolchain, libraries the build includes and links, programs the commands run
  build-essential cmake pkg-config ccache git
  libtorch-dev libgloo-dev libopenblas0-pthread libopenblas-dev
  libopencv-dev libhdf5-dev libcli11-dev libspdlog-dev libfmt-dev catch2 libyaml-cpp-dev nlohmann-json3-dev
  libminizip-dev
  gnuplot-nox time
  # ROS 1 (import rosbag, the teleintent_ros node and its roscore test)
  libroscpp-dev librosbag-storage-dev libconsole-bridge-dev libtopic-tools-dev libstd-msgs-dev libgeometry-msgs-dev
  libsensor-msgs-dev libvisualization-msgs-dev python3-roslaunch
)
# benchmarks and development only: the PyTorch-Python references of `bench`
# and scripts/bench_*.sh, and the scripts that regenerate test fixtures and
# reference values. Commands that need them skip those rows with a message.
BENCH_PKGS=(
  python3-torch python3-h5py python3-numpy python3-scipy
)
# the fuzz targets (tests/fuzz, scripts/fuzz.sh; .ci/run replays their corpus):
# clang with libFuzzer's and the sanitizers' runtimes
FUZZ_PKGS=(
  clang-14 libclang-rt-14-dev
)
mode=${1:-}
case "$mode" in
  ""|--deps|--bench|--fuzz) ;;
  --list) echo "${PKGS[*]}"; echo "${BENCH_PKGS[*]}"; echo "${FUZZ_PKGS[*]}"; exit 0 ;;
  *) echo "setup.sh: unknown option '$mode' (expected --deps, --bench, --fuzz or --list)" >&2; exit 2 ;;
esac
[ "$mode" = "--bench" ] && PKGS+=("${BENCH_PKGS[@]}")
[ "$mode" = "--fuzz" ] && PKGS+=("${FUZZ_PKGS[@]}")
missing=()
for p in "${PKGS[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "[setup] installing: ${missing[*]}"
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
else
  echo "[setup] all packages present"
fi
# libtorch reaches BLAS through libblas.so.3: make sure OpenBLAS serves it
# (the reference BLAS is ~13x slower for LSTM training, BRIEF §6).
blas=$(readlink -f /usr/lib/x86_64-linux-gnu/libblas.so.3 2>/dev/null || true)
case "$blas" in
  *openblas*) ;;
  *) echo "[setup] warning: libblas.so.3 is $blas, not OpenBLAS (see update-alternatives --config libblas.so.3-x86_64-linux-gnu)" >&2 ;;
esac
[ "$mode" = "--deps" ] && exit 0

BUILD_DIR=${BUILD_DIR:-build}
JOBS=${JOBS:-$(nproc)}
cmake -S . -B "$BUILD_DIR" -DCMAKE_BUILD_TYPE=Release -DPython3_EXECUTABLE=/usr/bin/python3 >/dev/null
cmake --build "$BUILD_DIR" -j "$JOBS"
