#!/usr/bin/env bash
# Sets everything up and runs every test: the unit tests in the release build, the dashboard's
# browser tests and the Foxglove client tests against the release server, then the unit tests again under
# AddressSanitizer + UndefinedBehaviorSanitizer. Benchmarks are separate (scripts/bench.sh).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
cd "$root"
jobs="$(nproc)"

"$root/scripts/setup.sh" release
ctest --preset release -j "$jobs"

# Browser tests of the dashboard in headless Chromium against the release server (docs/dashboard.md).
"$root/web/prepare.sh"
node --test "$root/tests/browser/dashboard.test.mjs" "$root/tests/browser/skeleton.test.mjs"
# Layout at five window sizes, status consistency, missing npm modules (docs/dashboard.md).
node --test "$root/tests/browser/layout.test.mjs"
# The camera view with detected tags (docs/markers.md).
node --test "$root/tests/browser/camera.test.mjs"
# Robots with visual meshes (../shared, skipped when absent) and a measuring backend (MuJoCo).
node --test "$root/tests/browser/robots.test.mjs" "$root/tests/browser/backend.test.mjs"
# The headset mode with an emulated Quest 3 (iwer injected by the test; docs/xr.md).
node --test "$root/tests/browser/xr.test.mjs"
# The page's frame time and memory over a session with the full collision matrix (60 s by default).
node --test "$root/tests/browser/perf.test.mjs"

# The Foxglove WebSocket protocol, tested with Foxglove's own client library (docs/foxglove.md).
"$root/tests/foxglove/prepare.sh"
node --test "$root/tests/foxglove/foxglove.test.mjs"

# The Docker demo as far as CI can check it without an engine: compose file, Dockerfile sources,
# the image's build commands, the server and the demo client from the staged tree (README).
"$root/docker/check.sh"

"$root/scripts/setup.sh" asan
ctest --preset asan -j "$jobs"

# Bounded fuzz run (60 s in all) of the command parser and the camera-image parser (clang, libFuzzer + ASan + UBSan).
"$root/tests/fuzz/run_fuzz.sh" 60
