#!/usr/bin/env bash
# Static checks of the hand-written client code (no server needed; after
# clients/tools.sh, which installs the pinned checkers):
#   Python      mypy --strict over src/fwav_client (config: python/pyproject.toml;
#               the generated v1 modules through their .pyi stubs), then mypy
#               over tests/ and examples/ with unannotated definitions allowed
#   TypeScript  tsc strict, no emit, over src/, test/ and examples/
#               (typescript/tsconfig.json), and the published package holds
#               only the compiled library: `npm pack --dry-run` lists
#               package.json, README.md and dist/ (from src/, tsconfig.build.json)
#   Go          go vet (clients/test.sh also runs it)
#
#   clients/check.sh                 # all
#   clients/check.sh python          # some languages
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
langs=("$@")
[ ${#langs[@]} -gt 0 ] || langs=(python typescript go)
failed=()

for lang in "${langs[@]}"; do
  echo "== check: $lang"
  rc=0
  case "$lang" in
    python)
      (
        cd "$here/python"
        mypy=(.venv/bin/python -m mypy --no-incremental)
        "${mypy[@]}"
        "${mypy[@]}" --allow-untyped-defs --allow-incomplete-defs --allow-untyped-calls \
          --allow-untyped-decorators --allow-any-generics --no-warn-return-any \
          --check-untyped-defs tests examples
      ) || rc=$?
      ;;
    typescript)
      (
        cd "$here/typescript"
        npx --no-install tsc -p tsconfig.json
        echo "tsc (strict, noEmit: src, test, examples): ok"
        rm -rf dist
        pack="$(mktemp)"
        # prepack builds dist/ (tsconfig.build.json); the JSON is on stdout.
        npm pack --dry-run --json --loglevel=error >"$pack"
        node - "$pack" <<'JS'
const [{ files, entryCount }] = JSON.parse(require("fs").readFileSync(process.argv[2], "utf8"));
const paths = files.map((f) => f.path);
const stray = paths.filter((p) => !["package.json", "README.md"].includes(p) && !p.startsWith("dist/"));
const notLib = paths.filter((p) => /^dist\/(test|examples|src)\//.test(p));
for (const need of ["dist/index.js", "dist/index.d.ts", "dist/gen/fwav/v1/control.js"]) {
  if (!paths.includes(need)) { console.error(`npm pack: ${need} missing`); process.exit(1); }
}
if (stray.length || notLib.length) {
  console.error("npm pack: files beyond the compiled library:", [...stray, ...notLib].join(" "));
  process.exit(1);
}
console.log(`npm pack --dry-run: ${entryCount} files, only package.json, README.md and dist/ (the library)`);
JS
        rm -f "$pack"
      ) || rc=$?
      ;;
    go) (cd "$here/go" && go vet ./...) || rc=$? ;;
    *) echo "usage: clients/check.sh [python] [typescript] [go]" >&2; exit 2 ;;
  esac
  [ "$rc" = 0 ] || failed+=("$lang (exit $rc)")
done

if [ ${#failed[@]} -gt 0 ]; then
  printf 'check.sh: FAILED: %s\n' "${failed[@]}" >&2
  exit 1
fi
echo "check.sh: ok (${langs[*]})"
