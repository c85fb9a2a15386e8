#!/usr/bin/env bash
# Installs the Debian packages capstack needs (only the missing ones) and configures + builds a
# CMake preset.
#   scripts/setup.sh [--only TAG] [--no-build] [preset]     (default preset: release)
#   --only TAG   install only the packages tagged [TAG] in scripts/debian-packages.txt (e.g. build:
#                what compiling and running needs; docker/Dockerfile uses this with the docker preset)
#   --no-build   install the packages and stop
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
only=""
build=1
while [ $# -gt 0 ]; do
  case "$1" in
    --only) only="${2:?--only needs a tag}"; shift 2 ;;
    --no-build) build=0; shift ;;
    -*) echo "setup.sh: unknown option $1" >&2; exit 2 ;;
    *) break ;;
  esac
done
preset="${1:-release}"

mapfile -t wanted < <("$root/scripts/packages.sh" $only)
missing=()
for p in "${wanted[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "capstack setup: installing ${missing[*]}"
  sudo_cmd=""
  [ "$(id -u)" -eq 0 ] || sudo_cmd="sudo"
  $sudo_cmd apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo_cmd apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi
[ "$build" -eq 1 ] || exit 0

cd "$root"
cmake --preset "$preset" >/dev/null
cmake --build --preset "$preset"
