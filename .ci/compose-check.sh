#!/usr/bin/env bash
# .ci/compose-check.sh -- prove that `docker compose up` runs freekick end to end, on a machine
# with no Docker engine and no registry access, daemonless with podman + podman-compose.
#
# Steps (each one bounded by `timeout`, its wall time printed):
#   tools    install podman, debootstrap, iptables, runc, catatonit (apt) and podman-compose (PyPI,
#            in its own venv); write a containers.conf of our own (runc, ulimits) used via CONTAINERS_CONF
#   base     debootstrap --variant=minbase (python3, python3-venv, ca-certificates) from the same Debian
#            mirror as the host's apt sources, host CAs added, `podman import` as localhost/freekick-base
#            (skipped when the image exists; FK_CI_REBUILD_BASE=1 forces it)
#   wheels   the project's wheel plus every dependency's wheel for the base image's Python, into
#            dist/wheels/ (gitignored, cached between runs) so the image build needs no network
#   image    podman build --network none --build-arg BASE=localhost/freekick-base
#   compose  full:  podman-compose up --exit-code-from trainer (all seven services), then check that
#                   <run>/episodes.csv on the `episodes` volume has FK_EPISODES data rows; a container
#                   that had to be killed (exit 137 = SIGTERM not handled in time) is a warning, or a
#                   failure with FK_CI_STRICT_STOP=1
#            tls:   the same with docker-compose.tls.yml on top (mutual TLS per role): first `up certs`
#                   (the init service writes the bundles into the `tls` volume; checked: a router bundle
#                   and one per role, keys 0600, the router's SAN), then `up --no-deps` of the seven
#                   services with ZENOH_CONNECT=tls/router:7447, the same episodes.csv check
#            smoke: router (+ sim server when it exists) detached, a probe container reaches the router
#                   by service name (and the server's status queryable), then a timed stop
#   down     podman-compose down -v (also on failure or timeout, from the EXIT trap)
#
# Usage: bash .ci/compose-check.sh [auto|full|smoke|tls]  (auto, the default: full once services/trainer/trainer.py
#        exists, smoke before).  Safe to rerun; exits non-zero on any failure.
# Environment: FK_EPISODES (20), FK_RUN (ci), FK_EXPERIMENT (1), FK_SEED (1), FK_TRIAL (0),
#        FK_CI_CACHE (/var/cache/freekick-ci), FK_CI_PROJECT (freekick-ci), FK_CI_UP_TIMEOUT (300 s),
#        FK_CI_KEEP=1 (leave the containers and volume for inspection), FK_CI_REBUILD_BASE=1,
#        FK_CI_SHARED=1 (full mode: also two runs at once on one shared router, FK_CI_SHARED_EPISODES each).
set -euo pipefail

ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
MODE=${1:-auto}
CACHE=${FK_CI_CACHE:-/var/cache/freekick-ci}
PROJECT=${FK_CI_PROJECT:-freekick-ci}
BASE_IMAGE=${FK_CI_BASE_IMAGE:-localhost/freekick-base:latest}
IMAGE=${FK_CI_IMAGE:-localhost/freekick:ci}
UP_TIMEOUT=${FK_CI_UP_TIMEOUT:-300}
PODMAN_COMPOSE_VERSION=1.6.0
COMPOSE_FILE="$ROOT/docker-compose.yml"
COMPOSE_FILES=(-f "$COMPOSE_FILE")     # tls mode: docker-compose.tls.yml on top
WHEELS="$ROOT/dist/wheels"

export FK_RUN=${FK_RUN:-ci}
export FK_EPISODES=${FK_EPISODES:-20}
export FK_EXPERIMENT=${FK_EXPERIMENT:-1}
export FK_SEED=${FK_SEED:-1}
export FK_TRIAL=${FK_TRIAL:-0}
export FK_IMAGE=$IMAGE
export FK_BASE=$BASE_IMAGE
export CONTAINERS_CONF="$CACHE/containers.conf"
export DEBIAN_FRONTEND=noninteractive
unset FK_DATA ZENOH_CONNECT   # the compose defaults (named volume, tcp/router:7447) are what is checked

