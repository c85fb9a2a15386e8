#!/usr/bin/env bash
# Installs a built capstack into a scratch prefix and builds tests/install/consumer against it twice,
# with find_package(capstack) and with pkg-config; both programs must load the installed bundled
# robot and print the same link poses.
#   tests/install/run.sh BUILD_DIR
set -euo pipefail
build="$(cd "${1:?usage: run.sh BUILD_DIR}" && pwd)"
here="$(cd "$(dirname "$0")" && pwd)"
scratch="$(mktemp -d)"
trap 'rm -rf "$scratch"' EXIT
prefix="$scratch/prefix"

cmake --install "$build" --prefix "$prefix" >/dev/null
urdf="$prefix/share/capstack/models/reemh/reemh.urdf"
test -f "$urdf" || { echo "install: $urdf missing"; exit 1; }

cmake -S "$here/consumer" -B "$scratch/cmake" -G Ninja -DCMAKE_BUILD_TYPE=Release \
  -DCMAKE_PREFIX_PATH="$prefix" >/dev/null
cmake --build "$scratch/cmake" >/dev/null
"$scratch/cmake/capstack_consumer" "$urdf" >"$scratch/cmake.txt"

pc_dir="$(dirname "$(find "$prefix" -name capstack.pc)")"
# shellcheck disable=SC2046  # pkg-config's output is a list of words
c++ -O1 -o "$scratch/pkgconfig_consumer" "$here/consumer/main.cpp" \
  $(PKG_CONFIG_PATH="$pc_dir" pkg-config --cflags --libs --static capstack)
"$scratch/pkgconfig_consumer" "$urdf" >"$scratch/pkgconfig.txt"

head -1 "$scratch/cmake.txt"
lines="$(wc -l <"$scratch/cmake.txt")"
[ "$lines" -gt 10 ] || { echo "install: the consumer printed only $lines lines"; exit 1; }
diff "$scratch/cmake.txt" "$scratch/pkgconfig.txt" || { echo "install: CMake and pkg-config builds differ"; exit 1; }
echo "install: find_package(capstack) and pkg-config builds agree on $((lines - 1)) link poses"
