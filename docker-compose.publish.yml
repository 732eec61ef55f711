# Publish the router's zenoh port on the host, so that processes outside this compose project
# (on this machine, or on other machines) can join the bus with ZENOH_CONNECT=tcp/<host>:<port>.
# Loopback only by default; FK_ROUTER_BIND=0.0.0.0 (or one interface's address) opens it to the network.
#
#   docker compose -f docker-compose.yml -f docker-compose.publish.yml up -d router
services:
  router:
    ports:
      - "${FK_ROUTER_BIND:-127.0.0.1}:${FK_ROUTER_PORT:-7447}:7447"
