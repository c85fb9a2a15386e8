#!/usr/bin/env bash
# Server benchmark (not part of the test run): builds the release preset, starts capstack-server
# on a free port and runs capstack-server-bench against it.   server/bench/run_bench.sh [bench args]
set -euo pipefail
root="$(cd "$(dirname "$0")/../.." && pwd)"
build="${CAPSTACK_BUILD:-$root/build/release}"
if [ -z "${CAPSTACK_BUILD:-}" ]; then "$root/scripts/setup.sh" release; fi
log="$(mktemp)"
"$build/bin/capstack-server" --port 0 ${CAPSTACK_SERVER_ARGS:-} >"$log" 2>&1 &
pid=$!
trap 'kill -INT $pid 2>/dev/null; wait $pid 2>/dev/null; rm -f "$log"' EXIT
for _ in $(seq 100); do grep -q "listening on" "$log" && break; sleep 0.1; done
port="$(grep -o 'http://127.0.0.1:[0-9]*' "$log" | head -1 | cut -d: -f3)"
echo "== capstack-server pid $pid port $port ($(nproc) cores)"
"$build/bin/capstack-server-bench" --port "$port" --pid "$pid" "$@"
