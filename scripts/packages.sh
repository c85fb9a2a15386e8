#!/usr/bin/env bash
# Prints the Debian packages of scripts/debian-packages.txt, optionally only those with a tag.
#   scripts/packages.sh            all packages
#   scripts/packages.sh build      only the [build] ones
set -euo pipefail
list="$(dirname "$0")/debian-packages.txt"
tag="${1:-}"
sed -e 's/#.*//' "$list" | while read -r name tags; do
  [ -n "$name" ] || continue
  if [ -z "$tag" ] || [[ "$tags" == *"[$tag]"* ]]; then echo "$name"; fi
done
