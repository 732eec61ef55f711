# Mutual TLS per role instead of user/password (docs/deployment.md, "mTLS in compose"): an init
# service `certs` writes a CA, the router's bundle and one bundle per role into the `tls` volume
# (python -m common.tls create), the router listens on tls/ with the router bundle only, and every
# other service presents the certificate of its own role (CN <run>.<role>, FK_TLS_DIR).
#
#   ZENOH_CONNECT=tls/router:7447 docker compose -f docker-compose.yml -f docker-compose.tls.yml \
#       up --build --exit-code-from trainer
#
# ZENOH_CONNECT must name the tls/ endpoint (the services' --connect comes from it): a process with
# a bundle and a tcp/ endpoint stops at once with one line saying so.  The certificates are made on
# the first `up` and kept afterwards (`down -v` drops them; so does a change of FK_RUN or
# FK_TLS_HOSTS, which needs a `down -v` to take effect).  Further configuration:
#   FK_TLS_HOSTS=        extra names/addresses in the router certificate's SAN, comma-separated
#                        (the router's service name `router` is always there): how clients on other
#                        machines reach it, e.g. router.example,192.0.2.10
#   FK_TLS_DATA=tls      where /tls comes from: the named volume, or a host directory holding bundles
#                        made elsewhere (readable by the image's user, uid 10001)
# The auth volume and FK_AUTH_* are unused: no password exists.  With docker-compose.publish.yml the
# router's tls/ port is reachable from other machines.

x-tls: &tls
  depends_on:
    certs:
      condition: service_completed_successfully
  volumes:
    - ${FK_TLS_DATA:-tls}:/tls

services:
  certs:
    image: ${FK_IMAGE:-localhost/freekick:latest}
    restart: "no"
    environment:
      FK_RUN: ${FK_RUN:-run1}
    volumes:
      - ${FK_TLS_DATA:-tls}:/tls
    command:
      - sh
      - -c
      - >-
        test -f /tls/.created-${FK_RUN:-run1}
        || { python -m common.tls create --dir /tls --run ${FK_RUN:-run1} --host router,${FK_TLS_HOSTS:-router}
        && touch /tls/.created-${FK_RUN:-run1}; }

  router:
    <<: *tls
    environment:
      FK_AUTH_USERS: ""
    command: ["python", "-m", "common.router", "--listen", "tls/0.0.0.0:7447", "--tls-dir", "/tls/router"]

  server:
    <<: *tls
    environment:
      FK_AUTH_FILE: ""
      FK_TLS_DIR: /tls/${FK_RUN:-run1}.server

  trainer:
    <<: *tls
    environment:
      FK_AUTH_FILE: ""
      FK_TLS_DIR: /tls/${FK_RUN:-run1}.trainer

  kicker:
    <<: *tls
    environment:
      FK_AUTH_FILE: ""
      FK_TLS_DIR: /tls/${FK_RUN:-run1}.l1

  receiver:
    <<: *tls
    environment:
      FK_AUTH_FILE: ""
      FK_TLS_DIR: /tls/${FK_RUN:-run1}.l2

  defender:
    <<: *tls
    environment:
      FK_AUTH_FILE: ""
      FK_TLS_DIR: /tls/${FK_RUN:-run1}.r2

  goalie:
    <<: *tls
    environment:
      FK_AUTH_FILE: ""
      FK_TLS_DIR: /tls/${FK_RUN:-run1}.r1

volumes:
  tls: {}
