#!/usr/bin/env bash
# Prepares the dashboard: fetches its npm dependencies (three.js; playwright-core for the browser
# tests) into web/node_modules when they are missing or older than web/package-lock.json.
# No build step: the server serves web/ as it is (docs/dashboard.md).
set -euo pipefail
web="$(cd "$(dirname "$0")" && pwd)"
stamp="$web/node_modules/.package-lock.json"
if [ ! -f "$stamp" ] || [ "$web/package-lock.json" -nt "$stamp" ]; then
  command -v npm >/dev/null || { echo "capstack: npm is missing (scripts/setup.sh installs it)" >&2; exit 1; }
  echo "capstack: npm ci in web/"
  (cd "$web" && npm ci --no-audit --no-fund --loglevel=error)
fi
