# docker compose -f docker/compose.yaml up    (from the repository root)
# The job store and every result live in the named volume colony-data (/data in the container).
# Set COLONYD_TOKEN to require a bearer token on every request but /health.
services:
  colonyd:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    ports:
      - "127.0.0.1:8080:8080"
    environment:
      COLONYD_TOKEN: ${COLONYD_TOKEN:-}
    volumes:
      - colony-data:/data
    stop_grace_period: 60s
    command: ["--drain-seconds", "45"]
    restart: unless-stopped
volumes:
  colony-data:
