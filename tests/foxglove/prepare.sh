#!/usr/bin/env bash
# Prepares the Foxglove client tests: fetches their npm dependencies (@foxglove/ws-protocol, ws)
# into tests/foxglove/node_modules when they are missing or older than package-lock.json.
set -euo pipefail
dir="$(cd "$(dirname "$0")" && pwd)"
stamp="$dir/node_modules/.package-lock.json"
if [ ! -f "$stamp" ] || [ "$dir/package-lock.json" -nt "$stamp" ]; then
  command -v npm >/dev/null || { echo "capstack: npm is missing (scripts/setup.sh installs it)" >&2; exit 1; }
  echo "capstack: npm ci in tests/foxglove/"
  (cd "$dir" && npm ci --no-audit --no-fund --loglevel=error)
fi
