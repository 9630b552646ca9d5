#!/usr/bin/env bash
# Regenerates the Python, Go and TypeScript clients from proto/fwav/v1/*.proto
# with the protoc bundled in grpcio-tools (python -m grpc_tools.protoc).
#
#   clients/generate.sh          # write into clients/ (after clients/tools.sh)
#   clients/generate.sh OUTDIR   # write the same tree under OUTDIR instead
#                                # (.ci/clients diffs it against clients/)
#
# Outputs (and nothing else is touched):
#   python/src/fwav_client/v1/        *_pb2.py, *_pb2.pyi, *_pb2_grpc.py,
#                                     *_pb2_grpc.pyi (mypy-protobuf), __init__.py
#   go/fwav/v1/                       *.pb.go, *_grpc.pb.go (package fwavv1)
#   typescript/src/gen/               ts-proto modules for fwav/v1, grpc.health.v1
#                                     and google/rpc (status, error_details)
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/.." && pwd)"
out="${1:-$here}"
mkdir -p "$out"
out="$(cd "$out" && pwd)"

py="$here/python/.venv/bin/python"
ts_plugin="$here/typescript/node_modules/.bin/protoc-gen-ts_proto"
gobin="$here/go/.bin"
py_grpc_stubs="$here/python/.venv/bin/protoc-gen-mypy_grpc"
for tool in "$py" "$py_grpc_stubs" "$ts_plugin" "$gobin/protoc-gen-go" "$gobin/protoc-gen-go-grpc"; do
  [ -x "$tool" ] || { echo "generate.sh: $tool missing: run clients/tools.sh first" >&2; exit 1; }
done

protoc() { "$py" -m grpc_tools.protoc "$@"; }
site="$("$py" -c 'import google.rpc, os; print(os.path.dirname(os.path.dirname(google.rpc.__path__[0])))')"
wkt="$("$py" -c 'import grpc_tools, os; print(os.path.join(os.path.dirname(grpc_tools.__file__), "_proto"))')"

cd "$root/proto"
protos=(fwav/v1/*.proto)

# --- Python: grpcio-tools output, imports moved under fwav_client.v1 ------
pydir="$out/python/src/fwav_client/v1"
rm -rf "$pydir" && mkdir -p "$pydir"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
# Messages: grpcio-tools' .py and .pyi; gRPC stubs: its *_pb2_grpc.py, with
# their types in *_pb2_grpc.pyi from mypy-protobuf's protoc-gen-mypy_grpc
# (which grpcio-tools does not write).
protoc -I. --python_out="$tmp" --pyi_out="$tmp" --grpc_python_out="$tmp" \
  --plugin=protoc-gen-mypy_grpc="$py_grpc_stubs" --mypy_grpc_out=quiet:"$tmp" "${protos[@]}"
for f in "$tmp"/fwav/v1/*; do
  # The generated modules import each other as `fwav.v1`; they live in the
  # package fwav_client.v1 instead. The descriptors keep their proto names.
  sed -e 's/^from fwav\.v1 import /from fwav_client.v1 import /' "$f" >"$pydir/$(basename "$f")"
done
if grep -rEn '(^|[^_])fwav\.v1 import|^import fwav' "$pydir" >/dev/null; then
  echo "generate.sh: unrewritten fwav.v1 import left in $pydir" >&2; exit 1
fi
cat >"$pydir/__init__.py" <<'PY'
"""Generated fwav.v1 messages and stubs (grpcio-tools). Do not edit:
regenerate with clients/generate.sh."""
PY

# --- Go: protoc-gen-go + protoc-gen-go-grpc -------------------------------
gomod="github.com/fwav/fwav/clients/go"
gopkg="$gomod/fwav/v1;fwavv1"
gomap=()
for p in "${protos[@]}"; do gomap+=("--go_opt=M$p=$gopkg" "--go-grpc_opt=M$p=$gopkg"); done
godir="$out/go/fwav/v1"
rm -rf "$godir" && mkdir -p "$godir"
PATH="$gobin:$PATH" protoc -I. \
  --go_out="$out/go" --go_opt="module=$gomod" \
  --go-grpc_out="$out/go" --go-grpc_opt="module=$gomod" \
  "${gomap[@]}" "${protos[@]}"

# --- TypeScript: ts-proto for @grpc/grpc-js -------------------------------
tsdir="$out/typescript/src/gen"
rm -rf "$tsdir" && mkdir -p "$tsdir"
health="$here/typescript/node_modules/grpc-health-check/proto"
tsopt="outputServices=grpc-js,env=node,esModuleInterop=true,oneof=unions,useOptionals=messages,useDate=false,useExactTypes=false,outputIndex=false"
protoc -I. -I"$site" -I"$health" -I"$wkt" \
  --plugin=protoc-gen-ts_proto="$ts_plugin" \
  --ts_proto_out="$tsdir" --ts_proto_opt="$tsopt" \
  "${protos[@]}" health/v1/health.proto google/rpc/status.proto google/rpc/error_details.proto
echo "generated into $out"
