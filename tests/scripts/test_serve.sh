#!/usr/bin/env bash
# scripts/serve starts colonyd (after a set-up that is a no-op on a built tree), answers over
# HTTP, and stops cleanly on SIGTERM; the docker recipe calls these same scripts.
# Only bash's /dev/tcp is used as a client: nothing beyond what scripts/setup installs.
set -euo pipefail
root=$1
tmp=$(mktemp -d)
trap 'kill -9 $pid 2>/dev/null || true; rm -rf "$tmp"' EXIT

fail() { echo "FAIL: $*"; [ -f "$tmp/log" ] && cat "$tmp/log"; exit 1; }

http_get() {  # http_get PORT PATH -> the whole response on stdout
  exec 3<>"/dev/tcp/127.0.0.1/$1"
  printf 'GET %s HTTP/1.0\r\nHost: 127.0.0.1\r\n\r\n' "$2" >&3
  cat <&3
  exec 3<&-
}

# The docker recipe builds with scripts/setup and starts with scripts/serve.
grep -q '^RUN scripts/setup' "$root/docker/Dockerfile" || fail "Dockerfile does not build with scripts/setup"
grep -q '^ENTRYPOINT \["scripts/serve"\]' "$root/docker/Dockerfile" || fail "Dockerfile does not start scripts/serve"
grep -q 'dockerfile: docker/Dockerfile' "$root/docker/compose.yaml" || fail "compose.yaml does not build docker/Dockerfile"
grep -q ':/data' "$root/docker/compose.yaml" || fail "compose.yaml has no data volume"

"$root/scripts/serve" --port 0 --port-file "$tmp/port" --data-dir "$tmp/data" >"$tmp/log" 2>&1 &
pid=$!
for _ in $(seq 1 600); do [ -s "$tmp/port" ] && break; sleep 0.1; done
[ -s "$tmp/port" ] || fail "scripts/serve did not start colonyd"
port=$(cat "$tmp/port")
http_get "$port" /health | grep -q '"status":"ok"' || fail "/health did not answer ok"
http_get "$port" /processes | grep -q '"id":"strip2d"' || fail "/processes does not list strip2d"
[ -f "$tmp/data/jobs.sqlite" ] || fail "no job store in the data dir"
kill -TERM $pid
rc=0
wait $pid || rc=$?
[ $rc -eq 0 ] || fail "colonyd exited with $rc after SIGTERM"
grep -q "colonyd stopped" "$tmp/log" || fail "no clean stop in the log"
echo "scripts/serve: started on port $port, answered, stopped cleanly"
