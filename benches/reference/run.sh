#!/usr/bin/env bash
# Builds and runs the same-machine C++ reference for the unconstrained
# minimum-snap bench (MINCO's method written from its paper; see
# minco_style.cpp), then the Rust bench's `banded` rows (and `natural`, the
# path `banded` took before), in one sitting, so
# their ratio is read from one run. Needs g++ (C++17) and cargo.
#
#   benches/reference/run.sh            # reference, then the Rust bench
#   benches/reference/run.sh --cpp-only # the reference alone
set -euo pipefail
cd "$(dirname "$0")/../.."
out="${TMPDIR:-/tmp}/fwav-minco-style"
g++ -O3 -std=c++17 -Wall -Wextra -o "$out" benches/reference/minco_style.cpp
echo "== C++ reference (g++ -O3, default target), $(date -u +%FT%TZ), load $(cut -d' ' -f1-3 /proc/loadavg)"
"$out" 2
if [ "${1:-}" != "--cpp-only" ]; then
  echo "== Rust: cargo bench --bench minsnap_unconstrained -- '(banded|natural)/' --warm-up-time 1 --measurement-time 3"
  cargo bench --locked --bench minsnap_unconstrained -- 'minsnap_unconstrained/(banded|natural)/' --warm-up-time 1 --measurement-time 3 2>&1 \
    | grep -E '^minsnap_unconstrained/(banded|natural)/|time:'
  echo "== C++ reference again, load $(cut -d' ' -f1-3 /proc/loadavg)"
  "$out" 2
fi
