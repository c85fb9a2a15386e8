#!/usr/bin/env bash
# Sets everything up and runs every test: the unit tests in the release build, then again under
# AddressSanitizer + UndefinedBehaviorSanitizer. Benchmarks are separate (scripts/bench.sh).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
cd "$root"
jobs="$(nproc)"

"$root/scripts/setup.sh" release
ctest --preset release -j "$jobs"

"$root/scripts/setup.sh" asan
ctest --preset asan -j "$jobs"
