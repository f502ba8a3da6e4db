#!/usr/bin/env bash
# System packages the project needs, installed only when missing (Debian; needs root).
set -euo pipefail
# libegl1 + Mesa (libegl-mesa0, libgl1-mesa-dri): offscreen MuJoCo rendering through EGL.
# The FFmpeg 5 libraries: torchcodec decodes LeRobot dataset videos with them.
needed=(python3-venv libegl1 libegl-mesa0 libgl1-mesa-dri libgl1
        libavutil57 libavcodec59 libavformat59 libavdevice59 libavfilter8 libswscale6 libswresample4)
missing=()
for pkg in "${needed[@]}"; do
  dpkg -s "$pkg" >/dev/null 2>&1 || missing+=("$pkg")
done
# python3 -m venv may work without Debian's python3-venv (e.g. pyenv's Python): then skip it.
if python3 -c "import venv, ensurepip" >/dev/null 2>&1; then
  missing=("${missing[@]/python3-venv}")
fi
missing=($(printf '%s\n' "${missing[@]}" | grep -v '^$' || true))
if [ ${#missing[@]} -gt 0 ]; then
  echo "installing system packages: ${missing[*]}"
  if [ "$(id -u)" -ne 0 ]; then
    echo "error: need root to install ${missing[*]} (or install them yourself)" >&2
    exit 1
  fi
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${missing[@]}"
fi
