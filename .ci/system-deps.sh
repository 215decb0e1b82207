#!/usr/bin/env bash
# Debian packages for headless rendering: EGL with Mesa (libegl1 + libgl1-mesa-dri), or OSMesa
# (libosmesa6) as the fallback. A no-op when either backend's packages are present; otherwise
# installs them (as root, with apt-get) or says what is missing. Never fails the build: the
# renderer reports a one-line error (and the render tests skip, saying why) if GL cannot be had.
set -uo pipefail
have() { dpkg -s "$1" >/dev/null 2>&1; }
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
