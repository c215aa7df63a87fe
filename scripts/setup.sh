#!/usr/bin/env bash
# Installs everything usdfire needs on a fresh Debian 12 machine (idempotent).
#  - Debian packages: libllvm19 (Dr.Jit's LLVM backend), python3-openvdb (OpenVDB 10)
#  - a virtual environment .venv with the package and its test extra (editable)
#  - only the pyopenvdb extension linked into the venv (putting all of
#    /usr/lib/python3/dist-packages on the path would shadow the venv's numpy)
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3.11}

need_apt=()
[ -e /usr/lib/x86_64-linux-gnu/libLLVM-19.so ] || [ -e /usr/lib/llvm-19/lib/libLLVM.so ] || need_apt+=(libllvm19)
ls /usr/lib/python3/dist-packages/pyopenvdb*.so >/dev/null 2>&1 || need_apt+=(python3-openvdb)
if [ ${#need_apt[@]} -gt 0 ]; then
  SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO=sudo
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${need_apt[@]}"
fi

if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
stamp=.venv/.usdfire-installed
if [ ! -e "$stamp" ] || [ pyproject.toml -nt "$stamp" ]; then
  .venv/bin/python -m pip install -q --upgrade pip
  .venv/bin/python -m pip install -q -e ".[test]"
  touch "$stamp"
fi

site=$(.venv/bin/python -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')
so=$(ls /usr/lib/python3/dist-packages/pyopenvdb*.so | head -n1)
ln -sf "$so" "$site/$(basename "$so")"
.venv/bin/python -c 'import pyopenvdb, numpy; assert numpy.__version__ < "2"' \
  || { echo "setup: pyopenvdb does not import in .venv (numpy must be < 2)" >&2; exit 1; }
