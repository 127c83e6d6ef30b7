# The multi-machine lab: PostgreSQL + Redis, the API (migrates first), GPU Celery worker(s), viewer.
#   docker compose up -d        then: docker compose exec api fardp-lab token alice --role annotator
# More GPU hosts: run the worker service elsewhere with the same FARDP_DATABASE_URL/FARDP_BROKER_URL
# and the artifact volume shared (NFS or similar).
x-lab-env: &lab-env
  FARDP_DATABASE_URL: postgresql+psycopg://fardp:${POSTGRES_PASSWORD:-fardp}@postgres:5432/fardp
  FARDP_BROKER_URL: redis://redis:6379/0
  FARDP_ARTIFACT_ROOT: /data/artifacts
  FARDP_API_HOST: 0.0.0.0
  MUJOCO_GL: egl

services:
  postgres:
    image: postgres:16
    environment:
      POSTGRES_USER: fardp
      POSTGRES_PASSWORD: ${POSTGRES_PASSWORD:-fardp}
      POSTGRES_DB: fardp
    volumes:
      - pgdata:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U fardp -d fardp"]
      interval: 5s
      timeout: 3s
      retries: 20
    restart: unless-stopped

  redis:
    image: redis:7
    command: ["redis-server", "--appendonly", "yes"]  # queued jobs survive a Redis restart
    volumes:
      - redisdata:/data
    healthcheck:
      test: ["CMD", "redis-cli", "ping"]
      interval: 5s
      timeout: 3s
      retries: 20
    restart: unless-stopped

  api:
    build: .
    image: fardp-lab:latest
    # migrations first (also creates the first admin token and prints it to the log)
    command: ["sh", "-c", "fardp-lab migrate && exec fardp-lab api"]
    environment: *lab-env
    ports:
      - "8765:8765"
    volumes:
      - artifacts:/data/artifacts
    depends_on:
      postgres:
        condition: service_healthy
      redis:
        condition: service_healthy
    restart: unless-stopped

  worker:
    image: fardp-lab:latest
    command: ["fardp-lab", "worker"]
    environment: *lab-env
    volumes:
      - artifacts:/data/artifacts
    depends_on:
      api:
        condition: service_started
    deploy:
      resources:
        reservations:
          devices:
            - driver: nvidia
              count: 1
              capabilities: [gpu]
    # docker stop sends SIGTERM: Celery's warm shutdown raises the worker's stop flag; within about a second the
    # running training stage saves a checkpoint at its current step and returns, and the job is requeued as its
    # next attempt, which resumes from that step (demos/eval stop at their next cancel check and run again).
    # The worker then exits, 3-6 s after SIGTERM as measured (mostly Celery's own shutdown). 2m covers
    # a slow step or checkpoint write; only after it does docker SIGKILL, and then the redelivery / reaper
    # recovers the job from its last periodic checkpoint.
    stop_grace_period: 2m
    restart: unless-stopped

  viewer:
    image: fardp-lab:latest
    command: ["fardp-lab", "viewer"]
    environment:
      <<: *lab-env
      FARDP_VIEWER_HOST: 0.0.0.0  # inside the container; what the host exposes is the port line below
    # The viewer answers only clients with a ticket from the API (same tokens and roles), but it is
    # published on the host's loopback unless FARDP_VIEWER_PUBLISH names another address (e.g. 0.0.0.0).
    ports:
      - "${FARDP_VIEWER_PUBLISH:-127.0.0.1}:8766:8766"
    volumes:
      - artifacts:/data/artifacts  # holds .viewer-secret, which signs the tickets the API issues
    depends_on:
      - api
    restart: unless-stopped

volumes:
  pgdata:
  redisdata:
  artifacts:
