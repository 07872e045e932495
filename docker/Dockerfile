# kuavo-cdm-mpc: the workspace in a container, set up through the same path as CI
# (./kuavo creates .venv from requirements.lock and colcon-builds ros2_ws).
#
#   docker build -f docker/Dockerfile -t kuavo-cdm-mpc .
#   docker run --rm -v "$PWD/runs:/work/kuavo-cdm-mpc/runs" kuavo-cdm-mpc            # ./kuavo demo
#   docker run --rm kuavo-cdm-mpc ./kuavo test                                       # all tests
#   docker run --rm -v "$PWD/runs:/work/kuavo-cdm-mpc/runs" kuavo-cdm-mpc ./kuavo review runs
#
# Debian 12 with Python 3.11, as on the machines CI runs on. ROS 2 Jazzy comes from the
# PyPI wheels pinned in requirements.lock (no apt ROS needed).
FROM python:3.11.7-slim-bookworm

# EGL for MuJoCo's headless renderer (keyframe pictures); git for the tests that clone.
RUN apt-get update \
 && apt-get install -y --no-install-recommends libegl1 libgl1 libgomp1 git \
 && rm -rf /var/lib/apt/lists/*

ENV MUJOCO_GL=egl \
    OMP_NUM_THREADS=1 \
    PYTHONUNBUFFERED=1

WORKDIR /work/kuavo-cdm-mpc
COPY . .
# The set-up step of every ./kuavo call (and so of .ci/run): venv from the lock, colcon build.
RUN ./kuavo env >/dev/null

CMD ["./kuavo", "demo"]
