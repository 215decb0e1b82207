#!/usr/bin/env bash
# Debian packages for headless rendering: EGL with Mesa (libegl1 + libgl1-mesa-dri), or OSMesa
# (libosmesa6) as the fallback. A no-op when either backend's packages are present; otherwise
# installs them (as root, with apt-get) or says what is missing. Never fails the build: the
# renderer reports a one-line error (and the render tests skip, saying why) if GL cannot be had.
set -uo pipefail
have() { dpkg -s "$1" >/dev/null 2>&1; }

# -- Interactive viewer (tensegrity-mj view; tests/test_viewer.py runs it under Xvfb). An X server
# (xvfb), Mesa's GL drivers, and the X libraries that the GLFW bundled with the glfw wheel loads
# at run time. Installed when missing (as root, with apt-get); otherwise the viewer test skips
# and says why.
viewer_need=(xvfb libgl1 libgl1-mesa-dri libx11-6 libxext6 libxrandr2 libxinerama1 libxcursor1 libxi6 libxkbcommon0)
viewer_missing=()
for p in "${viewer_need[@]}"; do have "$p" || viewer_missing+=("$p"); done
if [ ${#viewer_missing[@]} -gt 0 ]; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
    if ! { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${viewer_missing[@]}" >/dev/null; }; then
      echo "could not install ${viewer_missing[*]} for the viewer test (apt-get failed)" >&2
    fi
  else
    echo "missing packages for the viewer test: ${viewer_missing[*]} (install them with apt-get as root)" >&2
  fi
fi
# -- end of the viewer block
if { have libegl1 && have libgl1-mesa-dri; } || have libosmesa6; then
  exit 0
fi
need=(libegl1 libgl1-mesa-dri libosmesa6)
if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
  if ! { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${need[@]}" >/dev/null; }; then
    echo "could not install ${need[*]} for headless rendering (apt-get failed)" >&2
  fi
else
  echo "missing packages for headless rendering: ${need[*]} (install them with apt-get as root)" >&2
fi
exit 0
