# Several training runs (compose projects with different FK_RUN) on one router, on one host.
# Every project joins one pre-created network instead of its own, so the service name `router`
# resolves to the one router container; zenoh keys are per run (fk/<run>/...), so runs do not mix.
#
#   docker network create freekick-bus
#   FK_RUNS=a,b docker compose -p fk-bus -f docker-compose.yml -f docker-compose.shared-router.yml up -d router
#   FK_RUN=a docker compose -p fk-a -f docker-compose.yml -f docker-compose.shared-router.yml \
#       up --exit-code-from trainer server trainer kicker receiver defender goalie
#   FK_RUN=b docker compose -p fk-b ... (the same)
#
# Start the router in its own project only: a second router on the same network would answer
# to the same name.  FK_RUNS lists the runs the router writes credentials for (every role of each);
# they share one `auth` volume (FK_AUTH_VOLUME), so each run's services find their files there.
# See docs/deployment.md.
networks:
  default:
    name: ${FK_NETWORK:-freekick-bus}
    external: true

volumes:
  auth:
    name: ${FK_AUTH_VOLUME:-freekick-auth}

services:
  router:
    command: ["python", "-m", "common.router", "--listen", "tcp/0.0.0.0:7447", "--auth-create", "${FK_RUNS:-a,b}"]
