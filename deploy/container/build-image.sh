#!/usr/bin/env bash
# Builds the fwav image the repository's Dockerfile describes, with podman
# and runc, where image registries are unreachable:
#
#   1. the runtime's base image `debian:<DEBIAN_RELEASE>-slim` (the Dockerfile's
#      ARG) is made locally from Debian packages (debootstrap --variant=minbase
#      from the host's apt mirror, trimmed like the official slim images, then
#      `podman import`); skipped when the image exists;
#   2. `cargo build --release --locked` on the host (or FWAV_BINARY=PATH), the
#      binary stripped of debug info exactly as the builder stage does, and
#      `config/` staged into a small build context;
#   3. `podman build --format docker --build-arg FWAV_BUILD=prebuilt` (docker
#      format keeps the HEALTHCHECK): the Dockerfile's
#      `runtime` stage (the one production runs) copies that binary instead of
#      the `builder` stage's (which needs the unreachable rust image).
#
#   deploy/container/build-image.sh            # builds fwav:<crate version>
#   FWAV_IMAGE=fwav:test deploy/container/build-image.sh
#
# Environment: FWAV_IMAGE (tag, default fwav:<version>), FWAV_BINARY (a
# release fwav to package instead of building one), DEBIAN_MIRROR (default:
# the first Debian URI of /etc/apt/sources.list*), PODMAN (default
# "podman --runtime runc"). Prints the image reference on its last line.
set -euo pipefail
cd "$(dirname "$0")/../.."
PODMAN=${PODMAN:-podman --runtime runc}
read -r -a podman <<< "$PODMAN"
ulimits=(--ulimit nofile=1024:1024 --ulimit nproc=1024:1024)
log() { echo "build-image: $*" >&2; }

version=$(sed -n 's/^version = "\(.*\)"/\1/p' Cargo.toml | head -n 1)
image=${FWAV_IMAGE:-fwav:$version}
release=$(sed -n 's/^ARG DEBIAN_RELEASE=\(.*\)/\1/p' Dockerfile)
[ -n "$release" ] || { log "no ARG DEBIAN_RELEASE in Dockerfile"; exit 1; }
base="debian:${release}-slim"

# ---- 1. base image from Debian packages -----------------------------------
mirror() {
  if [ -n "${DEBIAN_MIRROR:-}" ]; then echo "$DEBIAN_MIRROR"; return; fi
  local uri
  uri=$(cat /etc/apt/sources.list /etc/apt/sources.list.d/*.sources /etc/apt/sources.list.d/*.list 2>/dev/null |
    awk '/^URIs:/ { for (i = 2; i <= NF; i++) print $i }
         /^deb / { for (i = 2; i <= NF; i++) if ($i ~ /^(http|https|file):/) { print $i; break } }' |
    grep -E '/debian/?$' | head -n 1 || true)
  echo "${uri:-http://deb.debian.org/debian}"
}

if "${podman[@]}" image exists "$base"; then
  log "base $base exists (cached)"
else
  command -v debootstrap >/dev/null || { log "debootstrap not found (apt-get install debootstrap)"; exit 1; }
  rootfs=$(mktemp -d "${TMPDIR:-/tmp}/fwav-rootfs.XXXXXX")
  trap 'rm -rf "$rootfs"' EXIT
  m=$(mirror)
  log "making $base: debootstrap --variant=minbase $release from $m"
  debootstrap --variant=minbase "$release" "$rootfs" "$m" > "$rootfs.log" 2>&1 ||
    { tail -n 30 "$rootfs.log" >&2; rm -f "$rootfs.log"; exit 1; }
  rm -f "$rootfs.log"
  # Trim like the official slim images: no docs, man pages or locales now or
  # on later installs; no package caches or lists.
  cat > "$rootfs/etc/dpkg/dpkg.cfg.d/docker-slim" <<'CFG'
path-exclude /usr/share/doc/*
path-include /usr/share/doc/*/copyright
path-exclude /usr/share/man/*
path-exclude /usr/share/info/*
path-exclude /usr/share/locale/*
path-include /usr/share/locale/locale.alias
CFG
  find "$rootfs/usr/share/doc" -mindepth 2 ! -name copyright ! -type d -delete 2>/dev/null || true
  find "$rootfs/usr/share/doc" -mindepth 1 -type d -empty -delete 2>/dev/null || true
  rm -rf "$rootfs"/usr/share/man/* "$rootfs"/usr/share/info/* "$rootfs"/var/cache/apt/*.bin \
         "$rootfs"/var/cache/apt/archives/*.deb "$rootfs"/var/lib/apt/lists/* "$rootfs"/var/log/*.log \
         "$rootfs"/tmp/* "$rootfs"/dev/*
  find "$rootfs/usr/share/locale" -mindepth 1 -maxdepth 1 ! -name locale.alias -exec rm -rf {} + 2>/dev/null || true
  : > "$rootfs/etc/machine-id"
  tar --numeric-owner -C "$rootfs" -c . |
    "${podman[@]}" import --change 'CMD ["bash"]' \
      --message "debootstrap --variant=minbase $release $m (slimmed)" - "$base" >/dev/null
  rm -rf "$rootfs"
  trap - EXIT
  log "imported $base"
fi

# ---- 2. the release binary, exported as the builder stage exports it -----
if [ -n "${FWAV_BINARY:-}" ]; then
  binary=$FWAV_BINARY
else
  log "cargo build --release --locked"
  cargo build --release --locked >&2
  binary=${CARGO_TARGET_DIR:-target}/release/fwav
fi
[ -x "$binary" ] || { log "no binary at $binary"; exit 1; }
context=${CARGO_TARGET_DIR:-target}/container-context
rm -rf "$context"
mkdir -p "$context/out/bin" "$context/out/config"
strip --strip-debug -o "$context/out/bin/fwav" "$binary"
if [ -d config ]; then cp -R config/. "$context/out/config/"; fi
"$context/out/bin/fwav" --version >&2

# ---- 3. the runtime stage --------------------------------------------------
commit=$(git rev-parse --short=12 HEAD 2>/dev/null || echo unknown-commit)
# The image this
# tag named before is removed (with its dangling parent layers) once replaced,
# so repeated builds (CI) do not pile up images.
old=$("${podman[@]}" image inspect --format '{{.Id}}' "$image" 2>/dev/null || true)
log "podman build $image (runtime stage, FWAV_BUILD=prebuilt, base $base)"
"${podman[@]}" build --pull=never --format docker "${ulimits[@]}" \
  -f "$PWD/Dockerfile" \
  --build-arg FWAV_BUILD=prebuilt \
  --build-arg FWAV_GIT_COMMIT="$commit" \
  --build-arg FWAV_VERSION="$version" \
  --target runtime \
  -t "$image" "$context" >&2
new=$("${podman[@]}" image inspect --format '{{.Id}}' "$image")
if [ -n "$old" ] && [ "$old" != "$new" ]; then
  "${podman[@]}" rmi "$old" >/dev/null 2>&1 || true
fi
echo "$image"
