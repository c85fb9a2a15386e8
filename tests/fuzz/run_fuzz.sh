#!/usr/bin/env bash
# Builds the command-parser fuzz target with clang (libFuzzer + ASan + UBSan) and runs it for a
# bounded time.   tests/fuzz/run_fuzz.sh [seconds=60] [build dir=build/fuzz]
set -euo pipefail
root="$(cd "$(dirname "$0")/../.." && pwd)"
seconds="${1:-60}"
out="${2:-$root/build/fuzz}"
mkdir -p "$out/corpus"
cp -n "$root"/tests/fuzz/corpus/* "$out/corpus/" 2>/dev/null || true
bin="$out/command_parser_fuzz"
src=("$root/tests/fuzz/command_parser_fuzz.cpp" "$root/server/src/protocol/command.cpp")
if [ ! -x "$bin" ] || [ -n "$(find "${src[@]}" "$root/server/src/protocol/command.hpp" -newer "$bin")" ]; then
  echo "== building $bin"
  clang++ -std=c++20 -O1 -g -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined \
    -I"$root/server/src" "${src[@]}" -o "$bin"
fi
echo "== fuzzing the command parser for ${seconds} s"
UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 "$bin" -max_total_time="$seconds" -max_len=8192 -timeout=10 \
  -rss_limit_mb=2048 -print_final_stats=1 "$out/corpus"
