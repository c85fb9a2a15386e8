#!/bin/sh
# Starts capstack-server from the staged tree (docker/stage.sh): the image's entrypoint, and what
# docker/check.sh runs outside Docker.
#   CAPSTACK_BIND (default 0.0.0.0: reachable through the container's published port)
#   CAPSTACK_PORT (default 8080)
#   CAPSTACK_TOKEN  operator token (optional; passed in a config file, not on the command line)
#   CAPSTACK_SCENARIO (default models/reemh/scenario.json of the tree)
#   CAPSTACK_ROBOT  kinematic (default) or mujoco: the robot backend (docs/configuration.md,
#                   "Robot backends"; mujoco closes the loop on a MuJoCo physics simulation)
# Further arguments go to capstack-server (docs/server.md).
set -eu
here="$(cd "$(dirname "$0")" && pwd)"
case "${CAPSTACK_ROBOT:-kinematic}" in
  kinematic|mujoco) set -- --backend "${CAPSTACK_ROBOT:-kinematic}" "$@" ;;
  *) echo "capstack entrypoint: CAPSTACK_ROBOT must be kinematic or mujoco, not '${CAPSTACK_ROBOT}'" >&2; exit 2 ;;
esac
set -- --bind "${CAPSTACK_BIND:-0.0.0.0}" --port "${CAPSTACK_PORT:-8080}" \
  --scenario "${CAPSTACK_SCENARIO:-$here/models/reemh/scenario.json}" --web-root "$here/web" "$@"
if [ -n "${CAPSTACK_TOKEN:-}" ]; then
  umask 077
  config="$(mktemp "${TMPDIR:-/tmp}/capstack-token.XXXXXX")"
  escaped="$(printf '%s' "$CAPSTACK_TOKEN" | sed -e 's/\\/\\\\/g' -e 's/"/\\"/g')"
  printf '{"token": "%s"}\n' "$escaped" > "$config"
  set -- --config "$config" "$@"
fi
exec "$here/bin/capstack-server" "$@"
