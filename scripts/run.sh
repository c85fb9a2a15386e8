#!/usr/bin/env bash
# Sets everything up and starts capstack-server on the bundled demo robot.
#   scripts/run.sh [--robot kinematic|mujoco] [server flags...]
# --robot mujoco runs the robot as a MuJoCo physics simulation (docs/configuration.md, "Robot
# backends"); the default is the scenario's backend (kinematic).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
robot=()
if [[ "${1:-}" == "--robot" ]]; then
  [[ $# -ge 2 ]] || { echo "usage: $0 [--robot kinematic|mujoco] [server flags...]" >&2; exit 2; }
  robot=(--backend "$2")
  shift 2
fi
"$root/scripts/setup.sh" release
"$root/web/prepare.sh"   # the dashboard's npm dependencies (docs/dashboard.md)
# The teleoperation server; it prints the URL to open (docs/server.md for its flags).
exec "$root/build/release/bin/capstack-server" --scenario "$root/models/reemh/scenario.json" "${robot[@]}" "$@"
