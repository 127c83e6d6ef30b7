# One image for api, worker and viewer (docker-compose.yml picks the command).
# CPU torch by default; for GPU workers build with --build-arg TORCH_INDEX=https://download.pytorch.org/whl/cu124
FROM python:3.11-slim

ARG TORCH_INDEX=https://download.pytorch.org/whl/cpu
ENV PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    MUJOCO_GL=egl

RUN apt-get update \
 && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends \
      libegl1 libegl-mesa0 libgl1-mesa-dri libgbm1 \
 && rm -rf /var/lib/apt/lists/*

WORKDIR /app
RUN pip install --index-url "$TORCH_INDEX" "torch>=2.4"
COPY pyproject.toml README.md ./
COPY fardp ./fardp
COPY backend ./backend
COPY configs ./configs
COPY migrations ./migrations
COPY alembic.ini ./
RUN pip install -e ".[lab]"

RUN useradd --create-home lab && mkdir -p /data/artifacts && chown -R lab /data
USER lab
ENV FARDP_DATA_DIR=/data FARDP_ARTIFACT_ROOT=/data/artifacts
EXPOSE 8765 8766
CMD ["fardp-lab", "api"]
