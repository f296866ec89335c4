#!/usr/bin/env bash
# Create or reuse a venv with the pinned requirements and make `synergist` importable from it
# (a .pth pointing at .venv/src, where `synergist` links to this checkout).
# BPY_VERSION=4.2.23 (say) makes .venv-bpy42 with that Blender instead of requirements.txt's.
set -euo pipefail
cd "$(dirname "$0")/.."
PYTHON=${PYTHON:-python3.11}
command -v "$PYTHON" >/dev/null || PYTHON=python3
venv=.venv
reqs=requirements.txt
# Blender 5.1+ (bpy 5.1, 5.2 LTS) is built for Python 3.13 and ships NumPy 2: such a venv is made
# with a 3.13 interpreter (on PATH, or pyenv's) and NUMPY_PY313 instead of requirements.txt's numpy.
NUMPY_PY313=2.3.5
python313() {
  if command -v python3.13 >/dev/null && python3.13 -c 'import sys' >/dev/null 2>&1; then echo python3.13; return; fi
  for p in "$(pyenv root 2>/dev/null)"/versions/3.13*/bin/python3.13 /root/.pyenv/versions/3.13*/bin/python3.13; do
    [ -x "$p" ] && { echo "$p"; return; }
  done
  echo "setup_venv: Blender $BPY_VERSION needs Python 3.13; none found (install python3.13 or pyenv's 3.13)" >&2
  exit 1
}
if [ -n "${BPY_VERSION:-}" ]; then
  venv=".venv-bpy$(echo "$BPY_VERSION" | cut -d. -f1-2 | tr -d .)"
  reqs="$venv/requirements.txt"
  major_minor=$(echo "$BPY_VERSION" | cut -d. -f1-2)
  if [ "$(printf '%s\n5.1\n' "$major_minor" | sort -V | head -1)" = "5.1" ]; then
    PYTHON=$(python313)
    [ -x "$venv/bin/python" ] || "$PYTHON" -m venv "$venv"
    mkdir -p "$venv"
    { grep -v '^bpy==\|^numpy==' requirements.txt; echo "numpy==$NUMPY_PY313"; echo "bpy==$BPY_VERSION"; } > "$reqs"
  else
    [ -x "$venv/bin/python" ] || "$PYTHON" -m venv "$venv"
    { grep -v '^bpy==' requirements.txt; echo "bpy==$BPY_VERSION"; } > "$reqs"
  fi
fi
stamp="$venv/.reqs-installed"
if [ ! -x "$venv/bin/python" ]; then
  "$PYTHON" -m venv "$venv"
fi
if [ ! -f "$stamp" ] || ! cmp -s "$reqs" "$stamp"; then
  "$venv/bin/python" -m pip install -q --disable-pip-version-check -r "$reqs"
  cp "$reqs" "$stamp"
fi
mkdir -p .venv/src
ln -sfn "$(pwd)" .venv/src/synergist
site=$("$venv/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')
echo "$(pwd)/.venv/src" > "$site/synergist-dev.pth"
# bpy needs a few X/GL client libraries even in background mode; install them if missing.
if ! "$venv/bin/python" -c 'import bpy' >/dev/null 2>&1; then
  echo "bpy does not import; installing the system libraries it needs" >&2
  if command -v apt-get >/dev/null && [ "$(id -u)" = 0 ]; then
    apt-get update -qq && apt-get install -y -qq libxrender1 libxxf86vm1 libxfixes3 libxi6 \
      libxkbcommon0 libsm6 libgl1 libegl1 libxkbcommon-x11-0 libx11-6 >/dev/null
  else
    echo "install: libxrender1 libxxf86vm1 libxfixes3 libxi6 libxkbcommon0 libsm6 libgl1 libegl1" >&2
  fi
  "$venv/bin/python" -c 'import bpy' || { echo "bpy still does not import" >&2; exit 1; }
fi
