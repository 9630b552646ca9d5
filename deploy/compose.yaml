# fwav with Docker Compose or podman-compose (one replica on port 50051).
#
#   docker compose -f deploy/compose.yaml up --build -d
#   docker compose -f deploy/compose.yaml ps        # STATUS shows (healthy)
#   docker compose -f deploy/compose.yaml down      # SIGTERM, graceful drain
#
# Without a registry, build the image first (deploy/container/build-image.sh)
# and run without --build. The ports are published on the host's loopback
# only; the commented variant below serves TLS with bearer tokens instead.
#
# tests/it/deploy_files.rs checks this file against the Dockerfile and the
# server's documented environment variables; tests/it/container.rs runs the
# image with exactly these settings (podman + runc).
name: fwav

services:
  fwav:
    build:
      context: ..
      dockerfile: Dockerfile
    image: ${FWAV_IMAGE:-fwav:0.1.0}
    command: ["serve"]
    environment:
      FWAV_LISTEN: "0.0.0.0:50051"
      FWAV_HEALTH_ADDR: "http://127.0.0.1:50051"
      # The server refuses to start on a non-loopback address (0.0.0.0 inside
      # the container) without TLS and tokens unless FWAV_INSECURE is set.
      # Plaintext is acceptable here only because the ports below are
      # published on the host's loopback (127.0.0.1), not on the network.
      # Remove this line in the TLS variant.
      FWAV_INSECURE: "1"
      # Admin listener: Prometheus /metrics, /healthz, gRPC health (probes).
      FWAV_ADMIN_LISTEN: "0.0.0.0:9090"
      FWAV_SHUTDOWN_GRACE_S: "10"
      FWAV_MAX_SESSIONS: "64"
      FWAV_LOG: "info"
      FWAV_LOG_FORMAT: "json"
      # TLS + tokens variant (expose beyond loopback, e.g. "50051:50051"):
      # delete FWAV_INSECURE above, uncomment the `secrets` entries here and
      # at the end of the file, and set
      #   FWAV_TLS_CERT: /run/secrets/fwav-tls-cert      # PEM chain
      #   FWAV_TLS_KEY: /run/secrets/fwav-tls-key        # PEM key
      #   FWAV_TOKENS_FILE: /run/secrets/fwav-tokens     # [[token]] name/secret/scopes
      #   FWAV_TLS_CLIENT_CA: /run/secrets/fwav-client-ca  # optional: mutual TLS
      # and point the health check at TLS (the certificate must name 127.0.0.1):
      #   FWAV_HEALTH_ADDR: "https://127.0.0.1:50051"
      #   FWAV_CA_CERT: /run/secrets/fwav-ca             # CA of the server cert
      # Custom vehicle parameters: mount a TOML file and point at it, e.g.
      #   volumes: ["./vehicle.toml:/etc/fwav/custom/vehicle.toml:ro"]
      #   FWAV_VEHICLE: /etc/fwav/custom/vehicle.toml
    # secrets: [fwav-tls-cert, fwav-tls-key, fwav-tokens, fwav-ca]
    ports:
      - "127.0.0.1:50051:50051"
      - "127.0.0.1:9090:9090"
    healthcheck:
      test: ["CMD", "/usr/local/bin/fwav", "health", "--timeout-s", "3"]
      interval: 10s
      timeout: 5s
      start_period: 5s
      retries: 3
    restart: unless-stopped
    # SIGTERM, then up to FWAV_SHUTDOWN_GRACE_S (10 s) of draining; the
    # runtime's kill comes only after stop_grace_period.
    stop_signal: SIGTERM
    stop_grace_period: 15s
    read_only: true
    tmpfs:
      - /tmp:size=16m
    user: "10001:10001"
    cap_drop:
      - ALL
    security_opt:
      - no-new-privileges:true
    deploy:
      resources:
        limits:
          memory: 512m

# Secrets for the TLS variant: files on the host, mounted read-only under
# /run/secrets/<name> (readable by uid 10001: mode 0444 or owned by it).
# secrets:
#   fwav-tls-cert:
#     file: ./secrets/tls.crt
#   fwav-tls-key:
#     file: ./secrets/tls.key
#   fwav-tokens:
#     file: ./secrets/tokens.toml
#   fwav-ca:
#     file: ./secrets/ca.crt
