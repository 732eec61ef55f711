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
#
# Overrides: docker-compose.zenohd.yml (official eclipse/zenoh router instead of the project's),
# docker-compose.publish.yml (router port on the host), docker-compose.shared-router.yml
# (several runs, i.e. compose projects, on one router).

name: freekick

x-freekick: &freekick
  image: ${FK_IMAGE:-localhost/freekick:latest}
  # A tiny init as PID 1 forwards SIGTERM; every process also handles SIGTERM itself
  # (closes its zenoh session and exits 0), so `stop` takes well under the grace period.
  init: true
  stop_grace_period: 5s
  restart: "no"
  environment:
    ZENOH_CONNECT: ${ZENOH_CONNECT:-tcp/router:7447}
    FK_RUN: ${FK_RUN:-run1}
    FK_LOG_LEVEL: ${FK_LOG_LEVEL:-WARNING}
  # No depends_on: every process retries its connection to the router for a bounded time
  # (common.bus.open_session), so start order does not matter, and a subset of services can
  # be started against a router elsewhere (docs/deployment.md).

services:
  router:
    <<: *freekick
    command: ["python", "-m", "common.router", "--listen", "tcp/0.0.0.0:7447"]

  server:
    <<: *freekick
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

  trainer:
    <<: *freekick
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

  kicker:
    <<: *freekick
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
