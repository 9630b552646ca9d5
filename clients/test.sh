#!/usr/bin/env bash
# Runs the Python, Go and TypeScript client tests against a real fwav server.
#
#   clients/test.sh                  # start target/debug/fwav serve on a free loopback port
#   FWAV_BIN=path/to/fwav clients/test.sh
#   FWAV_ADDR=127.0.0.1:50051 clients/test.sh    # use a server already running
#   clients/test.sh python go        # only some languages
#
# Needs clients/tools.sh to have run. Every server it starts is stopped on exit.
set -euo pipefail
trap 'echo "test.sh: line $LINENO: command failed (exit $?)" >&2' ERR
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/.." && pwd)"
py="$here/python/.venv/bin/python"

targets=(real)
langs=()
for arg in "$@"; do
  case "$arg" in
    python | go | typescript) langs+=("$arg") ;;
    *) echo "usage: clients/test.sh [python] [go] [typescript]" >&2; exit 2 ;;
  esac
done
[ ${#langs[@]} -gt 0 ] || langs=(python go typescript)

server_pid=""
logfile="$(mktemp)"
stop_server() {
  if [ -n "$server_pid" ] && kill -0 "$server_pid" 2>/dev/null; then
    kill -TERM "$server_pid" 2>/dev/null || true
    for _ in $(seq 1 50); do kill -0 "$server_pid" 2>/dev/null || break; sleep 0.1; done
    kill -KILL "$server_pid" 2>/dev/null || true
  fi
  [ -z "$server_pid" ] || wait "$server_pid" 2>/dev/null || true
  server_pid=""
}
trap 'stop_server; rm -f "$logfile"' EXIT

max_sessions=7 # non-default, so the tests can see the flag in GetServerInfo

# start_server KIND: starts it on a free loopback port (port 0: it picks one
# and logs it) and exports FWAV_ADDR.
start_server() {
  local pattern
  : >"$logfile"
  if [ "$1" = real ]; then
    local bin="${FWAV_BIN:-$root/target/debug/fwav}"
    [ -x "$bin" ] || { echo "test.sh: $bin not found: cargo build --locked (or set FWAV_BIN)" >&2; exit 1; }
    "$bin" --log-format json --log-filter warn,fwav::server=info serve \
      --listen 127.0.0.1:0 --admin-listen off --max-sessions "$max_sessions" --shutdown-grace-s 2 2>"$logfile" &
    pattern='s/.*"fwav server listening","addr":"\([^"]*\)".*/\1/p'
  fi
  server_pid=$!
  FWAV_ADDR=""
  for _ in $(seq 1 100); do
    FWAV_ADDR="$(sed -n "$pattern" "$logfile" | head -n1)"
    [ -n "$FWAV_ADDR" ] && break
    kill -0 "$server_pid" 2>/dev/null || { cat "$logfile" >&2; echo "test.sh: $1 server exited" >&2; exit 1; }
    sleep 0.1
  done
  [ -n "$FWAV_ADDR" ] || { cat "$logfile" >&2; echo "test.sh: $1 server did not report its address" >&2; exit 1; }
  export FWAV_ADDR FWAV_EXPECT_MAX_CONTROL_SESSIONS="$max_sessions"
  echo "test.sh: $1 server (pid $server_pid) on $FWAV_ADDR"
}

prepared=""
failed=()
prepare() { # once per language: install / build what its tests import
  case " $prepared " in *" $1 "*) return ;; esac
  prepared="$prepared $1"
  case "$1" in
    python)
      # Install the package itself (not editable): the tests import what a user gets.
      "$py" -m pip install --quiet --disable-pip-version-check --no-deps --no-build-isolation \
        --force-reinstall "$here/python" >/dev/null
      rm -rf "$here/python/build" "$here"/python/src/*.egg-info
      ;;
    go) (cd "$here/go" && go vet ./...) ;;
    typescript) # the library (dist/, as published), then the tests and examples (build/)
      (cd "$here/typescript" && rm -rf dist build && npx --no-install tsc -p tsconfig.build.json &&
        npx --no-install tsc -p tsconfig.dev.json) ;;
  esac
}

for target in "${targets[@]}"; do
  if [ "$target" = real ] && [ -n "${FWAV_ADDR:-}" ] && [ -z "$server_pid" ] && [ "${#targets[@]}" = 1 ]; then
    echo "test.sh: using the server at $FWAV_ADDR"
    export FWAV_ADDR
  else
    start_server "$target"
  fi
  for lang in "${langs[@]}"; do
    echo "== $lang against the $target server"
    prepare "$lang"
    rc=0
    case "$lang" in
      python) (cd "$here/python" && "$py" -m pytest -q -p no:cacheprovider) || rc=$? ;;
      go) (cd "$here/go" && go test -count=1 ./...) || rc=$? ;;
      typescript) (cd "$here/typescript" && node --test build/test/*.test.js) || rc=$? ;;
    esac
    [ "$rc" = 0 ] || failed+=("$lang against the $target server (exit $rc)")
  done
  stop_server
done

if [ ${#failed[@]} -gt 0 ]; then
  printf 'test.sh: FAILED: %s\n' "${failed[@]}" >&2
  exit 1
fi
echo "test.sh: all client tests passed (${langs[*]} against: ${targets[*]})"
