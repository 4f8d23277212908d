#!/usr/bin/env bash
# Installs the Debian packages that building, testing and benchmarking traad need.
# Idempotent: packages already present are not touched and apt is not called at all.
# Works as root or through sudo.
#
#   scripts/install-deps.sh           build, test, demo and the C++ benchmarks (and the Python package)
#                                     (clang-14 and libclang-rt-14-dev: libFuzzer for tests/fuzz)
#   scripts/install-deps.sh --bench   also python3-torch, the PyTorch baseline of `make bench`
#   scripts/install-deps.sh --sumo    also SUMO 1.15 (sumo, sumo-tools), for `make test-sumo`
set -euo pipefail

packages=(
  g++ cmake ninja-build ccache make
  libeigen3-dev libsundials-dev doctest-dev libbenchmark-dev
  python3 python3-matplotlib python3-numpy
  pybind11-dev python3-dev python3-pytest
  openmpi-bin libopenmpi-dev
  clang-14 libclang-rt-14-dev
)
for arg in "$@"; do
  case "$arg" in
    --bench) packages+=(python3-torch) ;;
    --sumo) packages+=(sumo sumo-tools) ;;
    *) echo "install-deps: unknown option $arg (known: --bench, --sumo)" >&2; exit 2 ;;
  esac
done

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#packages[@]} packages present"
  exit 0
fi

if [ "$(id -u)" -eq 0 ]; then
  sudo_cmd=()
elif command -v sudo >/dev/null 2>&1; then
  sudo_cmd=(sudo)
else
  echo "install-deps: need root or sudo to install: ${missing[*]}" >&2
  exit 1
fi

echo "install-deps: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
"${sudo_cmd[@]}" apt-get update -qq
"${sudo_cmd[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}"
