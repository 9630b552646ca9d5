# fwav with Docker Compose (one replica on port 50051).
#
#   docker compose -f deploy/compose.yaml up --build -d
#   docker compose -f deploy/compose.yaml ps        # STATUS shows (healthy)
#   docker compose -f deploy/compose.yaml down      # SIGTERM, graceful drain
#
# tests/deploy_files.rs checks this file against the Dockerfile and the
# server's documented environment variables.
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
      FWAV_SHUTDOWN_GRACE_S: "10"
      FWAV_MAX_SESSIONS: "64"
      FWAV_LOG: "info"
      FWAV_LOG_FORMAT: "json"
      # Custom vehicle parameters: mount a TOML file and point at it, e.g.
      #   volumes: ["./vehicle.toml:/etc/fwav/custom/vehicle.toml:ro"]
      #   FWAV_VEHICLE: /etc/fwav/custom/vehicle.toml
    ports:
      - "50051:50051"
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
