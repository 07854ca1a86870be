#!/usr/bin/env bash
# Installs what toftracer needs on Debian 12 (as root, or with sudo), then
# configures and builds it in ./build: scripts/setup.sh [TARGET...] builds only
# the named targets (scripts/corner_demo.sh: toftracer), else everything.
# Safe to run again: it skips what is there.
set -euo pipefail
cd "$(dirname "$0")/.."

DEB_PACKAGES=(build-essential cmake pkg-config python3 python3-pip
  ocl-icd-opencl-dev opencl-c-headers pocl-opencl-icd clinfo
  libopenexr-dev libglm-dev doctest-dev libcli11-dev libfmt-dev libtiff-dev libpng-dev zlib1g-dev libhdf5-dev libssl-dev ffmpeg
  librandom123-dev clang libclang-rt-14-dev ccache
  slurmctld slurmd slurm-client munge)
PY_PACKAGES=(numpy matplotlib pytest h5py openexr OpenImageIO)

missing=()
for p in "${DEB_PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  SUDO=""
  [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  echo "setup: installing ${missing[*]}"
  $SUDO env DEBIAN_FRONTEND=noninteractive apt-get update -qq
  $SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi
if ! python3 -c "import numpy, matplotlib, pytest, h5py, OpenEXR, OpenImageIO" 2>/dev/null; then
  echo "setup: installing Python packages ${PY_PACKAGES[*]}"
  python3 -m pip install -q "${PY_PACKAGES[@]}" 2>/dev/null ||
    python3 -m pip install -q --break-system-packages "${PY_PACKAGES[@]}"
fi
# y-tal (NLOS reconstruction: scripts/nlos_reconstruct.py, tests/python/test_nlos.py). Its
# dependency nptyping asks for numpy < 2, which OpenImageIO above does not allow, so y-tal and
# nptyping go in without their dependencies and y-tal's others by name (toftracer.nlos.import_tal
# gives nptyping numpy 2's removed aliases).
YTAL_PACKAGES=(y-tal==0.20.0 nptyping==2.5.0)
YTAL_DEPS=(dill imageio==2.25.1 Pillow==10.3.0 numba pyvista psutil PyYAML scipy tqdm)
if ! python3 -c "import importlib.util as u, sys; sys.exit(any(u.find_spec(m) is None for m in ('tal', 'nptyping', 'yaml', 'scipy', 'numba', 'dill', 'pyvista', 'imageio', 'tqdm', 'psutil')))" 2>/dev/null; then
  echo "setup: installing ${YTAL_PACKAGES[*]}"
  { python3 -m pip install -q "${YTAL_DEPS[@]}" && python3 -m pip install -q --no-deps "${YTAL_PACKAGES[@]}"; } 2>/dev/null ||
    { python3 -m pip install -q --break-system-packages "${YTAL_DEPS[@]}" &&
      python3 -m pip install -q --break-system-packages --no-deps "${YTAL_PACKAGES[@]}"; }
fi
# The Python package (readers, CW-ToF post-processing, plots), editable.
if ! python3 -c "import toftracer" 2>/dev/null; then
  python3 -m pip install -q -e python/ 2>/dev/null || python3 -m pip install -q --break-system-packages -e python/
fi
# ccache keys paths relative to the checkout, so clones in other folders share its cache.
export CCACHE_BASEDIR="${CCACHE_BASEDIR:-$PWD}"
launcher=()
command -v ccache >/dev/null && launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache -DCMAKE_C_COMPILER_LAUNCHER=ccache)
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release "${launcher[@]}" >/dev/null
targets=()
for t in "$@"; do targets+=(--target "$t"); done
cmake --build build -j"$(nproc)" "${targets[@]}"
