#!/usr/bin/env bash
# Figures for BENCHMARKS.md: image size, container start to SERVING, and
# `podman stop` time (idle server), over N runs, with compose's settings.
#   deploy/container/measure.sh [IMAGE]       # default fwav:<crate version>
# Environment: N (runs, default 5), PORT (host loopback port, default
# 50993), FWAV (the fwav client, default target/release/fwav), PODMAN.
set -euo pipefail
cd "$(dirname "$0")/../.."
read -r -a podman <<< "${PODMAN:-podman --runtime runc}"
version=$(sed -n 's/^version = "\(.*\)"/\1/p' Cargo.toml | head -n 1)
image=${1:-fwav:$version}
n=${N:-5}
port=${PORT:-50993}
fwav=${FWAV:-target/release/fwav}
ms() { echo $(( ($2 - $1) / 1000000 )); }
size=$("${podman[@]}" image inspect --format '{{.Size}}' "$image")
gz=$("${podman[@]}" save "$image" 2>/dev/null | gzip -c | wc -c)
echo "image $image: $size bytes; podman save | gzip: $gz bytes"
for i in $(seq "$n"); do
  name=fwav-measure-$$
  t0=$(date +%s%N)
  "${podman[@]}" run -d --name "$name" --read-only --tmpfs /tmp:size=16m \
    --user 10001:10001 --cap-drop ALL --security-opt no-new-privileges --memory 512m \
    --ulimit nofile=1024:1024 --ulimit nproc=1024:1024 \
    -e FWAV_INSECURE=1 -p "127.0.0.1:$port:50051" "$image" >/dev/null 2>&1
  t1=$(date +%s%N)
  until "$fwav" health --addr "http://127.0.0.1:$port" --timeout-s 1 >/dev/null 2>&1; do
    [ $(( $(date +%s%N) - t0 )) -lt 30000000000 ] || { echo "not SERVING after 30 s"; exit 1; }
    sleep 0.02
  done
  t2=$(date +%s%N)
  "${podman[@]}" stop -t 15 "$name" >/dev/null 2>&1
  t3=$(date +%s%N)
  code=$("${podman[@]}" inspect --format '{{.State.ExitCode}}' "$name")
  "${podman[@]}" rm "$name" >/dev/null 2>&1
  echo "run $i: podman run -d $(ms "$t0" "$t1") ms, SERVING $(ms "$t0" "$t2") ms after start, podman stop $(ms "$t2" "$t3") ms, exit $code"
done
