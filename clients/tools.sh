#!/usr/bin/env bash
# Installs, idempotently, every tool the clients need to be regenerated and
# tested, from the package registries only (PyPI, npm, Go module proxy):
#   clients/python/.venv      grpcio-tools (its bundled protoc), mypy-protobuf
#                             (protoc-gen-mypy_grpc), runtime, pytest, mypy and
#                             the types-* stubs (hashed lock:
#                             python/requirements-dev.lock)
#   clients/typescript/node_modules   ts-proto, typescript, @grpc/grpc-js
#                             (package-lock.json, installed with npm ci)
#   clients/go/.bin           protoc-gen-go, protoc-gen-go-grpc (pinned below)
# Each step is skipped when its stamp matches the lock file it came from.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"

PROTOC_GEN_GO_VERSION=v1.36.12
PROTOC_GEN_GO_GRPC_VERSION=v1.6.2

stamp_ok() { # stamp-file content
  [ -f "$1" ] && [ "$(cat "$1")" = "$2" ]
}
hash_of() { sha256sum "$@" | sha256sum | cut -c1-16; }

# --- Python ---------------------------------------------------------------
venv="$here/python/.venv"
want="py:$(hash_of "$here/python/requirements-dev.lock")"
if ! stamp_ok "$venv/.fwav-stamp" "$want" || [ ! -x "$venv/bin/python" ]; then
  echo "tools: python venv ($venv)"
  python3 -m venv "$venv"
  "$venv/bin/python" -m pip install --quiet --disable-pip-version-check \
    --require-hashes -r "$here/python/requirements-dev.lock"
  echo "$want" >"$venv/.fwav-stamp"
fi

# --- TypeScript -----------------------------------------------------------
ts="$here/typescript"
want="npm:$(hash_of "$ts/package-lock.json")"
if ! stamp_ok "$ts/node_modules/.fwav-stamp" "$want"; then
  echo "tools: npm ci ($ts)"
  (cd "$ts" && npm ci --no-audit --no-fund --loglevel=error)
  echo "$want" >"$ts/node_modules/.fwav-stamp"
fi

# --- Go -------------------------------------------------------------------
gobin="$here/go/.bin"
want="go:$PROTOC_GEN_GO_VERSION:$PROTOC_GEN_GO_GRPC_VERSION:$(go env GOVERSION)"
if ! stamp_ok "$gobin/.fwav-stamp" "$want" || [ ! -x "$gobin/protoc-gen-go" ] || [ ! -x "$gobin/protoc-gen-go-grpc" ]; then
  echo "tools: go install protoc-gen-go@$PROTOC_GEN_GO_VERSION protoc-gen-go-grpc@$PROTOC_GEN_GO_GRPC_VERSION ($gobin)"
  mkdir -p "$gobin"
  GOBIN="$gobin" go install "google.golang.org/protobuf/cmd/protoc-gen-go@$PROTOC_GEN_GO_VERSION"
  GOBIN="$gobin" go install "google.golang.org/grpc/cmd/protoc-gen-go-grpc@$PROTOC_GEN_GO_GRPC_VERSION"
  echo "$want" >"$gobin/.fwav-stamp"
fi
