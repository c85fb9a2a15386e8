#!/usr/bin/env bash
# The Docker runtime stage without a Docker engine: a minimal Debian 12 root (debootstrap
# --variant=minbase, the closest thing to debian:bookworm-slim) gets the staged tree and exactly
# the packages the runtime stage installs; then the server runs in it as the image's non-root
# user through the image's entrypoint, answers /healthz with the health check's tool, and
# capstack-tag-sequence (the demo client's renderer) runs. So a library missing from the derived
# runtime-packages.txt fails here. Prints the size of the result.
# Needs root (chroot) and debootstrap; downloads ~250 MB from the Debian mirror. Not run by CI.
#   docker/check_runtime.sh [BUILD_DIR [ROOT_DIR]]   (defaults: build/docker, a temporary directory)
# An existing ROOT_DIR made by an earlier run is reused (debootstrap is skipped).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
build="${1:-$root/build/docker}"
target="${2:-}"
fail() { echo "runtime check FAILED: $*" >&2; exit 1; }
[ "$(id -u)" = 0 ] || fail "needs root (chroot)"
command -v debootstrap >/dev/null || fail "needs debootstrap (apt-get install debootstrap)"
if [ -z "$target" ]; then target="$(mktemp -d "${TMPDIR:-/tmp}/capstack-runtime.XXXXXX")"; fi
chmod 755 "$target"   # the image's user must reach /
pid=""
cleanup() {
  [ -n "$pid" ] && kill "$pid" 2>/dev/null && wait "$pid" 2>/dev/null
  umount "$target/proc" 2>/dev/null || true
}
trap cleanup EXIT

fresh=0
if [ ! -x "$target/usr/bin/apt-get" ]; then
  fresh=1
  echo "== runtime check: debootstrap --variant=minbase bookworm $target"
  debootstrap --variant=minbase bookworm "$target" http://deb.debian.org/debian >/dev/null
  rm -rf "$target"/var/cache/apt/archives/*.deb
fi
base="$(du -sx --block-size=1M "$target" | cut -f1)"

echo "== runtime check: stage and install the runtime packages"
rm -rf "$target/opt/capstack"
"$root/docker/stage.sh" "$build" "$target/opt/capstack" >/dev/null
{ chroot "$target" apt-get update -qq &&
  chroot "$target" env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
    $(cat "$target/opt/capstack/runtime-packages.txt") $("$root/scripts/packages.sh" runtime); } > "$target/tmp/apt.log" 2>&1 ||
  { tail -n 20 "$target/tmp/apt.log"; fail "installing the runtime packages"; }
rm -rf "$target"/var/cache/apt/archives/*.deb "$target"/var/lib/apt/lists/*
chroot "$target" id capstack >/dev/null 2>&1 ||
  chroot "$target" useradd --system --uid 10001 --user-group --home-dir /opt/capstack --shell /usr/sbin/nologin capstack 2>/dev/null
missing="$(chroot "$target" sh -c 'for b in /opt/capstack/bin/*; do ldd "$b"; done' | grep "not found" || true)"
[ -z "$missing" ] || fail "libraries missing in the runtime root: $missing"

echo "== runtime check: the server as uid 10001 through the entrypoint"
mount -t proc proc "$target/proc"
port="$(python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')"
chroot --userspec=10001:10001 "$target" env CAPSTACK_BIND=127.0.0.1 CAPSTACK_PORT="$port" \
  CAPSTACK_TOKEN="check-$RANDOM" HOME=/opt/capstack /opt/capstack/entrypoint.sh > "$target/tmp/server.log" 2>&1 &
pid=$!
for _ in $(seq 1 60); do
  chroot "$target" curl -fsS "http://127.0.0.1:$port/healthz" >/dev/null 2>&1 && break
  kill -0 "$pid" 2>/dev/null || { cat "$target/tmp/server.log"; fail "the server exited"; }
  sleep 0.5
done
chroot "$target" curl -fsS "http://127.0.0.1:$port/healthz" >/dev/null || { cat "$target/tmp/server.log"; fail "no /healthz"; }
chroot --userspec=10001:10001 "$target" /opt/capstack/bin/capstack-tag-sequence \
  --scenario /opt/capstack/models/reemh/scenario.json --camera front --frames 2 --out /tmp/seq >/dev/null ||
  fail "capstack-tag-sequence does not run"
kill "$pid"; wait "$pid" || fail "the server did not exit cleanly"; pid=""
umount "$target/proc"

total="$(du -sx --block-size=1M "$target" | cut -f1)"
packages="$(chroot "$target" dpkg-query -W | wc -l)"
if [ "$fresh" = 1 ]; then
  echo "runtime root: ${total} MB, $packages packages (minbase ${base} MB; runtime packages and tree $((total - base)) MB)"
else
  echo "runtime root: ${total} MB, $packages packages (reused root)"
fi
echo "runtime check: OK ($target)"
