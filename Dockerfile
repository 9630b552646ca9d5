# syntax=docker/dockerfile:1
#
# fwav gRPC server image.
#
#   docker build -t fwav:0.1.0 --build-arg FWAV_GIT_COMMIT="$(git rev-parse --short=12 HEAD)" .
#   docker run --rm -p 127.0.0.1:50051:50051 --read-only -e FWAV_INSECURE=1 fwav:0.1.0
#
# Stage "builder" compiles `fwav` with the locked dependency set; stage
# "runtime" is a slim Debian with only the binary, `config/` (if the
# repository has one) and an unprivileged numeric user. See deploy/README.md.
#
# Without a registry (podman, base images made from Debian packages):
#   deploy/container/build-image.sh
# builds `fwav` on the host and passes `--build-arg FWAV_BUILD=prebuilt` with
# a build context holding out/bin/fwav and out/config/: the same runtime stage
# then copies that binary instead of the builder's.
# tests/it/deploy_files.rs checks the invariants of this file statically
# (stages, user, ports, env names, health command, binary path).

# The builder's Rust must be at least the highest `rust-version` of any locked
# dependency (tests/it/deploy_files.rs computes it from `cargo metadata`).
ARG RUST_VERSION=1.95.0
ARG DEBIAN_RELEASE=trixie
# Where the runtime's binary comes from: "builder" (compiled below, the
# default) or "prebuilt" (the build context is out/bin/fwav + out/config/,
# exported as the builder exports them; deploy/container/build-image.sh).
ARG FWAV_BUILD=builder

############################ builder ############################
FROM rust:${RUST_VERSION}-slim-${DEBIAN_RELEASE} AS builder
SHELL ["/bin/bash", "-o", "pipefail", "-c"]
WORKDIR /src

# 1. Dependency layer: the manifest, lock file, build script and protos with
#    stub sources, so `cargo build` compiles (and caches) every dependency and
#    the generated wire types. It is rebuilt only when these inputs change.
COPY Cargo.toml Cargo.lock build.rs ./
COPY proto ./proto
# Stub every target the manifest names explicitly (cargo refuses a manifest
# whose [[bench]]/[[example]]/[[test]] files are missing) plus lib and bin.
RUN set -eu; \
    mkdir -p src; \
    echo 'fn main() {}' > src/main.rs; \
    : > src/lib.rs; \
    awk '/^\[/ { section = $0 } \
         section ~ /^\[\[(bench|example|test)\]\]/ && /^name *=/ { \
           gsub(/[" ]/, ""); split($0, kv, "="); \
           dir = section ~ /bench/ ? "benches" : (section ~ /example/ ? "examples" : "tests"); \
           print dir "/" kv[2] ".rs" }' Cargo.toml | \
    while read -r stub; do mkdir -p "$(dirname "$stub")"; echo 'fn main() {}' > "$stub"; done
RUN cargo build --release --locked && \
    rm -rf target/release/fwav target/release/deps/fwav-* target/release/deps/libfwav-* \
           target/release/.fingerprint/fwav-*

# 2. The real sources (filtered by .dockerignore). The stub artifacts of the
#    fwav crate itself were removed above, so it is rebuilt from these.
#    The release profile keeps debug info (for profiling); the exported
#    binary drops it (about 48 MB -> 8 MB) but keeps symbols for backtraces.
COPY . .
ARG FWAV_GIT_COMMIT=unknown-commit
RUN FWAV_GIT_COMMIT="${FWAV_GIT_COMMIT}" cargo build --release --locked && \
    mkdir -p /out/bin /out/config && \
    strip --strip-debug -o /out/bin/fwav target/release/fwav && \
    if [ -d config ]; then cp -R config/. /out/config/; fi && \
    /out/bin/fwav --version

############################ prebuilt ###########################
# A binary built outside (same layout as the builder's /out). Unused, and so
# not built, unless FWAV_BUILD=prebuilt.
FROM scratch AS prebuilt
COPY out/ /out/

# The stage the runtime copies from: FWAV_BUILD names it.
FROM ${FWAV_BUILD} AS build-output

############################ runtime ############################
FROM debian:${DEBIAN_RELEASE}-slim AS runtime

ARG FWAV_GIT_COMMIT=unknown-commit
ARG FWAV_VERSION=0.1.0
LABEL org.opencontainers.image.title="fwav" \
      org.opencontainers.image.description="Minimum-snap planning, differential flatness and tracking control for flapping-wing aerial vehicles, as a gRPC service" \
      org.opencontainers.image.version="${FWAV_VERSION}" \
      org.opencontainers.image.revision="${FWAV_GIT_COMMIT}" \
      org.opencontainers.image.licenses="Apache-2.0"

# Unprivileged, numeric (Kubernetes can only verify runAsNonRoot for a
# numeric USER), no home, no login shell.
RUN groupadd --system --gid 10001 fwav && \
    useradd --system --uid 10001 --gid 10001 --no-create-home \
            --home-dir /nonexistent --shell /usr/sbin/nologin fwav

COPY --from=build-output /out/bin/fwav /usr/local/bin/fwav
COPY --from=build-output /out/config/ /etc/fwav/

USER 10001:10001
WORKDIR /

# Listen on all interfaces inside the container; the health command checks
# the same port on loopback. JSON logs for log collectors.
ENV FWAV_LISTEN=0.0.0.0:50051 \
    FWAV_HEALTH_ADDR=http://127.0.0.1:50051 \
    FWAV_LOG=info \
    FWAV_LOG_FORMAT=json \
    FWAV_SHUTDOWN_GRACE_S=10
EXPOSE 50051

# `fwav health` exits 0 only when grpc.health.v1 reports SERVING for the
# whole server (NOT_SERVING as soon as a graceful shutdown starts).
HEALTHCHECK --interval=10s --timeout=5s --start-period=5s --retries=3 \
    CMD ["/usr/local/bin/fwav", "health", "--timeout-s", "3"]

# SIGTERM starts the graceful shutdown (drain bounded by FWAV_SHUTDOWN_GRACE_S);
# give the container runtime a longer stop timeout than that.
STOPSIGNAL SIGTERM
ENTRYPOINT ["/usr/local/bin/fwav"]
CMD ["serve"]