case "$MODE" in
  auto) if [[ -f "$ROOT/services/trainer/trainer.py" ]]; then MODE=full; else MODE=smoke; fi ;;
  full|smoke) ;;
  tls) COMPOSE_FILES+=(-f "$ROOT/docker-compose.tls.yml")
       export ZENOH_CONNECT=tls/router:7447 ;;   # the services' --connect: the router listens on tls/ only
  *) echo "usage: $0 [auto|full|smoke|tls]" >&2; exit 2 ;;
esac

# ---------------------------------------------------------------- step bookkeeping
T_START=$(date +%s.%N)
STEP="" ; STEP_T0=0 ; SUMMARY=() ; COMPOSE_STARTED=0
PC="$CACHE/venv/bin/podman-compose"

log() { echo "[compose-check] $*"; }
secs() { awk -v a="$1" -v b="$(date +%s.%N)" 'BEGIN { printf "%.1f", b - a }'; }
begin() { STEP=$1; STEP_T0=$(date +%s.%N); log ">>> $STEP"; }
end() {
  local t; t=$(secs "$STEP_T0")
  log "<<< $STEP: ${t} s${1:+ ($1)}"
  SUMMARY+=("$(printf '%-8s %7s s  %s' "$STEP" "$t" "${1:-}")")
  STEP=""
}
quiet_pip() { grep -v "is ignored: it is neither a file nor a directory" || true; }   # this host's pip.conf noise
compose() { "$PC" -p "$PROJECT" "${COMPOSE_FILES[@]}" "$@"; }

# Remove this script's projects by their compose label (its own project and the shared-router
# ones): containers, volumes, networks.  Used before a run (leftovers of an interrupted or
# FK_CI_KEEP run) and after it (whatever `down` could not remove).
clean_projects() {
  local p left
  for p in "$PROJECT" "${PROJECT}-bus" "${PROJECT}-a" "${PROJECT}-b"; do
    left=$(podman ps -aq --filter "label=io.podman.compose.project=$p" 2>/dev/null || true)
    if [[ -n $left ]]; then timeout 60 podman rm -f -t 5 $left >/dev/null 2>&1 || true; fi
    timeout 30 podman volume rm -f "${p}_episodes" >/dev/null 2>&1 || true
    timeout 30 podman volume rm -f "${p}_auth" "${p}-auth" "${p}_tls" >/dev/null 2>&1 || true
    timeout 30 podman network rm -f "${p}_default" >/dev/null 2>&1 || true
  done
  timeout 30 podman network rm -f "${PROJECT}-bus" >/dev/null 2>&1 || true
}

teardown() {
  [[ $COMPOSE_STARTED == 1 ]] || return 0
  if [[ ${FK_CI_KEEP:-0} == 1 ]]; then
    log "FK_CI_KEEP=1: leaving project $PROJECT (and ${PROJECT}-bus/-a/-b with FK_CI_SHARED=1) in place; the next run cleans them"
    return 0
  fi
  local t0; t0=$(date +%s.%N)
  timeout 120 "$PC" -p "$PROJECT" "${COMPOSE_FILES[@]}" down -v -t 10 >/dev/null 2>&1 || true
  clean_projects
  COMPOSE_STARTED=0
  SUMMARY+=("$(printf '%-8s %7s s' down "$(secs "$t0")")")
}

on_exit() {
  local rc=$?
  set +e
  if [[ -n $STEP ]]; then log "FAILED in step '$STEP' after $(secs "$STEP_T0") s (exit $rc)"; fi
  teardown
  log "wall times:"
  for line in "${SUMMARY[@]}"; do log "  $line"; done
  log "  total    $(secs "$T_START") s  (mode $MODE, exit $rc)"
  exit $rc
}
trap on_exit EXIT

