# Use the official zenoh router (zenohd, image eclipse/zenoh) instead of the project's Python
# router; everything else is unchanged (the other services connect to tcp/router:7447 either way):
#
#   docker compose run --rm --no-deps server python -m common.auth create --dir /auth \
#       --run "${FK_RUN:-run1}" --keep --zenohd-config /auth/zenohd.json5
#   docker compose -f docker-compose.yml -f docker-compose.zenohd.yml up --build --exit-code-from trainer
#
# zenohd cannot write the run's credentials itself, so the first command does (into the `auth`
# volume, as the project router would: a user and a password per role, and a zenohd config with the
# users file and the ACL); zenohd reads that config.  An open bus (FK_INSECURE_BUS=1) needs no first
# command but a zenohd without "-c" (docs/deployment.md).
#
# The tag should match the Python binding's zenoh version (eclipse-zenoh 1.10.2 when this was
# written); FK_ZENOHD_IMAGE picks another.  The image's entrypoint passes its arguments to zenohd.
services:
  router:
    image: ${FK_ZENOHD_IMAGE:-eclipse/zenoh:1.10.2}
    pull_policy: missing
    command: ["-c", "/auth/zenohd.json5", "--listen", "tcp/0.0.0.0:7447", "--no-multicast-scouting"]
    environment:
      RUST_LOG: ${RUST_LOG:-warn}
    volumes:
      - auth:/auth:ro
