#!/usr/bin/env bash
# Builds the fuzz targets with clang (libFuzzer + ASan + UBSan) and runs them for a bounded total
# time: two thirds for the command parser, one third for the camera-image header parser and
# decoder.   tests/fuzz/run_fuzz.sh [total seconds=60] [build dir=build/fuzz]
set -euo pipefail
root="$(cd "$(dirname "$0")/../.." && pwd)"
seconds="${1:-60}"
out="${2:-$root/build/fuzz}"
command_seconds=$((seconds * 2 / 3))
image_seconds=$((seconds - command_seconds))
flags=(-std=c++20 -O1 -g -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined)

# build NAME SOURCES... -- EXTRA FLAGS...: rebuilds build/fuzz/NAME when a source or header is newer.
build() {
  local name="$1"; shift
  local srcs=() extra=()
  while [ "$1" != "--" ]; do srcs+=("$1"); shift; done
  shift
  extra=("$@")
  local bin="$out/$name"
  if [ ! -x "$bin" ] || [ -n "$(find "${srcs[@]}" "${deps[@]}" -newer "$bin")" ]; then
    echo "== building $bin"
    clang++ "${flags[@]}" "${srcs[@]}" "${extra[@]}" -o "$bin"
  fi
}

# run NAME SECONDS MAX_LEN CORPUS_SOURCE
run() {
  local name="$1" secs="$2" max_len="$3" seeds="$4"
  mkdir -p "$out/corpus_$name"
  cp -n "$seeds"/* "$out/corpus_$name/" 2>/dev/null || true
  echo "== fuzzing $name for ${secs} s"
  UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 "$out/$name" -max_total_time="$secs" -max_len="$max_len" -timeout=10 \
    -rss_limit_mb=2048 -print_final_stats=1 "$out/corpus_$name"
}

mkdir -p "$out"
deps=("$root/server/src/protocol/command.hpp")
build command_parser_fuzz "$root/tests/fuzz/command_parser_fuzz.cpp" "$root/server/src/protocol/command.cpp" -- \
  -I"$root/server/src"
perception="$root/perception"
deps=("$perception/include/capstack/perception/image_header.hpp" "$perception/include/capstack/perception/image_decoder.hpp")
build image_header_fuzz "$root/tests/fuzz/image_header_fuzz.cpp" "$perception/src/image_header.cpp" \
  "$perception/src/image_decoder.cpp" -- -I"$perception/include" -isystem /usr/include/opencv4 \
  -lopencv_imgcodecs -lopencv_core -ljpeg -lz

run command_parser_fuzz "$command_seconds" 8192 "$root/tests/fuzz/corpus"
run image_header_fuzz "$image_seconds" 16384 "$root/tests/fuzz/corpus_image"
