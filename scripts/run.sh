#!/usr/bin/env bash
# Sets everything up and runs capstack on the bundled demo robot.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
"$root/scripts/setup.sh" release
exec "$root/build/release/bin/capstack-demo" "$root/models/reemh/scenario.json" "$@"
