#!/usr/bin/env bash
# Installs siloflow's dependencies from Debian's packages (only what is missing,
# quietly) and builds the project into build/ (Release). Idempotent.
# --tests also installs what only the tests use: Chromium (the monitor page is
# tested in a real headless browser), systemd-analyze (the deploy unit files),
# clang-format (the sources are checked against .clang-format) and LIGGGHTS with
# Open MPI (a study of real LIGGGHTS runs under mpirun, tests/integration/test_liggghts.cpp).
set -euo pipefail
cd "$(dirname "$0")/.."
with_tests=0
for a in "$@"; do
  case "$a" in
    --tests) with_tests=1 ;;
    *) echo "setup: unknown option $a (known: --tests)" >&2; exit 2 ;;
  esac
done

packages=(cmake g++ make pkg-config
          libhdf5-dev hdf5-tools zlib1g-dev libzmq3-dev cppzmq-dev libsodium-dev libxxhash-dev libeigen3-dev libhwy-dev
          libtomlplusplus-dev libcli11-dev nlohmann-json3-dev libspdlog-dev
          libgtest-dev libgmock-dev
          libcpp-httplib-dev
          python3-numpy python3-h5py python3-matplotlib)
((with_tests)) && packages+=(chromium fonts-liberation systemd clang-format liggghts openmpi-bin)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
  echo "setup: installing ${missing[*]}"
  SUDO=""
  [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi

jobs=$(nproc 2>/dev/null || echo 2)
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release >/dev/null
if ! cmake --build build -j"$jobs" >build/setup-build.log 2>&1; then
  grep -E "error|Error" -A3 build/setup-build.log | head -40 >&2
  echo "setup: build failed (full log: build/setup-build.log)" >&2
  exit 1
fi
echo "setup: built build/siloflow"
