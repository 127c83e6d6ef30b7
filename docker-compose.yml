# The multi-machine lab: PostgreSQL + Redis, MinIO (the S3-compatible artifact store), the API (migrates first),
# a GPU worker (training stages) and a CPU worker (demos and eval), the viewer.
#   docker compose up -d        then: docker compose exec api fardp-lab token alice --role annotator
# Workers share no disk: each runs its jobs in its own scratch volume and keeps every checkpoint, DONE.json,
# stage file, eval record and config.yaml in the store as it is written, so any worker resumes any job.
# Another machine as a worker: install the image (or `pip install .[lab]`) there and run
#   FARDP_DATABASE_URL=postgresql+psycopg://fardp:...@<this host>:5432/fardp \
#   FARDP_BROKER_URL=redis://<this host>:6379/0 \
#   FARDP_ARTIFACT_URL=s3://fardp/artifacts FARDP_ARTIFACT_ENDPOINT_URL=http://<this host>:9000 \
#   AWS_ACCESS_KEY_ID=... AWS_SECRET_ACCESS_KEY=... fardp-lab worker --queues gpu --concurrency 1
# (only the database, broker and store URLs, and the store's keys; publish 5432, 6379 and 9000 to that network).
x-lab-env: &lab-env
  FARDP_DATABASE_URL: postgresql+psycopg://fardp:${POSTGRES_PASSWORD:-fardp}@postgres:5432/fardp
  FARDP_BROKER_URL: redis://redis:6379/0
  FARDP_ARTIFACT_URL: s3://fardp/artifacts
  FARDP_ARTIFACT_ENDPOINT_URL: http://minio:9000
  AWS_ACCESS_KEY_ID: ${MINIO_ROOT_USER:-fardp}
  AWS_SECRET_ACCESS_KEY: ${MINIO_ROOT_PASSWORD:-fardp-minio}
  AWS_DEFAULT_REGION: us-east-1
  FARDP_ARTIFACT_ROOT: /data/artifacts  # this container's own folder (the viewer's ticket secret, stop flags)
  FARDP_SCRATCH_DIR: /scratch  # where a worker runs its jobs
  # the training stages go to GPU workers, demos and eval to CPU ones (a job may name other queues per stage)
  FARDP_QUEUE: gpu
  FARDP_STAGE_QUEUES: demos=cpu,eval=cpu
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

  minio:
    image: minio/minio:latest
    command: ["server", "/data", "--console-address", ":9001"]
    environment:
      MINIO_ROOT_USER: ${MINIO_ROOT_USER:-fardp}
      MINIO_ROOT_PASSWORD: ${MINIO_ROOT_PASSWORD:-fardp-minio}
    volumes:
      - miniodata:/data
    healthcheck:
      test: ["CMD", "mc", "ready", "local"]
      interval: 5s
      timeout: 3s
      retries: 20
    restart: unless-stopped

  minio-bucket:  # creates the bucket once; exits
    image: minio/mc:latest
    entrypoint: ["sh", "-c", "mc alias set lab http://minio:9000 \"$$MINIO_ROOT_USER\" \"$$MINIO_ROOT_PASSWORD\" && mc mb --ignore-existing lab/fardp"]
    environment:
      MINIO_ROOT_USER: ${MINIO_ROOT_USER:-fardp}
      MINIO_ROOT_PASSWORD: ${MINIO_ROOT_PASSWORD:-fardp-minio}
    depends_on:
      minio:
        condition: service_healthy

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
      minio-bucket:
        condition: service_completed_successfully
    restart: unless-stopped

  worker-gpu:
    image: fardp-lab:latest
    command: ["fardp-lab", "worker", "--queues", "gpu", "--concurrency", "1"]
    environment: *lab-env
    hostname: worker-gpu  # the host name the job page shows for the stages it runs
    volumes:
      - scratch-gpu:/scratch  # its own disk: no volume in common with another worker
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

  worker-cpu:
    image: fardp-lab:latest
    command: ["fardp-lab", "worker", "--queues", "cpu", "--concurrency", "1"]
    environment: *lab-env
    hostname: worker-cpu
    volumes:
      - scratch-cpu:/scratch
    depends_on:
      api:
        condition: service_started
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
  miniodata:
  artifacts:  # the API host's own folder, shared by the API and the viewer only
  scratch-gpu:
  scratch-cpu:
