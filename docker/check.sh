#!/usr/bin/env bash
# What CI can verify of the Docker demo without a Docker engine (run by scripts/test.sh):
#   1. docker/docker-compose.yml is valid (`docker-compose config`, Debian's docker-compose), the
#      port is published on 127.0.0.1 only and the operator token is required from the environment;
#   2. every path docker/Dockerfile copies from the build context exists (and is not excluded by
#      .dockerignore);
#   3. the image's build runs as in the Dockerfile — scripts/setup.sh --only build docker,
#      web/prepare.sh, docker/stage.sh — into a temporary tree; the runtime packages it derives exist;
#   4. the server starts from that tree through the image's entrypoint (with a token), answers
#      /healthz with the tool the image's HEALTHCHECK uses, and the demo client (the compose demo
#      service's command) drives the robot through the public API for a while (docker/check_demo.py);
#   5. with CAPSTACK_ROBOT=mujoco (compose passes it to the server) the entrypoint starts the server
#      on the MuJoCo backend, whose state frames are measured; an unknown value is refused.
# When a Docker engine is available (`docker info` works) it also builds both images and runs the
# healthcheck in a container.
#   docker/check.sh [SECONDS]      (default 25 s of demo)
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
cd "$root"
seconds="${1:-25}"
step() { echo "== docker check: $*"; }
# Debian's Python (with python3-websockets), also when another python3 comes first on the PATH.
py=python3
[ -x /usr/bin/python3 ] && py=/usr/bin/python3
export CAPSTACK_PYTHON="$py"
fail() { echo "docker check FAILED: $*" >&2; exit 1; }

step "compose file"
unset CAPSTACK_HOST_PORT
export CAPSTACK_TOKEN="check-$RANDOM$RANDOM"
config="$(docker-compose -f docker/docker-compose.yml config)" || fail "docker-compose config"
grep -q "127.0.0.1:8080:8080" <<<"$config" || fail "the server port is not published on 127.0.0.1 only"
! grep -Eq "^\s*- (0\.0\.0\.0:)?8080:8080" <<<"$config" || fail "a port is published on every interface"
[ "$(grep -c "CAPSTACK_TOKEN: $CAPSTACK_TOKEN" <<<"$config")" -eq 2 ] || fail "both services take CAPSTACK_TOKEN from the environment"
if (unset CAPSTACK_TOKEN; docker-compose -f docker/docker-compose.yml config -q) 2>/dev/null; then
  fail "compose accepts a missing CAPSTACK_TOKEN"
fi
grep -q "CAPSTACK_ROBOT: kinematic" <<<"$(unset CAPSTACK_ROBOT; docker-compose -f docker/docker-compose.yml config)" ||
  fail "the server's robot backend is not kinematic by default"
grep -q "CAPSTACK_ROBOT: mujoco" <<<"$(CAPSTACK_ROBOT=mujoco docker-compose -f docker/docker-compose.yml config)" ||
  fail "CAPSTACK_ROBOT=mujoco does not reach the server"

