#!/usr/bin/env bash
# Sets everything up and runs capstack on the bundled demo robot.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
"$root/scripts/setup.sh" release
"$root/web/prepare.sh"   # the dashboard's npm dependencies (docs/dashboard.md)
exec "$root/build/release/bin/capstack-demo" "$root/models/reemh/scenario.json" "$@"
