#!/usr/bin/env bash
# Browser test of the Scout dashboard (headless Debian Chromium, driven by playwright-core).
#
#   SCOUT_URL=http://127.0.0.1:8080/?token=… tests/browser/run.sh   # against a running page
#   tests/browser/run.sh                                             # starts a server itself
#
# Without SCOUT_URL it starts `scout sim --http 127.0.0.1:PORT` ($SCOUT_BIN, or a debug
# build); SCOUT_BROWSER_SERVER=demo uses the telemetry crate's demo example (fabricated data)
# instead. The screenshot goes to
# ${CARGO_TARGET_DIR:-target}/browser/dashboard.png (or SCOUT_SCREENSHOT).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../.." && pwd)"
target="${CARGO_TARGET_DIR:-$root/target}"
export SCOUT_SCREENSHOT="${SCOUT_SCREENSHOT:-$target/browser/dashboard.png}"

if [ ! -x "${CHROMIUM:-/usr/bin/chromium}" ]; then
  echo "run.sh: needs Chromium: apt-get install -y chromium" >&2
  exit 1
fi
if [ ! -d "$here/node_modules/playwright-core" ]; then
  (cd "$here" && npm ci --no-audit --no-fund --loglevel=error)
fi

server_pid=""
cleanup() {
  if [ -n "$server_pid" ]; then
    kill "$server_pid" 2>/dev/null || true
    wait "$server_pid" 2>/dev/null || true
  fi
}
trap cleanup EXIT

if [ -z "${SCOUT_URL:-}" ]; then
  port="${SCOUT_PORT:-$(node -e "const s=require('net').createServer().listen(0,'127.0.0.1',()=>{console.log(s.address().port);s.close()})")}"
  mode="${SCOUT_BROWSER_SERVER:-auto}"
  cd "$root"
  [ "$mode" = auto ] && mode=sim
  log="$target/browser/server.log"
  mkdir -p "$target/browser"
  case "$mode" in
    sim)
      # SCOUT_BIN: a scout binary to use (.ci/run passes the debug one its test stage built;
      # the dashboard needs no optimised build). Otherwise build one.
      bin="${SCOUT_BIN:-}"
      if [ -z "$bin" ]; then
        cargo build -q -p scout
        bin="$target/debug/scout"
      fi
      # Recordings under target/, Foxglove on a free port: nothing left in the checkout,
      # no clash with a Scout already running on 8765.
      "$bin" sim --http "127.0.0.1:$port" \
        --set "record.dir=$target/browser/recordings" \
        --set "telemetry.foxglove_bind=127.0.0.1:0" >"$log" 2>&1 &
      ;;
    demo)
      cargo build -q -p scout-telemetry --example demo
      "$target/debug/examples/demo" --http "127.0.0.1:$port" >"$log" 2>&1 &
      ;;
    *) echo "run.sh: SCOUT_BROWSER_SERVER must be sim or demo" >&2; exit 2 ;;
  esac
  server_pid=$!
  echo "run.sh: started $mode (pid $server_pid) on 127.0.0.1:$port; log $log"
  for _ in $(seq 1 150); do
    if curl -fsS -o /dev/null "http://127.0.0.1:$port/api/state" 2>/dev/null; then break; fi
    if ! kill -0 "$server_pid" 2>/dev/null; then
      echo "run.sh: the server exited:" >&2; cat "$log" >&2; exit 1
    fi
    sleep 0.2
  done
  export SCOUT_URL="http://127.0.0.1:$port/"
  # The test pauses the server (SIGSTOP, then SIGCONT) to see the page notice a silent link.
  export SCOUT_SERVER_PID="$server_pid"
fi

cd "$here"
node dashboard.test.mjs
