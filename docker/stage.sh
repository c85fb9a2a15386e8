#!/usr/bin/env bash
# Assembles what the Docker image ships into DEST, from a build (scripts/setup.sh --only build
# docker) and the prepared dashboard (web/prepare.sh):
#   DEST/bin/          capstack-server, capstack-tag-sequence (stripped)
#   DEST/web/          the dashboard (index.html, styles.css, src/, three.js only — no test tools)
#   DEST/models/       scenarios, robot models, the recorded demo motion
#   DEST/clients/      the example teleop clients (clients/replay.py)
#   DEST/entrypoint.sh, DEST/demo-client.sh
#   DEST/runtime-packages.txt  the Debian packages that provide the shared libraries the binaries
#                      link (ldd → dpkg -S), i.e. what the runtime image must install.
# docker/Dockerfile runs it in the build stage; docker/check.sh runs it outside Docker and runs
# the server and the demo client from DEST, so the layout the image uses is the one CI tests.
#   docker/stage.sh [BUILD_DIR] DEST        (BUILD_DIR default: build/docker)
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
if [ $# -eq 2 ]; then build="$1"; dest="$2"; else build="$root/build/docker"; dest="${1:?usage: stage.sh [BUILD_DIR] DEST}"; fi
case "$build" in /*) ;; *) build="$PWD/$build" ;; esac

[ -x "$build/bin/capstack-server" ] || { echo "stage.sh: $build/bin/capstack-server missing (scripts/setup.sh --only build docker)" >&2; exit 1; }
[ -f "$root/web/node_modules/three/build/three.module.js" ] || { echo "stage.sh: three.js missing (web/prepare.sh)" >&2; exit 1; }

rm -rf "$dest"
mkdir -p "$dest/bin" "$dest/web/node_modules/three/build" "$dest/web/node_modules/three/examples" "$dest/models" "$dest/clients"
bins=("$build/bin/capstack-server")
[ -x "$build/bin/capstack-tag-sequence" ] && bins+=("$build/bin/capstack-tag-sequence")
for b in "${bins[@]}"; do
  cp "$b" "$dest/bin/"
  strip --strip-debug "$dest/bin/$(basename "$b")"
done

cp -r "$root/web/index.html" "$root/web/styles.css" "$root/web/src" "$dest/web/"
# three.js: the ES module build the import map names (and the core it imports), and the addons.
cp "$root/web/node_modules/three/package.json" "$root/web/node_modules/three/LICENSE" "$dest/web/node_modules/three/"
cp "$root/web/node_modules/three/build/three.module.js" "$root/web/node_modules/three/build/three.core.js" "$dest/web/node_modules/three/build/"
cp -r "$root/web/node_modules/three/examples/jsm" "$dest/web/node_modules/three/examples/"
cp -r "$root/models/." "$dest/models/"
if [ -d "$root/clients" ]; then
  cp -r "$root/clients/." "$dest/clients/"
  find "$dest/clients" -name __pycache__ -prune -exec rm -rf {} +
fi
cp "$root/docker/entrypoint.sh" "$root/docker/demo-client.sh" "$dest/"

# Runtime libraries: every shared library the binaries load, mapped to the package that owns it.
# (Debian 12 has a merged /usr, so a library may be registered under /lib or /usr/lib.)
owner() {
  local f="$1" real
  real="$(readlink -f "$f")"
  for cand in "$f" "$real" "/usr$f" "/usr$real" "${f#/usr}" "${real#/usr}"; do
    dpkg-query -S "$cand" 2>/dev/null | head -n1 | cut -d: -f1 && return 0
  done
  echo "stage.sh: no package owns $f" >&2
  return 1
}
{
  for b in "${bins[@]}"; do
    ldd "$b" | awk '/=> \//{print $3} /^\s*\/[^ ]+ \(/{print $1}'
  done | sort -u | while read -r lib; do owner "$lib"; done
} | sort -u > "$dest/runtime-packages.txt"
echo "staged into $dest: ${#bins[@]} binaries, runtime packages: $(tr '\n' ' ' < "$dest/runtime-packages.txt")"
