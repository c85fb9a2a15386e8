#!/bin/sh
# The demo teleop client of docker/docker-compose.yml (and docker/check.sh): renders a marker image
# sequence of an AprilTag moving towards the right arm (capstack-tag-sequence), then replays it
# merged with the recorded demo motion (models/reemh/demo_motion.jsonl: body-tracker skeleton
# frames) through the public WebSocket API with clients/replay.py, in a loop.
#   CAPSTACK_URL   (default ws://server:8080/ws, the compose service)
#   CAPSTACK_TOKEN operator token, when the server requires one
#   CAPSTACK_CAMERA (default front), CAPSTACK_DEMO_FRAMES (default 120), CAPSTACK_DEMO_DIR (default $TMPDIR)
#   CAPSTACK_PYTHON (default python3: a Python 3 with Debian's python3-websockets)
#   CAPSTACK_DEMO_TAGS=0 replays the motion only (a server without camera support)
# Further arguments go to replay.py (e.g. --speed 0.5).
set -eu
here="$(cd "$(dirname "$0")" && pwd)"
url="${CAPSTACK_URL:-ws://server:8080/ws}"
work="${CAPSTACK_DEMO_DIR:-$(mktemp -d "${TMPDIR:-/tmp}/capstack-demo.XXXXXX")}"
scenario="$here/models/reemh/scenario.json"

set -- --url "$url" --loop "$@" "$here/models/reemh/demo_motion.jsonl"
if [ "${CAPSTACK_DEMO_TAGS:-1}" != 0 ]; then
  "$here/bin/capstack-tag-sequence" --scenario "$scenario" --camera "${CAPSTACK_CAMERA:-front}" \
    --frames "${CAPSTACK_DEMO_FRAMES:-120}" --out "$work/tags"
  set -- "$@" "$work/tags/recording.jsonl"
fi
[ -z "${CAPSTACK_TOKEN:-}" ] || set -- --token "$CAPSTACK_TOKEN" "$@"
exec "${CAPSTACK_PYTHON:-python3}" "$here/clients/replay.py" "$@"
