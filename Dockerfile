# syntax=docker/dockerfile:1
#
# One image for every comanip service (sim, ur_bridge, sensor_io, safety, controller) and for
# the `comanip` command. compose.yaml picks the service with the command argument:
#   docker run --rm -v "$PWD/config:/config:ro" comanip controller
#     -> python -m comanip.services.controller --config /config/controller.toml
#   docker run --rm comanip comanip --help
#
# The `real` extra adds ur-rtde==1.6.5 (ur_bridge and the UR e-Series sensor source); its
# manylinux wheel needs only libstdc++/libgcc, which the Debian base of python:3.11-slim has.

FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1

WORKDIR /opt/comanip

# The package: the library (src/) and the services (services/, installed as comanip.services).
# pyproject.toml pins eclipse-zenoh, pin, mujoco and (in `real`) ur-rtde.
COPY pyproject.toml README.md ./
COPY src ./src
COPY services ./services
RUN pip install '.[real]'

# Every compiled kernel (comanip.kernels: the controller's and safety's ticks, sensor_io's
# per-sample work, numba): compiled once here, so that no container spends 10-15 s compiling
# at start. For a generic x86-64 CPU, so that the cache matches whatever machine runs the image
# (numba keys its cache by CPU); the kernels are scalar code and lose nothing by it. numba uses
# a cache folder only if it may write to it: it is handed to the service user below.
ENV NUMBA_CACHE_DIR=/opt/numba-cache \
    NUMBA_CPU_NAME=generic
RUN python -c "from comanip.services.runtime.kernels import warm_kernels; warm_kernels()"

# Default settings, one file per service; compose.yaml mounts ./config over it read-only.
COPY config /config
COPY docker/entrypoint.sh /usr/local/bin/comanip-entrypoint
RUN chmod 0755 /usr/local/bin/comanip-entrypoint

# Run as an unprivileged user: nothing here needs root (RTDE and Zenoh are outgoing TCP).
RUN useradd --create-home --uid 10001 --user-group comanip \
    && chown -R comanip:comanip /opt/numba-cache
USER comanip
WORKDIR /home/comanip
ENV MPLCONFIGDIR=/tmp/matplotlib

ENTRYPOINT ["comanip-entrypoint"]
