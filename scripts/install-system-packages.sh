#!/usr/bin/env bash
# Debian/Ubuntu system libraries Qt (xcb) and VTK (Mesa) need, plus Xvfb for headless tests.
# Installs only what is missing; needs root (or sudo). Checked on a bare Debian 12.
set -euo pipefail
pkgs=(xvfb xauth libgl1 libglx-mesa0 libgl1-mesa-dri libegl1 libegl-mesa0 libglib2.0-0 libfontconfig1
      libdbus-1-3 libxcursor1 libxkbcommon-x11-0 libxcb-cursor0 libxcb-icccm4 libxcb-keysyms1 libxcb-image0
      libxcb-randr0 libxcb-render-util0 libxcb-shape0 libxcb-xfixes0 libxcb-xkb1 libxcb-shm0 libxcb-sync1
      libx11-xcb1)
if ! command -v apt-get >/dev/null 2>&1; then
  echo "install-system-packages: no apt-get here; install the equivalents of: ${pkgs[*]}" >&2
  exit 0
fi
missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
[ ${#missing[@]} -eq 0 ] && exit 0
SUDO=""
[ "$(id -u)" -ne 0 ] && SUDO="sudo"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
