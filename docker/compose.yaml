# The sidebands service, locked down; and, under the profile "dataset", a Dask scheduler and
# workers from the same image for `sidebands dataset` jobs. From the repository root:
#   docker compose -f docker/compose.yaml up -d --build          # the service on 127.0.0.1:8000
#   docker compose -f docker/compose.yaml --profile dataset up -d --scale worker=2
#   docker compose -f docker/compose.yaml --profile dataset run --rm worker \
#       sidebands dataset /data/spec.toml -o /data/out --scheduler tcp://scheduler:8786
# docs/deployment.md explains every setting; `make test-container` runs the image this way.

# Shared by every container: read-only root, writes only to a tmpfs /tmp (spooled uploads,
# numba's cache copied from the image, matplotlib's font cache), no capabilities, no setuid.
x-locked-down: &locked-down
  image: ${SERVICE_IMAGE:-sidebands:latest}
  init: true                      # reaps the worker processes the service and dask start
  read_only: true
  cap_drop: [ALL]
  security_opt: ["no-new-privileges:true"]
  pids_limit: 256
  restart: unless-stopped

services:
  service:
    <<: *locked-down
    build:
      context: ..
      dockerfile: docker/Dockerfile
    ports:
      # Loopback only: put a reverse proxy (TLS, access control) in front for other hosts.
      - "${SERVICE_BIND:-127.0.0.1}:${SERVICE_PORT:-8000}:8000"
    environment:
      # Match SIDEBANDS_WORKERS to `cpus` below: the CPU count the service sees is the host's.
      SIDEBANDS_WORKERS: ${SIDEBANDS_WORKERS:-2}
      SIDEBANDS_QUEUE_LIMIT: ${SIDEBANDS_QUEUE_LIMIT:-8}
      SIDEBANDS_MAX_UPLOAD_MB: ${SIDEBANDS_MAX_UPLOAD_MB:-64}
      SIDEBANDS_REQUEST_TIMEOUT_S: ${SIDEBANDS_REQUEST_TIMEOUT_S:-60}
      SIDEBANDS_UPLOAD_IDLE_TIMEOUT_S: ${SIDEBANDS_UPLOAD_IDLE_TIMEOUT_S:-30}
      SIDEBANDS_API_KEYS: ${SIDEBANDS_API_KEYS:-}
      SIDEBANDS_SPOOL_DIR: /tmp
    tmpfs:
      # Spooled uploads: at most (workers + queue limit) x max upload = 10 x 64 MB at once, plus
      # simulation output and the numba cache (a few MB). Counts against mem_limit.
      - /tmp:rw,nosuid,nodev,size=768m,mode=1777
    cpus: 2.0
    mem_limit: 2g
    memswap_limit: 2g
    healthcheck:
      test: ["CMD", "python", "/opt/sidebands/healthcheck.py", "http://127.0.0.1:8000/v1/health"]
      interval: 10s
      timeout: 5s
      retries: 3
      start_period: 120s
    stop_grace_period: 30s

  scheduler:
    <<: *locked-down
    profiles: [dataset]
    command: ["dask", "scheduler", "--no-dashboard", "--port", "8786"]
    tmpfs:
      - /tmp:rw,nosuid,nodev,size=64m,mode=1777
    cpus: 1.0
    mem_limit: 1g
    healthcheck:
      test: ["CMD", "python", "-c", "import socket; socket.create_connection(('127.0.0.1', 8786), 3)"]
      interval: 10s
      timeout: 5s
      retries: 3
      start_period: 30s

  worker:
    <<: *locked-down
    profiles: [dataset]
    # One single-threaded worker process per container: the simulation is numba code that holds
    # one core; scale out with `--scale worker=N` (one per core you give the job).
    command: ["dask", "worker", "tcp://scheduler:8786", "--nworkers", "1", "--nthreads", "1",
              "--memory-limit", "1800MiB", "--local-directory", "/tmp/dask", "--no-dashboard"]
    depends_on:
      scheduler:
        condition: service_healthy
    volumes:
      # Where dataset jobs read their SPEC and write recordings; writable by uid 10001.
      - ${DATASET_DIR:-../out/datasets}:/data
    tmpfs:
      - /tmp:rw,nosuid,nodev,size=256m,mode=1777
    cpus: 1.0
    mem_limit: 2g
    healthcheck:
      disable: true             # the image's check is the HTTP service's; the scheduler sees workers

