#!/usr/bin/env bash
# Renders the Helm chart's golden outputs in deploy/helm/rendered/:
#   default.yaml       helm template fwav deploy/helm/fwav (chart defaults)
#   all-features.yaml  the same with deploy/helm/fwav/ci/all-features-values.yaml
# tests/it/deploy_files.rs checks these renders structurally and compares
# default.yaml with the plain manifests in deploy/k8s/.
#   deploy/render.sh           rewrite the renders
#   deploy/render.sh --check   fail if they differ from a fresh render
set -euo pipefail
cd "$(dirname "$0")/.."
HELM=${HELM:-helm}
chart=deploy/helm/fwav
out=deploy/helm/rendered
render() {
  "$HELM" template fwav "$chart" --namespace fwav "$@"
}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
render > "$tmp/default.yaml"
render -f "$chart/ci/all-features-values.yaml" > "$tmp/all-features.yaml"
if [ "${1:-}" = "--check" ]; then
  status=0
  for f in default.yaml all-features.yaml; do
    if ! diff -u "$out/$f" "$tmp/$f"; then
      echo "$out/$f is stale: run deploy/render.sh" >&2
      status=1
    fi
  done
  exit "$status"
fi
mkdir -p "$out"
cp "$tmp/default.yaml" "$tmp/all-features.yaml" "$out/"
echo "wrote $out/default.yaml $out/all-features.yaml"
