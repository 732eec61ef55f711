# Use the official zenoh router (zenohd, image eclipse/zenoh) instead of the project's Python
# router; everything else is unchanged (the other services connect to tcp/router:7447 either way):
#
#   docker compose -f docker-compose.yml -f docker-compose.zenohd.yml up --build --exit-code-from trainer
#
# The tag should match the Python binding's zenoh version (eclipse-zenoh 1.10.2 when this was
# written); FK_ZENOHD_IMAGE picks another.  The image's entrypoint passes its arguments to zenohd.
services:
  router:
    image: ${FK_ZENOHD_IMAGE:-eclipse/zenoh:1.10.2}
    pull_policy: missing
    command: ["--listen", "tcp/0.0.0.0:7447", "--no-multicast-scouting"]
    environment:
      RUST_LOG: ${RUST_LOG:-warn}
