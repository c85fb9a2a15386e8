#!/usr/bin/env bash
# Builds the release preset and runs every benchmark (Google Benchmark), each side by side with
# its reference in the same run. Extra arguments go to every benchmark binary.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
"$root/scripts/setup.sh" release
for b in "$root"/build/release/bin/bench_*; do
  echo "== $(basename "$b")"
  "$b" --benchmark_counters_tabular=true "$@"
done
