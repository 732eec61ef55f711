# syntax=docker/dockerfile:1
#
# One image for every freekick process: the zenoh router, the sim server, the trainer and
# the four players.  docker-compose.yml starts one container per process from it.
#
# BASE is any Debian-like image with python3 (>= 3.11) and its venv module.  The default is the
# official slim image; CI builds a local debootstrap image instead and passes
#   --build-arg BASE=localhost/freekick-base
#
# Dependencies: if dist/wheels/ in the build context holds a freekick wheel (and the wheels
# of all its dependencies, for the base image's Python), the install is fully offline
# (pip --no-index); otherwise pip builds the project and fetches its dependencies from PyPI.
ARG BASE=python:3.11-slim

# ---- build stage: the venv with the project and its dependencies --------------------------
FROM ${BASE} AS build
ENV PIP_DISABLE_PIP_VERSION_CHECK=1 PIP_NO_CACHE_DIR=1
COPY . /src
RUN set -eu; \
    python3 -m venv /opt/freekick; \
    if ls /src/dist/wheels/freekick-*.whl >/dev/null 2>&1; then \
        /opt/freekick/bin/pip install --no-index --find-links /src/dist/wheels freekick; \
    else \
        /opt/freekick/bin/pip install /src; \
    fi; \
    /opt/freekick/bin/python -c "import common, sim_server, services, zenoh, msgpack, numpy"

# ---- runtime stage: the venv only (no sources, no wheelhouse), run as a non-root user ------
FROM ${BASE}
ARG FK_UID=10001
ENV PYTHONUNBUFFERED=1 \
    PYTHONDONTWRITEBYTECODE=1 \
    VIRTUAL_ENV=/opt/freekick \
    PATH=/opt/freekick/bin:$PATH
# /data is where the trainer writes its episode log (a named volume or a bind mount in compose);
# /auth holds the bus credentials the compose router writes (the `auth` volume, docs/deployment.md);
# /tls the per-role certificates of docker-compose.tls.yml (the `tls` volume).
RUN groupadd --gid "${FK_UID}" freekick \
 && useradd --no-log-init --uid "${FK_UID}" --gid freekick --home-dir /home/freekick \
        --create-home --shell /usr/sbin/nologin freekick \
 && mkdir -p /data /auth /tls \
 && chown freekick:freekick /data /auth /tls
COPY --from=build /opt/freekick /opt/freekick

USER freekick
WORKDIR /data
EXPOSE 7447/tcp
# Every process closes its zenoh session and exits 0 on SIGTERM; compose also sets
# `init: true` so a tiny init is PID 1 and forwards the signal.
STOPSIGNAL SIGTERM
# Default: the project's own zenoh router (compose gives every service its own command).
CMD ["python", "-m", "common.router", "--listen", "tcp/0.0.0.0:7447"]
