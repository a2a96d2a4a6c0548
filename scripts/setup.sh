#!/usr/bin/env bash
# Installs everything the project needs on a fresh Debian machine, then returns fast when nothing changed:
# the GL libraries for headless MuJoCo rendering (EGL and OSMesa) and chromium, a virtual environment in .venv,
# the package.
set -euo pipefail
cd "$(dirname "$0")/.."

# chromium: headless, it opens vp2-eval's HTML report in the tests (every image must load)
SYSTEM_PACKAGES="libegl1 libegl-mesa0 libgl1-mesa-dri libopengl0 libosmesa6 chromium"
installed_count=$(dpkg-query -W -f='${Status}\n' $SYSTEM_PACKAGES 2>/dev/null | grep -c " installed" || true)
if [ "$installed_count" -lt 6 ]; then
  echo "setup: installing system packages: $SYSTEM_PACKAGES"
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq $SYSTEM_PACKAGES >/dev/null
fi

VENV=.venv
STAMP="$VENV/.installed-$(cat pyproject.toml scripts/setup.sh | sha1sum | cut -c1-12)"
if [ ! -f "$STAMP" ]; then
  [ -x "$VENV/bin/python" ] || python3 -m venv "$VENV"
  "$VENV/bin/pip" install -q --upgrade pip
  # torch first and pinned: the CPU wheel; an unpinned torch pulled in by a dependency would be a multi-GB CUDA build.
  "$VENV/bin/pip" install -q "torch==2.13.0"
  "$VENV/bin/pip" install -q -e ".[test,ray]"  # the test suite checks the Ray backend too
  # RoboDesk's MJCF assets only: its own code needs the old `gym`, which the project does not use.
  "$VENV/bin/pip" install -q --no-deps "robodesk==1.0.0"
  # robosuite pulls GUI opencv-python; the headless build must own the cv2 package on a machine without a display.
  "$VENV/bin/pip" uninstall -q -y opencv-python 2>/dev/null || true
  "$VENV/bin/pip" install -q --force-reinstall --no-deps "opencv-python-headless==4.11.0.86"
  rm -f "$VENV"/.installed-*
  touch "$STAMP"
fi
