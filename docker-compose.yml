# freekick: the whole training system, one container per process, all from one image.
#
#   docker compose up --build --exit-code-from trainer
#
# runs a zenoh router, the sim server, the trainer and the four players (kicker l1,
# receiver l2, goalie r1, defender r2) for one training run; the trainer's episode log
# ends up on the `episodes` volume as <run>/episodes.csv.  See docs/deployment.md.
#
# Configuration (environment or an .env file beside this file), with defaults:
#   FK_RUN=run1         run id: the zenoh key prefix fk/<run>/... and the log folder name
#   FK_EXPERIMENT=1     experiment number
#   FK_EPISODES=20      episodes in the run
#   FK_SEED=1           seed (server, trainer, learners)
#   FK_TRIAL=0          trial number written to the log
#   ZENOH_CONNECT=tcp/router:7447   the router every process connects to
#   FK_LOG_LEVEL=WARNING  log level of every process
#   FK_DATA=episodes    where /data comes from: the named volume, or a host path (bind mount)
#   FK_IMAGE=localhost/freekick:latest   the project image's tag
#   FK_BASE=python:3.11-slim             the base image the project image is built on
#   FK_INSECURE_BUS=1   an open bus: no credentials, no access control (off unless asked)
#
# Authentication and access control are on: the router writes per-run credentials (zenoh
# user/password per role, 0600 files) into the `auth` volume on its first start and keeps them
# afterwards (`down -v` drops them); every other service reads its own file there
# (FK_AUTH_FILE=/auth/<run>.<role>.json) and waits for it like it waits for the router.  The router
# admits only those users and lets each role send only on its own keys (docs/deployment.md).
#
# Overrides: docker-compose.zenohd.yml (official eclipse/zenoh router instead of the project's),
# docker-compose.publish.yml (router port on the host), docker-compose.shared-router.yml
# (several runs, i.e. compose projects, on one router).

name: freekick

x-env: &env
  ZENOH_CONNECT: ${ZENOH_CONNECT:-tcp/router:7447}
  FK_RUN: ${FK_RUN:-run1}
  FK_LOG_LEVEL: ${FK_LOG_LEVEL:-WARNING}
  FK_INSECURE_BUS: ${FK_INSECURE_BUS:-0}

x-freekick: &freekick
  image: ${FK_IMAGE:-localhost/freekick:latest}
  # A tiny init as PID 1 forwards SIGTERM; every process also handles SIGTERM itself
  # (closes its zenoh session and exits 0), so `stop` takes well under the grace period.
  init: true
  stop_grace_period: 5s
  restart: "no"
  environment: *env
  volumes:
    - auth:/auth
  # No depends_on: every process retries its connection to the router for a bounded time
  # (common.bus.open_session), so start order does not matter, and a subset of services can
  # be started against a router elsewhere (docs/deployment.md).

services:
  router:
    <<: *freekick
    environment:
      <<: *env
      FK_AUTH_USERS: /auth/users.txt
    command: ["python", "-m", "common.router", "--listen", "tcp/0.0.0.0:7447", "--auth-create", "${FK_RUN:-run1}"]

  server:
    <<: *freekick
    environment:
      <<: *env
      FK_AUTH_FILE: /auth/${FK_RUN:-run1}.server.json
    # The only service with a build section: the others use the image it builds
    # (building it once, not once per service).
    build:
      context: .
      dockerfile: Dockerfile
      args:
        BASE: ${FK_BASE:-python:3.11-slim}
    command:
      - python
      - -m
      - sim_server
      - --run
      - ${FK_RUN:-run1}
      - --connect
      - ${ZENOH_CONNECT:-tcp/router:7447}
      - --synch
      - --seed
      - ${FK_SEED:-1}
      # hold at cycle 0 until the trainer and the four players have joined: a reproducible start
      - --wait-for
      - trainer,l1,l2,r1,r2
      # a run replays from its seed only when no cycle times out (as freekick train)
      - --param
      - synch_timeout_ms=10000
      # admit only clients that attach their join token to every cmd (docs/protocol-extensions.md)
      - --require-token

  trainer:
    <<: *freekick
    environment:
      <<: *env
      FK_AUTH_FILE: /auth/${FK_RUN:-run1}.trainer.json
    command:
      - python
      - -m
      - services.trainer
      - --run
      - ${FK_RUN:-run1}
      - --connect
      - ${ZENOH_CONNECT:-tcp/router:7447}
      - --experiment
      - ${FK_EXPERIMENT:-1}
      - --episodes
      - ${FK_EPISODES:-20}
      - --trial
      - ${FK_TRIAL:-0}
      - --seed
      - ${FK_SEED:-1}
      - --out
      - /data/${FK_RUN:-run1}
    volumes:
      - ${FK_DATA:-episodes}:/data
      - auth:/auth

  kicker:
    <<: *freekick
    environment:
      <<: *env
      FK_AUTH_FILE: /auth/${FK_RUN:-run1}.l1.json
    command:
      - python
      - -m
      - services.players.kicker
      - --run
      - ${FK_RUN:-run1}
      - --connect
      - ${ZENOH_CONNECT:-tcp/router:7447}
      - --side
      - l
      - --unum
      - "1"
      - --experiment
      - ${FK_EXPERIMENT:-1}
      - --seed
      - ${FK_SEED:-1}

  receiver:
    <<: *freekick
    environment:
      <<: *env
      FK_AUTH_FILE: /auth/${FK_RUN:-run1}.l2.json
    command:
      - python
      - -m
      - services.players.receiver
      - --run
      - ${FK_RUN:-run1}
      - --connect
      - ${ZENOH_CONNECT:-tcp/router:7447}
      - --side
      - l
      - --unum
      - "2"
      - --experiment
      - ${FK_EXPERIMENT:-1}
      - --seed
      - ${FK_SEED:-1}

  defender:
    <<: *freekick
    environment:
      <<: *env
      FK_AUTH_FILE: /auth/${FK_RUN:-run1}.r2.json
    command:
      - python
      - -m
      - services.players.defender
      - --run
      - ${FK_RUN:-run1}
      - --connect
      - ${ZENOH_CONNECT:-tcp/router:7447}
      - --side
      - r
      - --unum
      - "2"

  goalie:
    <<: *freekick
    environment:
      <<: *env
      FK_AUTH_FILE: /auth/${FK_RUN:-run1}.r1.json
    command:
      - python
      - -m
      - services.players.goalie
      - --run
      - ${FK_RUN:-run1}
      - --connect
      - ${ZENOH_CONNECT:-tcp/router:7447}
      - --side
      - r
      - --unum
      - "1"

volumes:
  episodes: {}
  auth: {}
