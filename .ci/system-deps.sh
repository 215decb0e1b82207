#!/usr/bin/env bash
# Debian packages for headless rendering (EGL with Mesa, OSMesa as fallback); no-op when present.
set -euo pipefail
need=()
for pkg in libegl1 libgl1-mesa-dri libosmesa6; do
  dpkg -s "$pkg" >/dev/null 2>&1 || need+=("$pkg")
done
if [ ${#need[@]} -gt 0 ]; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${need[@]}" >/dev/null
  else
    echo "missing packages for headless rendering: ${need[*]} (install them with apt-get as root)" >&2
  fi
fi
