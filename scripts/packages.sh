#!/usr/bin/env bash
# Prints the Debian packages of scripts/debian-packages.txt, optionally only those with a tag.
#   scripts/packages.sh            all packages
#   scripts/packages.sh build      only the [build] ones
# Packages marked if-missing:CMD are left out when CMD is already on the PATH.
set -euo pipefail
list="$(dirname "$0")/debian-packages.txt"
tag="${1:-}"
sed -e 's/#.*//' "$list" | while read -r name tags; do
  [ -n "$name" ] || continue
  if [[ "$tags" =~ if-missing:([^[:space:]]+) ]] && command -v "${BASH_REMATCH[1]}" >/dev/null 2>&1; then continue; fi
  if [ -z "$tag" ] || [[ "$tags" == *"[$tag]"* ]]; then echo "$name"; fi
done
