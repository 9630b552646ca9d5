#!/usr/bin/env bash
# Paced TrackControl load against a release server, one line per run.
#   benches/load/paced.sh 1x500 250x100 1000x100      # SESSIONSxHZ ...
#   WATCHERS=10 REPS=4 benches/load/paced.sh 250x100   # each spec REPS times, alternating 0 and WATCHERS fleet watchers at 10 Hz
#   BIN=/tmp/fwav-other benches/load/paced.sh 250x100   # another build of the server and generator
#   DURATION=30 WATCHERS=10 benches/load/paced.sh 250x1   # 30 s runs (10 s by default); at 1 Hz the server CPU is mostly the fleet view
# Server and generator run at nice -15 in an autogroup of nice -15: with
# kernel autogroup scheduling (/proc/sys/kernel/sched_autogroup_enabled = 1)
# `nice` alone does not win against other terminal sessions' builds.
# Prints server CPU per state (from /proc/<pid>/stat) with each run; the JSON
# reports are left in ${OUT:-target/load}.
set -euo pipefail
cd "$(dirname "$0")/../.."
bin=${BIN:-target/release/fwav}
[ -x "$bin" ] || { echo "build first: cargo build --release --locked"; exit 1; }
out=${OUT:-target/load}; mkdir -p "$out"
ulimit -n 20000
if [ -w /proc/self/autogroup ]; then echo -15 > /proc/self/autogroup 2>/dev/null || true; fi
port=${PORT:-50990}
nice -n -15 "$bin" serve --listen 127.0.0.1:$port --admin-listen off --max-sessions 4096 \
  --max-sessions-per-caller 4096 --log-filter warn &
server=$!
trap 'kill -INT $server 2>/dev/null || true; wait $server 2>/dev/null || true' EXIT
sleep 1
watchers=${WATCHERS:-0}
for spec in "$@"; do
  n=${spec%x*}; hz=${spec#*x}
  for rep in $(seq 1 "${REPS:-1}"); do
    for w in $( [ "$watchers" -gt 0 ] && echo "0 $watchers" || echo 0 ); do
      f=$out/paced-$n-$hz-w$w-$rep.json
      c0=$(awk '{print $14+$15}' /proc/$server/stat)
      nice -n -15 "$bin" --log-filter warn load --addr http://127.0.0.1:$port --rpc track \
        --concurrency "$n" --rate-hz "$hz" --duration-s "${DURATION:-10}" --warmup-s 1 --server-pid $server \
        --watchers "$w" --watch-rate-hz 10 >"$f"
      c1=$(awk '{print $14+$15}' /proc/$server/stat)
      python3 - "$f" "$((c1 - c0))" "$(getconf CLK_TCK)" <<'PY'
import json, sys
f, ticks, hz = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
r = json.load(open(f)); l = r["latency_us"]; w = r.get("watch") or {}; m = r.get("memory") or {}
cpu = ticks / hz
line = (f"{r['sessions']} x {r['rate_hz']:g} Hz, watchers {w.get('watchers', 0)}: states {r['states_sent']}"
        f" late {r['late']} unanswered {r['unanswered']} errors {r['errors']}"
        f" | p50 {l['p50']:.0f} p90 {l['p90']:.0f} p99 {l['p99']:.0f} p99.9 {l['p999']:.0f} max {l['max']:.0f} us"
        f" | send lag p50/p99 {r['send_lag_us']['p50']:.0f}/{r['send_lag_us']['p99']:.0f} us"
        f" | server CPU {cpu:.2f} s, {1e6 * cpu / max(r['states_sent'], 1):.1f} us/state"
        f" | {m.get('per_session_kib', float('nan')):.1f} KiB/session")
if w:
    line += (f" | snapshots {w['snapshots']} ({w['records']} records), events {w['events']},"
             f" missed {w['missed_snapshots']}/{w['missed_events']}")
print(line)
PY
    done
  done
done
