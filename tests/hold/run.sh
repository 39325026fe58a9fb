#!/usr/bin/env bash
# Hold test of the dashboard: `scout sim` with its dashboard on a free port, 500 half-open
# HTTP connections held against it, an e-stop through the dashboard API while they are held,
# and the process's RSS (VmRSS) after they are gone, within +25 % or +8 MB of its baseline.
# The figures are printed. The test is crates/scout-telemetry/tests/hold.rs (ignored by a
# plain `cargo test`); the server's log goes to ${CARGO_TARGET_DIR:-target}/hold/server.log.
#
#   tests/hold/run.sh                             # builds the debug scout binary if needed
#   SCOUT_BIN=target/debug/scout tests/hold/run.sh
set -euo pipefail
root="$(cd "$(dirname "$0")/../.." && pwd)"
cd "$root"
target="${CARGO_TARGET_DIR:-$root/target}"
if [ -z "${SCOUT_BIN:-}" ]; then
  cargo build -q -p scout --bin scout
  SCOUT_BIN="$target/debug/scout"
fi
export SCOUT_BIN
cargo test -q -p scout-telemetry --test hold -- --ignored --nocapture
