#!/usr/bin/env bash
# Runs the Python, Go and TypeScript client tests against a real fwav server.
#
#   clients/test.sh                 # start target/debug/fwav serve on a free loopback port
#   FWAV_BIN=path/to/fwav clients/test.sh
#   FWAV_ADDR=127.0.0.1:50051 clients/test.sh    # use a server already running
#   clients/test.sh python go       # only some languages
#
# Needs clients/tools.sh to have run. The server it starts is stopped on exit.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/.." && pwd)"
langs=("$@")
[ ${#langs[@]} -gt 0 ] || langs=(python go typescript)

server_pid=""
logfile=""
cleanup() {
  if [ -n "$server_pid" ] && kill -0 "$server_pid" 2>/dev/null; then
    kill -TERM "$server_pid" 2>/dev/null || true
    for _ in $(seq 1 50); do kill -0 "$server_pid" 2>/dev/null || break; sleep 0.1; done
    kill -KILL "$server_pid" 2>/dev/null || true
    wait "$server_pid" 2>/dev/null || true
  fi
  [ -z "$logfile" ] || rm -f "$logfile"
}
trap cleanup EXIT

max_sessions=7   # non-default, so the tests can see the flag in GetServerInfo
if [ -z "${FWAV_ADDR:-}" ]; then
  bin="${FWAV_BIN:-$root/target/debug/fwav}"
  [ -x "$bin" ] || { echo "test.sh: $bin not found: cargo build --locked (or set FWAV_BIN)" >&2; exit 1; }
  logfile="$(mktemp)"
  # Port 0: the server picks a free loopback port and logs it.
  "$bin" --log-format json --log warn,fwav::server=info serve \
    --listen 127.0.0.1:0 --max-sessions "$max_sessions" --shutdown-grace-s 2 2>"$logfile" &
  server_pid=$!
  for _ in $(seq 1 100); do
    FWAV_ADDR="$(sed -n 's/.*"fwav server listening","addr":"\([^"]*\)".*/\1/p' "$logfile" | head -n1)"
    [ -n "$FWAV_ADDR" ] && break
    kill -0 "$server_pid" 2>/dev/null || { cat "$logfile" >&2; echo "test.sh: server exited" >&2; exit 1; }
    sleep 0.1
  done
  [ -n "$FWAV_ADDR" ] || { cat "$logfile" >&2; echo "test.sh: server did not report its address" >&2; exit 1; }
  "$bin" health --addr "http://$FWAV_ADDR" --timeout-s 10 >/dev/null
  export FWAV_EXPECT_MAX_CONTROL_SESSIONS="$max_sessions"
  echo "test.sh: fwav serve (pid $server_pid) on $FWAV_ADDR"
fi
export FWAV_ADDR

for lang in "${langs[@]}"; do
  case "$lang" in
    python)
      echo "== python (pytest)"
      py="$here/python/.venv/bin/python"
      # Install the package itself (not editable) so the test imports what a user gets.
      "$py" -m pip install --quiet --disable-pip-version-check --no-deps --no-build-isolation \
        --force-reinstall "$here/python" >/dev/null
      rm -rf "$here/python/build"
      (cd "$here/python" && "$py" -m pytest -q -p no:cacheprovider)
      ;;
    go)
      echo "== go (go test)"
      (cd "$here/go" && go vet ./... && go test -count=1 ./...)
      ;;
    typescript)
      echo "== typescript (node --test)"
      (cd "$here/typescript" && rm -rf dist && npx --no-install tsc -p tsconfig.json && node --test dist/test/*.test.js)
      ;;
    *) echo "test.sh: unknown language $lang" >&2; exit 2 ;;
  esac
done
