# Kiln's build farm on one Docker host (Compose v2): a NATS JetStream server, one daemon that
# watches the project and publishes each level's ready jobs to NATS, and N workers that run
# them and exchange blobs through the daemon's CAS (`/v1/cas`). Settings are documented in
# deploy/README.md, "The farm". From the repository root: build the image, write the example
# project and a token, start the farm (the daemon then bakes the project on the workers):
#
#     docker build -f deploy/Containerfile -t kiln .
#     docker run --rm -u "$(id -u)" -v "$PWD:/w" kiln example /w/demo && (umask 077; head -c 32 /dev/urandom | od -An -tx1 | tr -d ' \n' > deploy/farm/token)
#     KILN_PROJECT="$PWD/demo" KILN_UID="$(id -u)" docker compose -f deploy/farm/compose.yaml up -d
#
# Then: the dashboard at http://127.0.0.1:7777/, `curl -s 127.0.0.1:7777/v1/levels`, the
# workers' log with `docker compose -f deploy/farm/compose.yaml logs -f worker`.
#
# Variables (all but KILN_PROJECT have defaults):
#   KILN_PROJECT     the project folder on the host (its .gltf/.glb levels); the daemon writes
#                    its lock and published-manifest pointers into PROJECT/.kiln/, so it must be
#                    writable by KILN_UID.
#   KILN_UID         the uid the daemon and workers run as (default 10001, the image's user).
#                    Give your own (`id -u`) so that the bind-mounted project and the token file
#                    stay yours and readable; the group is always 0 (see deploy/Containerfile).
#                    Rootless Docker or Podman maps container root to you: KILN_UID=0 there.
#   KILN_TOKEN_FILE  the daemon's bearer token, one line (default deploy/farm/token, which
#                    .gitignore keeps out of git; a relative path is from deploy/farm/).
#                    Workers send it with their PUTs to the CAS.
#   KILN_WORKERS     how many workers (default 2); or `up -d --scale worker=N` at any time.
#   KILN_THREADS     threads per worker (default 2); see `worker` below.
#   KILN_IMAGE       the Kiln image (default `kiln`, as built above).

name: kiln-farm

services:
  nats:
    # JetStream needs nats-server 2.10 or newer (the KV API the farm uses); Debian's 2.9 is too
    # old. The image's entrypoint runs this command as it is.
    image: nats:2.11-alpine
    command:
      - nats-server
      - -js             # JetStream: the job stream KILN_JOBS and the KV bucket kiln-results
      - -sd=/data       # its store, on the volume below, so queued jobs survive a restart
      - -m=8222         # monitoring port, for the health check (not published to the host)
    volumes:
      - nats-data:/data
    # Published on the host's loopback only, so that `kiln bake --farm nats://127.0.0.1:4222`
    # on the host can use the same farm. This server has no authentication: do not publish it
    # on another address (see "NATS credentials" in deploy/README.md).
    ports:
      - "127.0.0.1:4222:4222"
    healthcheck:
      # 200 once the server runs with JetStream enabled (busybox wget is in the alpine image).
      test: ["CMD", "wget", "-qO-", "http://localhost:8222/healthz?js-enabled-only=true"]
      interval: 5s
      timeout: 3s
      retries: 12
      start_period: 5s
    restart: unless-stopped

  kiln:
    image: ${KILN_IMAGE:-kiln}
    user: "${KILN_UID:-10001}:0"
    command:
      - serve
      - /project
      # Every interface of the container: other containers reach it as `kiln:7777`. A
      # non-loopback address needs --token-file.
      - --addr=0.0.0.0:7777
      - --token-file=/run/secrets/kiln_token
      - --cache=/var/cache/kiln
      # Workers send `Host: kiln:7777`; the daemon answers only localhost, its bound address
      # (any IP literal when bound to 0.0.0.0) and names given here (DNS-rebinding guard).
      - --allow-host=kiln
      - --farm=nats://nats:4222
      # Queue settings, the same as the workers' (see there).
      - --ack-wait=30
      - --max-deliver=4
      # Threads for the jobs the daemon still runs itself (planning, front jobs); default:
      # every core of the host.
      # - --threads=4
      # Also run farm jobs on N workers inside the daemon (default: none; the workers below
      # run them):
      # - --local-workers=2
    volumes:
      # Read-write: the daemon takes PROJECT/.kiln/daemon.lock and writes PROJECT/.kiln/levels/.
      - ${KILN_PROJECT:?set KILN_PROJECT to the project folder on the host}:/project
      - kiln-cache:/var/cache/kiln
    secrets:
      - kiln_token
    # The dashboard and the HTTP API on the host's loopback (http://127.0.0.1:7777/). Keep
    # the host port 7777: `Host: localhost:PORT` passes only with the daemon's own port.
    ports:
      - "127.0.0.1:7777:7777"
    depends_on:
      nats:
        condition: service_healthy
    healthcheck:
      # `/healthz` answers {"status":"ok",...} once the HTTP server is up; -f fails on any
      # status but 2xx. curl is in the image for this (see deploy/Containerfile).
      test: ["CMD", "curl", "-fsS", "-o", "/dev/null", "http://localhost:7777/healthz"]
      interval: 10s
      timeout: 5s
      retries: 6
      # Opening a large cache and loading the published manifests comes before the server
      # answers.
      start_period: 30s
    restart: unless-stopped

  worker:
    image: ${KILN_IMAGE:-kiln}
    user: "${KILN_UID:-10001}:0"
    command:
      - worker
      - --nats=nats://nats:4222
      - --cas=http://kiln:7777
      # Threads per job. The workers share the host's cores: keep replicas x threads at or
      # under the cores you give the farm (a worker runs one job at a time; more threads make
      # that job faster, with the same bytes for any count).
      - --threads=${KILN_THREADS:-2}
      - --token-file=/run/secrets/kiln_token
      # Written once the worker is connected and the consumer exists, removed when it stops:
      # what the health check below tests.
      - --ready-file=/run/kiln/ready
      # Queue settings: how long a job may go without a heartbeat before it is redelivered,
      # and deliveries before it fails. Applied only by whoever creates the consumer first
      # (here the daemon, which starts before the workers), so give every farm process the
      # same values; see deploy/README.md before changing them on a running farm.
      - --ack-wait=30
      - --max-deliver=4
      # The worker's own store: by default a temporary folder inside the container, removed
      # when the worker exits (each replica has its own; never share one between workers).
    secrets:
      - kiln_token
    deploy:
      replicas: ${KILN_WORKERS:-2}
      # Per-worker caps, matching --threads (uncomment to enforce):
      # resources:
      #   limits:
      #     cpus: "2"
      #     memory: 4g
    depends_on:
      nats:
        condition: service_healthy
      kiln:
        condition: service_healthy
    healthcheck:
      test: ["CMD", "test", "-f", "/run/kiln/ready"]
      interval: 5s
      timeout: 2s
      retries: 3
      start_period: 30s
    # SIGTERM (docker compose stop/down): the worker fetches no new job, finishes the current
    # one, reports and acks it, and exits 0. A tile at final quality takes up to a minute or so
    # at these thread counts; after this grace the job is killed and redelivered to another
    # worker after --ack-wait.
    stop_grace_period: 3m
    restart: unless-stopped

secrets:
  kiln_token:
    file: ${KILN_TOKEN_FILE:-./token}

# Named volumes. A new one takes the owner and mode of the image's folder it is mounted on:
# kiln-cache gets /var/cache/kiln's (uid 10001, group 0, group-writable), so the daemon can
# write it under any KILN_UID.
volumes:
  nats-data:
  kiln-cache:
