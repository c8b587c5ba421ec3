# One image for every Python service of bivla (docker-compose.yml picks the command).
# CPU torch by default; for CUDA: docker compose build --build-arg TORCH_VARIANT=cu128
FROM python:3.11-slim

ARG TORCH_VARIANT=cpu
ENV PYTHONUNBUFFERED=1 MUJOCO_GL=egl PIP_NO_CACHE_DIR=1

# EGL (Mesa) for MuJoCo's offscreen rendering; libgl for OpenCV's headless build.
RUN apt-get update \
    && apt-get install -y --no-install-recommends libegl1 libgl1 libglib2.0-0 \
    && rm -rf /var/lib/apt/lists/*

WORKDIR /app
RUN pip install torch==2.13.0 --index-url https://download.pytorch.org/whl/${TORCH_VARIANT}
COPY pyproject.toml README.md ./
COPY bivla ./bivla
COPY services ./services
COPY checkpoints ./checkpoints
RUN pip install .

VOLUME ["/data"]