# ---------------------------------------------------------------- tools
begin tools
mkdir -p "$CACHE"
need_apt=()
command -v podman >/dev/null || need_apt+=(podman)
command -v debootstrap >/dev/null || need_apt+=(debootstrap)
command -v iptables >/dev/null || need_apt+=(iptables)           # netavark needs it for bridge networks
command -v runc >/dev/null || need_apt+=(runc)
[[ -x /usr/libexec/podman/catatonit ]] || need_apt+=(catatonit)  # `init: true`
[[ -x /usr/lib/podman/netavark ]] || need_apt+=(netavark aardvark-dns)  # network + service-name DNS
[[ -f /usr/share/keyrings/debian-archive-keyring.gpg ]] || need_apt+=(debian-archive-keyring)
if ((${#need_apt[@]})); then
  log "apt-get install ${need_apt[*]}"
  timeout 300 apt-get -q -o DPkg::Lock::Timeout=120 update >/dev/null
  timeout 600 apt-get install -y -q -o DPkg::Lock::Timeout=120 --no-install-recommends \
    "${need_apt[@]}" uidmap slirp4netns fuse-overlayfs >/dev/null
fi
if ! [[ -x $PC ]] || ! "$PC" --version 2>/dev/null | grep -q "$PODMAN_COMPOSE_VERSION"; then
  log "pip install podman-compose==$PODMAN_COMPOSE_VERSION (venv $CACHE/venv)"
  timeout 120 python3 -m venv "$CACHE/venv"
  timeout 300 "$CACHE/venv/bin/pip" install -q "podman-compose==$PODMAN_COMPOSE_VERSION"
fi
# Our own containers.conf (podman reads only this file when CONTAINERS_CONF is set): runc, and
# ulimits high enough for zenoh's threads and sockets in every container.
cat > "$CONTAINERS_CONF" <<'EOF'
[containers]
default_ulimits = ["nofile=20000:20000", "nproc=32768:32768"]
log_driver = "k8s-file"

[engine]
runtime = "runc"
events_logger = "file"
EOF
end "$(podman --version), $("$PC" --version 2>/dev/null | grep -i podman-compose)"

# ---------------------------------------------------------------- base image
begin base
if [[ ${FK_CI_REBUILD_BASE:-0} != 1 ]] && podman image exists "$BASE_IMAGE"; then
  end "cached $BASE_IMAGE"
else
  # The mirror of the host's apt sources (deb822 .sources or one-line .list), main suite only.
  read -r MIRROR SUITE < <(python3 - <<'EOF'
import glob, re
codename = ""
for line in open("/etc/os-release"):
    if line.startswith("VERSION_CODENAME="):
        codename = line.split("=", 1)[1].strip().strip('"')
found = []
for path in sorted(glob.glob("/etc/apt/sources.list.d/*.sources")):
    for stanza in re.split(r"\n\s*\n", open(path).read()):
        f = {}
        for l in stanza.splitlines():
            if ":" in l and not l.lstrip().startswith("#"):
                k, v = l.split(":", 1)
                f[k.strip().lower()] = v.split()
        if "deb" in f.get("types", []) and (f.get("enabled", ["yes"])[0] != "no"):
            for uri in f.get("uris", []):
                for s in f.get("suites", []):
                    found.append((uri, s))
for path in ["/etc/apt/sources.list"] + sorted(glob.glob("/etc/apt/sources.list.d/*.list")):
    try:
        lines = open(path).read().splitlines()
    except OSError:
        continue
    for l in lines:
        l = re.sub(r"\[[^]]*\]", "", l.split("#", 1)[0]).split()
        if len(l) >= 3 and l[0] == "deb":
            found.append((l[1], l[2]))
pick = [(u, s) for u, s in found if s == codename and "debian" in u and "security" not in u]
uri, suite = pick[0] if pick else ("http://deb.debian.org/debian", codename or "bookworm")
print(uri.rstrip("/"), suite)
EOF
)
  log "debootstrap $SUITE from $MIRROR"
  ROOTFS="$CACHE/rootfs.tmp"
  rm -rf "$ROOTFS"
  timeout 900 debootstrap --variant=minbase --include=python3,python3-venv,ca-certificates \
    "$SUITE" "$ROOTFS" "$MIRROR" > "$CACHE/debootstrap.log" 2>&1 \
    || { tail -20 "$CACHE/debootstrap.log"; exit 1; }
  # Trust the host's certificate authorities too (pip in a container build, if it ever goes online).
  if compgen -G "/usr/local/share/ca-certificates/*.crt" >/dev/null; then
    cp /usr/local/share/ca-certificates/*.crt "$ROOTFS/usr/local/share/ca-certificates/"
    timeout 120 chroot "$ROOTFS" update-ca-certificates >/dev/null 2>&1 || true
  fi
  rm -rf "$ROOTFS"/var/cache/apt/archives/*.deb "$ROOTFS"/var/lib/apt/lists/*
  tar --numeric-owner -C "$ROOTFS" -c . \
    | timeout 300 podman import --change 'CMD ["python3"]' --change 'ENV LANG=C.UTF-8' - "$BASE_IMAGE" >/dev/null
  rm -rf "$ROOTFS"
  end "built $BASE_IMAGE: debootstrap $SUITE from $MIRROR"
fi
BASE_PY=$(timeout 60 podman run --rm --network none "$BASE_IMAGE" \
  python3 -c 'import sys; print("%d.%d" % sys.version_info[:2])')
log "base image Python: $BASE_PY"
python3 - "$BASE_PY" <<'EOF' || { echo "the base image's Python is older than the project needs (>= 3.11)" >&2; exit 1; }
import sys
sys.exit(0 if tuple(map(int, sys.argv[1].split("."))) >= (3, 11) else 1)
EOF

# ---------------------------------------------------------------- wheels
begin wheels
mkdir -p "$WHEELS"
rm -f "$WHEELS"/freekick-*.whl
SRC=$(mktemp -d)
# build the project's wheel from a clean copy (a stale build/ could smuggle deleted files into it)
tar -C "$ROOT" --exclude=./.git --exclude=./build --exclude=./dist --exclude='*.egg-info' \
  --exclude='__pycache__' --exclude=./runs --exclude=./out -cf - . | tar -C "$SRC" -xf -
# a fixed SOURCE_DATE_EPOCH makes the wheel byte-identical for identical sources: the image stays cached
SOURCE_DATE_EPOCH=315532800 timeout 300 python3 -m pip wheel -q --no-deps -w "$WHEELS" "$SRC" 2> >(quiet_pip >&2)
rm -rf "$SRC"
mapfile -t DEPS < <(python3 -c 'import tomllib,sys; [print(d) for d in tomllib.load(open(sys.argv[1],"rb"))["project"]["dependencies"]]' "$ROOT/pyproject.toml")
ARCH=$(uname -m)
PLATFORMS=()
for minor in $(seq 40 -1 17); do PLATFORMS+=(--platform "manylinux_2_${minor}_${ARCH}"); done
PLATFORMS+=(--platform "manylinux2014_${ARCH}" --platform "linux_${ARCH}")
timeout 900 python3 -m pip download -q --only-binary=:all: --implementation cp --python-version "$BASE_PY" \
  "${PLATFORMS[@]}" -d "$WHEELS" "${DEPS[@]}" 2> >(quiet_pip >&2)
end "$(ls "$WHEELS" | wc -l) wheels for cp${BASE_PY/./}, $(du -sh "$WHEELS" | cut -f1)"

# ---------------------------------------------------------------- image
begin image
timeout 900 podman build -q --network none --build-arg "BASE=$BASE_IMAGE" -t "$IMAGE" -f "$ROOT/Dockerfile" "$ROOT" >/dev/null
[[ $(timeout 60 podman run --rm --network none "$IMAGE" id -un) == freekick ]] \
  || { echo "the image does not run as the non-root user freekick" >&2; exit 1; }
end "$IMAGE $(podman image inspect "$IMAGE" --format '{{.Size}}' | awk '{ printf "%.0f MB", $1 / 1e6 }')"

# ---------------------------------------------------------------- compose
clean_projects   # a previous run's leftovers
COMPOSE_STARTED=1

if [[ $MODE == full || $MODE == tls ]]; then
  UP_SERVICES=()
  if [[ $MODE == tls ]]; then
    # the init service first, on its own: `up --exit-code-from` stops everything when any container
    # exits, the one-shot certs included
    begin certs
    timeout 120 "$PC" -p "$PROJECT" "${COMPOSE_FILES[@]}" up --no-build certs | grep -v -E '^[0-9a-f]{64}$' || true
    code=$(podman inspect "${PROJECT}_certs_1" --format '{{.State.ExitCode}}' 2>/dev/null || echo none)
    [[ $code == 0 ]] || { log "the certs service exited $code"; podman logs --tail 20 "${PROJECT}_certs_1"; exit 1; }
    TLSVOL=$(podman volume inspect "${PROJECT}_tls" --format '{{.Mountpoint}}')
    for b in router "$FK_RUN".{server,trainer,l1,l2,r1,r2}; do
      for f in ca.pem cert.pem key.pem; do
        [[ -f $TLSVOL/$b/$f ]] || { log "no $b/$f in the tls volume"; exit 1; }
      done
      [[ $(stat -c %a "$TLSVOL/$b/key.pem") == 600 ]] || { log "$b/key.pem is not mode 0600"; exit 1; }
    done
    SAN=$(python3 -c 'import sys; from cryptography import x509; c = x509.load_pem_x509_certificate(open(sys.argv[1], "rb").read()); print(", ".join(str(n.value) for n in c.extensions.get_extension_for_class(x509.SubjectAlternativeName).value))' "$TLSVOL/router/cert.pem" 2>/dev/null || echo "?")
    end "router bundle + 6 role bundles, keys 0600, router SAN: $SAN"
    UP_SERVICES=(--no-deps router server trainer kicker receiver defender goalie)
  fi
  begin compose
  log "podman-compose up --exit-code-from trainer (run $FK_RUN, $FK_EPISODES episodes, experiment $FK_EXPERIMENT, ${ZENOH_CONNECT:-tcp/router:7447})"
  rc=0
  set +e
  timeout "$UP_TIMEOUT" "$PC" -p "$PROJECT" "${COMPOSE_FILES[@]}" up --no-build --exit-code-from trainer "${UP_SERVICES[@]}" \
    | grep -v -E '^[0-9a-f]{64}$'          # drop the ids podman prints for each created object
  rc=${PIPESTATUS[0]}
  set -e
  log "containers:"
  podman ps -a --filter "label=io.podman.compose.project=$PROJECT" --format '  {{.Names}} exit={{.ExitCode}} {{.Status}}'
  if [[ $rc != 0 ]]; then log "compose up exited $rc (124 = timeout after ${UP_TIMEOUT} s)"; exit 1; fi
  killed=$(podman ps -a --filter "label=io.podman.compose.project=$PROJECT" --format '{{.Names}} {{.ExitCode}}' | awk '$2 == 137 { print $1 }')
  if [[ -n $killed ]]; then
    log "WARNING: killed after the grace period (SIGTERM not handled in time): $killed"
    [[ ${FK_CI_STRICT_STOP:-0} != 1 ]] || exit 1
  fi
  VOL=$(podman volume inspect "${PROJECT}_episodes" --format '{{.Mountpoint}}')
  CSV="$VOL/$FK_RUN/episodes.csv"
  [[ -f $CSV ]] || { log "no $FK_RUN/episodes.csv on the volume; it holds:"; find "$VOL" -maxdepth 3 | sed 's/^/  /'; exit 1; }
  ROWS=$(python3 -c 'import csv,sys; r=list(csv.reader(open(sys.argv[1]))); print(len([x for x in r[1:] if x]))' "$CSV")
  log "episodes.csv: $ROWS data rows (expected $FK_EPISODES); head:"
  head -3 "$CSV" | sed 's/^/  /'
  [[ $ROWS == "$FK_EPISODES" ]] || { log "wrong number of episode rows"; exit 1; }
  end "$FK_EPISODES episodes, exit code 0, log on volume ${PROJECT}_episodes"

  if [[ $MODE == full && ${FK_CI_SHARED:-0} == 1 ]]; then
    # docs/deployment.md "Several runs on one router": a router project plus two run projects on
    # one pre-created network (docker-compose.shared-router.yml), both runs at the same time.
    begin shared
    SHARED_NET="${PROJECT}-bus"
    SHARED_EPISODES=${FK_CI_SHARED_EPISODES:-10}
    podman network exists "$SHARED_NET" || timeout 30 podman network create "$SHARED_NET" >/dev/null
    # the router writes both runs' credentials into one auth volume the run projects share
    SHARED_PC=(env "FK_NETWORK=$SHARED_NET" "FK_RUNS=$FK_RUN-a,$FK_RUN-b" "FK_AUTH_VOLUME=${PROJECT}-auth"
               "$PC" -f "$COMPOSE_FILE" -f "$ROOT/docker-compose.shared-router.yml")
    timeout 120 "${SHARED_PC[@]}" -p "${PROJECT}-bus" up --no-build -d router 2>&1 | grep -v -E '^[0-9a-f]{64}$' || true
    for r in a b; do
      FK_RUN="$FK_RUN-$r" FK_EPISODES=$SHARED_EPISODES timeout 120 "${SHARED_PC[@]}" -p "${PROJECT}-$r" up --no-build -d \
        server trainer kicker receiver defender goalie 2>&1 | grep -v -E '^[0-9a-f]{64}$' || true
    done
    for r in a b; do
      code=$(timeout "$UP_TIMEOUT" podman wait "${PROJECT}-${r}_trainer_1") \
        || { log "run $r: trainer did not finish"; podman logs --tail 20 "${PROJECT}-${r}_trainer_1"; exit 1; }
      [[ $code == 0 ]] || { log "run $r: trainer exited $code"; podman logs --tail 20 "${PROJECT}-${r}_trainer_1"; exit 1; }
      VOL=$(podman volume inspect "${PROJECT}-${r}_episodes" --format '{{.Mountpoint}}')
      ROWS=$(python3 -c 'import csv,sys; r=list(csv.reader(open(sys.argv[1]))); print(len([x for x in r[1:] if x]))' \
        "$VOL/$FK_RUN-$r/episodes.csv")
      log "run $FK_RUN-$r: trainer exit 0, $ROWS episode rows"
      [[ $ROWS == "$SHARED_EPISODES" ]] || { log "run $r: expected $SHARED_EPISODES rows"; exit 1; }
    done
    end "two runs x $SHARED_EPISODES episodes at once on one router"
  fi
else
  begin compose
  SERVICES=(router)
  if [[ -f "$ROOT/sim_server/__main__.py" ]]; then SERVICES+=(server); fi
  log "smoke mode (no services/trainer/trainer.py yet): up -d ${SERVICES[*]}"
  timeout 300 "$PC" -p "$PROJECT" -f "$COMPOSE_FILE" up --no-build -d "${SERVICES[@]}" >/dev/null
  NET=$(podman network ls --format '{{.Name}}' | grep -x "${PROJECT}_default")
  # A probe container in the project network: the router by service name (with open_session's
  # bounded retry), and the sim server's status queryable when the server is part of the smoke.
  timeout 90 podman run --rm -i --network "$NET" -e FK_RUN="$FK_RUN" -e WANT_SERVER="${SERVICES[1]:-}" "$IMAGE" python - <<'EOF'
import os, sys, time
from common.bus import BusConfig, open_session
from common.keys import Keys
s = open_session(BusConfig(connect=["tcp/router:7447"]), wait_s=30)
print("probe: session open via tcp/router:7447", flush=True)
try:
    if os.environ.get("WANT_SERVER"):
        key = Keys(os.environ["FK_RUN"]).status
        deadline = time.monotonic() + 40
        while True:
            replies = [r for r in s.get(key, timeout=2.0) if r.ok is not None]
            if replies:
                print(f"probe: {key} answered ({len(replies[0].ok.payload.to_bytes())} bytes)", flush=True)
                break
            if time.monotonic() > deadline:
                print(f"probe: no answer on {key}", flush=True)
                sys.exit(1)
            time.sleep(0.5)
finally:
    s.close()
EOF
  running=$(podman ps --filter "label=io.podman.compose.project=$PROJECT" --format '{{.Names}}' | wc -l)
  [[ $running == "${#SERVICES[@]}" ]] || { log "only $running of ${#SERVICES[@]} containers still running"; compose logs; exit 1; }
  t0=$(date +%s.%N)
  timeout 60 "$PC" -p "$PROJECT" -f "$COMPOSE_FILE" stop -t 10 "${SERVICES[@]}" >/dev/null
  STOP_S=$(secs "$t0")
  podman ps -a --filter "label=io.podman.compose.project=$PROJECT" --format '  {{.Names}} exit={{.ExitCode}} {{.Status}}'
  killed=$(podman ps -a --filter "label=io.podman.compose.project=$PROJECT" --format '{{.Names}} {{.ExitCode}}' | awk '$2 != 0 { print $1 }')
  if [[ -n $killed ]]; then log "non-zero exit after SIGTERM: $killed"; exit 1; fi
  end "smoke: ${SERVICES[*]} up, reached by service name, stop took ${STOP_S} s"
fi