step "Dockerfile COPY sources"
ignored=()
while read -r pat; do [ -n "$pat" ] && [[ "$pat" != \#* ]] && ignored+=("$pat"); done < .dockerignore
n=0
while read -r -a words; do
  [ "${words[0]:-}" = COPY ] || continue
  args=("${words[@]:1}")
  [[ "${args[0]}" == --from=* ]] && continue   # from a stage: checked by staging below
  for src in "${args[@]:0:${#args[@]}-1}"; do
    [ -e "$src" ] || fail "Dockerfile copies '$src', which does not exist"
    for pat in "${ignored[@]}"; do
      [ "$src" != "$pat" ] && [[ "$src" != "$pat"/* ]] || fail "Dockerfile copies '$src', excluded by .dockerignore ($pat)"
    done
    n=$((n + 1))
  done
done < docker/Dockerfile
echo "$n sources exist"

step "build as in the image (scripts/setup.sh --only build docker, web/prepare.sh, docker/stage.sh)"
scripts/setup.sh --only build docker
web/prepare.sh
tree="$(mktemp -d "${TMPDIR:-/tmp}/capstack-docker-check.XXXXXX")"
server_pid="" demo_pid=""
cleanup() {
  for pid in $demo_pid $server_pid; do kill "$pid" 2>/dev/null || true; done
  wait 2>/dev/null || true
  rm -rf "$tree"
}
trap cleanup EXIT
docker/stage.sh build/docker "$tree/capstack"
demo=1
if [ ! -f clients/replay.py ] || [ ! -f models/reemh/demo_motion.jsonl ]; then
  demo=0
  echo "docker check: NOT VERIFIED — clients/replay.py or models/reemh/demo_motion.jsonl is missing, the demo client cannot run"
fi
for f in bin/capstack-server bin/capstack-tag-sequence web/index.html web/node_modules/three/build/three.module.js \
         models/reemh/scenario.json entrypoint.sh demo-client.sh; do
  [ -e "$tree/capstack/$f" ] || fail "the staged tree lacks $f"
done
[ ! -e "$tree/capstack/web/node_modules/playwright-core" ] || fail "test tools in the staged tree"
# Every three.js addon the dashboard's modules import is shipped.
for addon in $(grep -ho "three/addons/[^'\"]*" web/src/*.js | sort -u); do
  [ -f "$tree/capstack/web/node_modules/three/examples/jsm/${addon#three/addons/}" ] || fail "the staged dashboard lacks $addon"
done
[ -s "$tree/capstack/runtime-packages.txt" ] || fail "no runtime packages derived"
for p in $(cat "$tree/capstack/runtime-packages.txt") $(scripts/packages.sh runtime) $(scripts/packages.sh demo); do
  apt-cache show "$p" >/dev/null 2>&1 || fail "runtime package $p is not a Debian package"
done
echo "runtime packages: $(tr '\n' ' ' < "$tree/capstack/runtime-packages.txt")"

step "the server through the image's entrypoint, and the demo client against it"
port="$("$py" -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')"
CAPSTACK_BIND=127.0.0.1 CAPSTACK_PORT="$port" "$tree/capstack/entrypoint.sh" > "$tree/server.log" 2>&1 &
server_pid=$!
for _ in $(seq 1 120); do
  curl -fsS "http://127.0.0.1:$port/healthz" >/dev/null 2>&1 && break
  kill -0 "$server_pid" 2>/dev/null || { cat "$tree/server.log"; fail "the server exited"; }
  sleep 0.5
done
curl -fsS "http://127.0.0.1:$port/healthz" >/dev/null || { cat "$tree/server.log"; fail "no /healthz"; }
for path in "" src/main.js node_modules/three/build/three.module.js node_modules/three/build/three.core.js \
            node_modules/three/examples/jsm/controls/TransformControls.js; do
  curl -fsS -o /dev/null "http://127.0.0.1:$port/$path" || fail "the server does not serve the dashboard's /$path"
done
grep -q "operator token required" "$tree/server.log" || { cat "$tree/server.log"; fail "the token from CAPSTACK_TOKEN is not in force"; }
! grep -q -- "$CAPSTACK_TOKEN" <<<"$(ps -o args= -p "$server_pid")" || fail "the token is on the server's command line"

if [ "$demo" = 1 ]; then
  # Does the server take camera images (the marker half of the demo)? Post one rendered frame.
  "$tree/capstack/bin/capstack-tag-sequence" --scenario "$tree/capstack/models/reemh/scenario.json" --camera front \
    --frames 1 --out "$tree/probe" >/dev/null
  code="$(curl -s -o /dev/null -w '%{http_code}' -X POST -H 'Content-Type: image/png' -H "Authorization: Bearer $CAPSTACK_TOKEN" \
    --data-binary @"$(ls "$tree"/probe/frames/*.png | head -n1)" "http://127.0.0.1:$port/api/cameras/front/image")"
  objects=()
  if [ "${code:0:1}" = 2 ]; then
    echo "the server takes camera images: the demo must also show the detected tag as an object"
  else
    echo "docker check: NOT VERIFIED — the server answers $code to a camera image; the demo replays the motion only"
    objects=(--no-objects)
    export CAPSTACK_DEMO_TAGS=0
  fi
  CAPSTACK_URL="ws://127.0.0.1:$port/ws" CAPSTACK_DEMO_DIR="$tree/demo" "$tree/capstack/demo-client.sh" > "$tree/demo.log" 2>&1 &
  demo_pid=$!
  if ! "$py" docker/check_demo.py --url "ws://127.0.0.1:$port/ws" --seconds "$seconds" "${objects[@]}"; then
    echo "--- demo client"; cat "$tree/demo.log"; echo "--- server"; tail -n 40 "$tree/server.log"
    fail "the demo did not drive the robot"
  fi
  kill -0 "$demo_pid" 2>/dev/null || { cat "$tree/demo.log"; fail "the demo client exited early"; }
  kill "$demo_pid"; wait "$demo_pid" 2>/dev/null || true; demo_pid=""
fi
kill "$server_pid"; wait "$server_pid" || fail "the server did not exit cleanly"; server_pid=""

step "the server on MuJoCo through the entrypoint (CAPSTACK_ROBOT=mujoco)"
CAPSTACK_ROBOT=mujoco CAPSTACK_BIND=127.0.0.1 CAPSTACK_PORT="$port" "$tree/capstack/entrypoint.sh" > "$tree/server-mujoco.log" 2>&1 &
server_pid=$!
for _ in $(seq 1 120); do
  curl -fsS "http://127.0.0.1:$port/healthz" >/dev/null 2>&1 && break
  kill -0 "$server_pid" 2>/dev/null || { cat "$tree/server-mujoco.log"; fail "the MuJoCo server exited"; }
  sleep 0.5
done
sleep 1
grep -q '"name":"MuJoCo' <<<"$(curl -fsS "http://127.0.0.1:$port/api/model")" || { cat "$tree/server-mujoco.log"; fail "the backend is not MuJoCo"; }
grep -q '"measured":true' <<<"$(curl -fsS "http://127.0.0.1:$port/api/state")" || fail "the MuJoCo robot does not measure"
kill "$server_pid"; wait "$server_pid" || fail "the MuJoCo server did not exit cleanly"; server_pid=""
grep -q "must be kinematic or mujoco" <<<"$(CAPSTACK_ROBOT=nonsense "$tree/capstack/entrypoint.sh" 2>&1 || true)" ||
  fail "the entrypoint accepts an unknown CAPSTACK_ROBOT"

if docker info >/dev/null 2>&1; then
  step "Docker engine found: building the images"
  docker build -f docker/Dockerfile --target runtime -t capstack:check .
  docker build -f docker/Dockerfile --target demo -t capstack-demo:check .
  cid="$(docker run -d -e CAPSTACK_TOKEN capstack:check)"
  trap 'docker rm -f "$cid" >/dev/null 2>&1 || true; cleanup' EXIT
  for _ in $(seq 1 60); do
    [ "$(docker inspect -f '{{.State.Health.Status}}' "$cid")" = healthy ] && break
    sleep 1
  done
  [ "$(docker inspect -f '{{.State.Health.Status}}' "$cid")" = healthy ] || fail "the container is not healthy"
  [ "$(docker exec "$cid" id -u)" != 0 ] || fail "the server runs as root"
else
  step "no Docker engine: the images themselves were not built"
fi
echo "docker check: OK"
