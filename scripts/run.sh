#!/usr/bin/env bash
# Sets everything up and starts capstack-server on the bundled demo robot.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
"$root/scripts/setup.sh" release
"$root/web/prepare.sh"   # the dashboard's npm dependencies (docs/dashboard.md)
# The teleoperation server; it prints the URL to open (docs/server.md for its flags).
exec "$root/build/release/bin/capstack-server" --scenario "$root/models/reemh/scenario.json" "$@"
