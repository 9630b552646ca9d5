#!/usr/bin/env bash
# The fleet page in headless Chromium (fleet_page.mjs, puppeteer-core pinned
# in package.json), twice against `fwav fleet-demo`:
#   1. no tokens, 4 vehicles: rows, map, HOLD; screenshot fleet-page.png
#   2. a tokens file, 2 vehicles: the page asks for a token, refuses one
#      without the operator scope, then works with the operator's
# Needs node/npm and chromium (Debian package `chromium`; installed by
# .ci/run when missing). Uses $FWAV_BIN (default target/debug/fwav, as
# `cargo test` builds it); screenshots go to $FWAV_ARTIFACTS (default
# target/ci-artifacts).
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
fwav=${FWAV_BIN:-$root/target/debug/fwav}
out=${FWAV_ARTIFACTS:-$root/target/ci-artifacts}
chromium=${CHROMIUM:-$(command -v chromium || command -v chromium-browser || true)}
[ -x "$fwav" ] || { echo "no fwav binary at $fwav (cargo build first, or set FWAV_BIN)"; exit 1; }
[ -n "$chromium" ] || { echo "chromium not found (apt-get install chromium, or set CHROMIUM)"; exit 1; }
mkdir -p "$out"
work=$(mktemp -d)
demo_pid=
cleanup() {
  if [ -n "$demo_pid" ]; then kill "$demo_pid" 2>/dev/null || true; wait "$demo_pid" 2>/dev/null || true; fi
  rm -rf "$work"
}
trap cleanup EXIT

if [ ! -d "$here/node_modules/puppeteer-core" ]; then
  (cd "$here" && npm ci --no-audit --no-fund --loglevel=error)
fi

# Starts fleet-demo with "$@" and sets $page_url from its "fleet page:" line.
start_demo() {
  : >"$work/demo.log"
  "$fwav" fleet-demo --listen 127.0.0.1:0 --admin-listen 127.0.0.1:0 \
    --duration-s 600 --log-filter warn "$@" 2>"$work/demo.log" &
  demo_pid=$!
  page_url=
  for _ in $(seq 1 600); do
    page_url=$(sed -n 's|^fleet page: \(http://[^ ]*/\) .*|\1|p' "$work/demo.log" | head -n 1)
    [ -n "$page_url" ] && break
    kill -0 "$demo_pid" 2>/dev/null || { cat "$work/demo.log"; echo "fleet-demo exited"; exit 1; }
    sleep 0.2
  done
  [ -n "$page_url" ] || { cat "$work/demo.log"; echo "fleet-demo did not start in 120 s"; exit 1; }
  echo "fleet-demo $* at $page_url"
}

stop_demo() {
  kill -INT "$demo_pid"
  wait "$demo_pid" || { echo "fleet-demo exited $?"; cat "$work/demo.log"; exit 1; }
  demo_pid=
}

echo "== 1. no tokens, 4 vehicles"
start_demo --vehicles 4
FLEET_URL=$page_url CHROMIUM=$chromium EXPECT_VEHICLES=4 SCREENSHOT="$out/fleet-page.png" \
  node "$here/fleet_page.mjs"
stop_demo

echo "== 2. tokens: the page asks, refuses a station's token, takes the operator's"
cat >"$work/tokens.toml" <<'EOF'
[[token]]
name = "station"
secret = "station-secret-0123456789"
scopes = ["plan", "control"]

[[token]]
name = "ops"
secret = "operator-secret-0123456789"
scopes = ["operator"]
EOF
start_demo --vehicles 2 --tokens "$work/tokens.toml" --token station-secret-0123456789
FLEET_URL=$page_url CHROMIUM=$chromium EXPECT_VEHICLES=2 SCREENSHOT="$out/fleet-page-tokens.png" \
  OPERATOR_TOKEN=operator-secret-0123456789 WRONG_TOKEN=station-secret-0123456789 \
  node "$here/fleet_page.mjs"
stop_demo
echo "browser tests passed; screenshots in $out"
