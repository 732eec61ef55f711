"""Authentication and access control of the bus: per-run credentials, the router's user list, the ACL.

Every user of a run is named ``<run>.<role>``: ``role`` is ``server``, ``trainer``, a player id
(``l1`` ... ``r11``), ``uplink`` (a run's own router linked to a study router) or ``observer``
(read-only).  A *credential store* is a directory (mode 0700) of 0600 files:

* ``users.txt``: zenoh's usrpwd dictionary, one ``user:password`` a line.  A process that accepts
  connections (a router, the sim server hosting one, a listening peer) is given it with
  ``--auth-users``; it admits only these users and enforces the ACL that :func:`acl_for` derives
  from their names;
* ``<user>.json``: one process's identity ``{"user": ..., "password": ...}``, given with
  ``--auth-file``; it is what the process presents when it connects.

The ACL (default deny) lets each role send only what it owns (``docs/deployment.md`` has the table):
the server puts ``sense``, ``error``, ``look`` and ``monitor`` and replies to ``server/init`` and
``server/status``; the trainer puts ``trainer/cmd``; player X puts ``player/X/cmd`` and
``player/X/report``; each declares only its own liveliness token.  Every user may receive anything
under the ``fk/<run>/`` of the runs the users file names, subscribe and ask the server there (so may
the links a router opens itself, which carry no user name: a run's router linked up to a study
router), and may send nothing outside its own run.  An
``uplink`` user may send anything under its run's keys: it is a router that enforced the run's ACL
on its own clients already.

A peer that *connects* cannot name the peer it connected to (usrpwd authenticates the connecting side
only), so a listening peer that also connects out (the trainer of the peer topology) uses
:func:`peer_acl_for`: default allow, with the run's players denied everything the trainer reads
unless it is theirs.  Peers do not route for each other, so that covers what reaches it.  Mutual TLS
(:mod:`common.tls`) takes the same rules with the certificates' common names as subjects.
"""

from __future__ import annotations

import json
import os
import secrets
import tempfile
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

from common.keys import PLAYER_ID, RUN_ID, Keys

SERVER, TRAINER, UPLINK, OBSERVER = "server", "trainer", "uplink", "observer"
#: the roles of one training run (the server, the trainer and the four players)
RUN_ROLES = (SERVER, TRAINER, "l1", "l2", "r1", "r2")
USERS_FILE = "users.txt"
ALL_PLAYERS = tuple(f"{side}{n}" for side in "lr" for n in range(1, 12))
#: every zenoh message type the ACL knows (zenoh 1.x)
MESSAGES = ("put", "delete", "declare_subscriber", "query", "reply", "declare_queryable", "liveliness_token",
            "declare_liveliness_subscriber", "liveliness_query")
READ_MESSAGES = ["declare_subscriber", "declare_liveliness_subscriber", "liveliness_query"]


class AuthError(Exception):
    """A credential problem with a one-line message meant for the user."""


@dataclass(frozen=True, slots=True)
class Credential:
    """What one process presents when it connects (zenoh ``transport.auth.usrpwd``)."""

    user: str
    password: str

    def __repr__(self) -> str:  # never print the password
        return f"Credential(user={self.user!r})"


def check_role(role: str) -> str:
    if role in (SERVER, TRAINER, UPLINK, OBSERVER) or PLAYER_ID.match(role or ""):
        return role
    raise AuthError(f"unknown role {role!r}: use server, trainer, uplink, observer or a player id such as l1")


def username(run: str, role: str) -> str:
    """``("e1t0s0", "l1") -> "e1t0s0.l1"``."""
    if not RUN_ID.match(run or ""):
        raise AuthError(f"bad run id {run!r}: use 1-64 characters of [A-Za-z0-9_-]")
    return f"{run}.{check_role(role)}"


def parse_username(user: str) -> tuple[str, str]:
    """``"e1t0s0.l1" -> ("e1t0s0", "l1")``; AuthError for a name that is not ``<run>.<role>``."""
    run, dot, role = str(user).rpartition(".")
    if not dot or not RUN_ID.match(run):
        raise AuthError(f"user name {user!r} is not <run>.<role>")
    return run, check_role(role)


def _is_username(text: str) -> bool:
    try:
        parse_username(text)
        return True
    except AuthError:
        return False


def new_password() -> str:
    return secrets.token_urlsafe(24)


def _write_private(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` with mode 0600 from the first byte on (temporary file, then rename)."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    try:
        os.fchmod(fd, 0o600)
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _read(path: Path, what: str) -> str:
    try:
        return Path(path).read_text()
    except OSError as exc:
        raise AuthError(f"cannot read the {what} {path}: {exc.strerror or exc}") from None


def load_credential(path: str | os.PathLike) -> Credential:
    """Read an ``--auth-file``: JSON ``{"user": ..., "password": ...}``."""
    text = _read(Path(path), "auth file")
    try:
        data = json.loads(text)
        user, password = data["user"], data["password"]
    except (ValueError, KeyError, TypeError):
        raise AuthError(f"auth file {path}: expected JSON {{\"user\": ..., \"password\": ...}}") from None
    if not isinstance(user, str) or not isinstance(password, str) or not user or not password or ":" in user:
        raise AuthError(f"auth file {path}: user and password must be non-empty strings (no ':' in the user)")
    return Credential(user, password)


def read_users(path: str | os.PathLike) -> dict[str, str]:
    """Read a usrpwd dictionary (``user:password`` lines); AuthError naming the first bad line."""
    users: dict[str, str] = {}
    for n, line in enumerate(_read(Path(path), "users file").splitlines(), 1):
        if not line.strip():
            continue
        user, colon, password = line.partition(":")
        if not colon or not user or not password:
            raise AuthError(f"users file {path} line {n}: expected user:password")
        parse_username(user)
        users[user] = password
    if not users:
        raise AuthError(f"users file {path} lists no user")
    return users


def _rule(rid: str, messages: Iterable[str], flows: Iterable[str], keys: Iterable[str],
          permission: str = "allow") -> dict:
    return {"id": rid, "messages": list(messages), "flows": list(flows), "permission": permission,
            "key_exprs": list(keys)}


def _sends(keys: Keys, role: str) -> dict[str, list[str]]:
    """What ``role`` may send, message type -> key expressions (ingress at the node that enforces)."""
    if role == SERVER:
        return {"put": [keys.sense("*"), keys.error("*"), keys.look, keys.monitor,
                        keys.batch_sense("*"), keys.batch_error("*"), keys.batch_look],
                "declare_queryable": [keys.init, keys.status, keys.recent],
                "reply": [keys.init, keys.status, keys.recent]}
    if role == TRAINER:
        return {"put": [keys.trainer_cmd, keys.batch_trainer_cmd], "liveliness_token": [keys.alive_trainer]}
    if role == UPLINK:
        return {m: [f"{keys.root}/**"] for m in MESSAGES}
    if role == OBSERVER:
        return {}
    return {"put": [keys.cmd(role), keys.report(role), keys.batch_cmd(role), keys.batch_report(role)],
            "liveliness_token": [keys.alive(role)]}


def _sends_cmds(role: str) -> bool:
    """Whether ``role`` puts cmds (the trainer, a player, a linked router), so must know the server's
    cmd subscriber."""
    return role in (TRAINER, UPLINK) or bool(PLAYER_ID.match(role))


def acl_for(users: Iterable[str], subject: str = "usernames") -> dict:
    """The ``access_control`` section (default deny) for the ``<run>.<role>`` users of ``users``.

    ``subject``: how zenoh names a user in the ACL's subjects: ``usernames`` (usrpwd) or
    ``cert_common_names`` (mutual TLS, :mod:`common.tls`: the client certificate's CN is the user name).
    """
    rules: list[dict] = []
    subjects: list[dict] = []
    policies: list[dict] = []
    by_run: dict[str, list[tuple[str, str]]] = {}
    for user in sorted(set(users)):
        run, role = parse_username(user)
        by_run.setdefault(run, []).append((user, role))
    for run, members in sorted(by_run.items()):
        keys = Keys(run)
        rules.append(_rule(f"{run}:receive", MESSAGES, ["egress"], [f"{keys.root}/**"]))
        rules.append(_rule(f"{run}:read", READ_MESSAGES, ["ingress"], [f"{keys.root}/**"]))
        rules.append(_rule(f"{run}:ask", ["query"], ["ingress"], [keys.init, keys.status, keys.recent]))
        # the server's cmd subscriber is made known only to those who send cmds: a zenoh publisher that
        # knows no subscriber drops its puts in its own process, so a flood by any other user of the run
        # (the observer) never leaves the flooder (a deny wins within a policy; any allow wins across a
        # link's subjects, so the senders' own allow below lifts "everyone"'s deny)
        rules.append(_rule(f"{run}:no-cmd-subscriber", ["declare_subscriber"], ["egress"], [keys.cmd_every], "deny"))
        rules.append(_rule(f"{run}:cmd-subscriber", ["declare_subscriber"], ["egress"], [keys.cmd_every]))
        for user, role in members:
            sends = _sends(keys, role)
            if not sends:
                continue
            ids = [f"{run}:cmd-subscriber"] if _sends_cmds(role) else []
            for message, exprs in sorted(sends.items()):
                ids.append(f"{user}:{message}")
                rules.append(_rule(ids[-1], [message], ["ingress"], exprs))
            subjects.append({"id": user, subject: [user]})
            policies.append({"id": user, "rules": ids, "subjects": [user]})
    # everyone may look in (receive, subscribe, ask the server), on every run of this users file: an empty
    # subject matches every link, also those this node opened itself, which carry no user name (a run's
    # router linked up to a study router); every incoming link has passed usrpwd
    # ... and may find the runs whose trainer is there (how a viewer follows a study's trials): the
    # trainers' tokens of any run, read-only (the tokens themselves pass by the runs' receive rules)
    rules.append(_rule("discover:trainers", ["declare_liveliness_subscriber", "liveliness_query"], ["ingress"],
                       ["fk/*/alive/trainer"]))
    subjects.append({"id": "everyone"})
    policies.append({"id": "everyone", "subjects": ["everyone"],
                     "rules": ["discover:trainers",
                               *(f"{run}:{what}" for run in sorted(by_run)
                                 for what in ("receive", "read", "ask", "no-cmd-subscriber"))]})
    return {"enabled": True, "default_permission": "deny", "rules": rules, "subjects": subjects,
            "policies": policies}


def peer_acl_for(users: Iterable[str], subject: str = "usernames") -> dict:
    """The ACL of a listening peer that also connects out (default allow, see the module docstring).

    The run's players may not put on the trainer's keys or on another player's, nor declare another
    participant's liveliness token; the peer it connected to is not restricted.  ``subject``: as
    :func:`acl_for`.
    """
    rules: list[dict] = []
    subjects: list[dict] = []
    policies: list[dict] = []
    for user in sorted(set(users)):
        run, role = parse_username(user)
        if not PLAYER_ID.match(role):
            continue
        keys = Keys(run)
        others = [p for p in ALL_PLAYERS if p != role]
        foreign = [keys.look, keys.trainer_cmd, keys.monitor, keys.sense("*"), keys.error("*"),
                   keys.batch_look, keys.batch_trainer_cmd, keys.batch_sense("*"), keys.batch_error("*"),
                   *(keys.cmd(p) for p in others), *(keys.report(p) for p in others),
                   *(keys.batch_cmd(p) for p in others), *(keys.batch_report(p) for p in others)]
        tokens = [keys.alive_trainer, keys.alive(SERVER), *(keys.alive(p) for p in others)]
        rules.append(_rule(f"{user}:no-put", ["put", "delete"], ["ingress"], foreign, "deny"))
        rules.append(_rule(f"{user}:no-token", ["liveliness_token"], ["ingress"], tokens, "deny"))
        rules.append(_rule(f"{user}:no-serve", ["declare_queryable", "reply"], ["ingress"], [f"{keys.root}/**"], "deny"))
        subjects.append({"id": user, subject: [user]})
        policies.append({"id": user, "rules": [f"{user}:no-put", f"{user}:no-token", f"{user}:no-serve"],
                         "subjects": [user]})
    return {"enabled": True, "default_permission": "allow", "rules": rules, "subjects": subjects,
            "policies": policies}


@dataclass(frozen=True, slots=True)
class BusAuth:
    """A process's auth settings: who it is (``credential``), whom it admits (``users_file``).

    ``peer_acl``: the process connects out as a peer as well as listening (see :func:`peer_acl_for`).
    """

    credential: Credential | None = None
    users_file: Path | None = None
    peer_acl: bool = False

    def zenoh_settings(self) -> dict[str, object]:
        """Config key -> value (``transport/auth/usrpwd``, ``access_control``) for zenoh."""
        usrpwd: dict[str, str] = {}
        out: dict[str, object] = {}
        if self.credential is not None:
            usrpwd.update(user=self.credential.user, password=self.credential.password)
        if self.users_file is not None:
            users = read_users(self.users_file)
            usrpwd["dictionary_file"] = str(Path(self.users_file).resolve())
            out["access_control"] = peer_acl_for(users) if self.peer_acl else acl_for(users)
        if usrpwd:
            out["transport/auth/usrpwd"] = usrpwd
        return out


def load_bus_auth(auth_file: str | None, users_file: str | None, peer_acl: bool = False) -> BusAuth | None:
    """The :class:`BusAuth` of ``--auth-file``/``--auth-users`` (None when neither is given)."""
    if not auth_file and not users_file:
        return None
    cred = load_credential(auth_file) if auth_file else None
    users = Path(users_file) if users_file else None
    if users is not None:
        read_users(users)   # fail now, with the file's name, not inside zenoh
    return BusAuth(cred, users, peer_acl)


class CredentialStore:
    """A directory of per-user credentials (see the module docstring); create with :meth:`create`."""

    def __init__(self, root: str | os.PathLike) -> None:
        self.root = Path(root)

    @property
    def users_file(self) -> Path:
        return self.root / USERS_FILE

    @classmethod
    def create(cls, root: str | os.PathLike, runs: Mapping[str, Iterable[str]], keep: bool = False) -> CredentialStore:
        """Passwords for every ``run -> roles`` user: users.txt and one <user>.json each.

        Fresh ones replace the store's old users; with ``keep`` the users already there keep their
        passwords (a restarted router keeps its clients' credentials) and only missing ones are added.
        """
        store = cls(root)
        try:
            store.root.mkdir(parents=True, exist_ok=True)
            os.chmod(store.root, 0o700)
            old = store.users() if keep and store.users_file.is_file() else {}
            users = dict(old)
            for run, roles in runs.items():
                for role in roles:
                    users.setdefault(username(run, role), new_password())
            if not keep:   # the old users' files go (only those: the directory may hold others)
                for path in store.root.glob("*.json"):
                    if _is_username(path.stem):
                        path.unlink()
            for user, password in users.items():
                path = store.root / f"{user}.json"
                if user not in old or not path.is_file():
                    _write_private(path, json.dumps({"user": user, "password": password}) + "\n")
            _write_private(store.users_file, "".join(f"{u}:{p}\n" for u, p in users.items()))
        except OSError as exc:
            raise AuthError(f"cannot write credentials to {store.root}: {exc.strerror or exc}") from None
        return store

    def auth_file(self, run: str, role: str) -> Path:
        """The ``--auth-file`` of ``run``'s ``role``; AuthError when the store has none."""
        path = self.root / f"{username(run, role)}.json"
        if not path.is_file():
            raise AuthError(f"the credential store {self.root} has no user {username(run, role)}")
        return path

    def users(self) -> dict[str, str]:
        return read_users(self.users_file)

    def has(self, run: str, role: str) -> bool:
        return (self.root / f"{username(run, role)}.json").is_file()

    def flags(self, run: str, role: str | None, serve: bool = False) -> list[str]:
        """The bus flags of one process: ``--auth-file`` of ``role`` (None: present nothing) and, for a
        process that accepts connections (``serve``), ``--auth-users``.  Paths only: no secret on a
        command line."""
        out = ["--auth-file", str(self.auth_file(run, role))] if role is not None else []
        return out + (["--auth-users", str(self.users_file)] if serve else [])


def zenohd_config(users_file: str | os.PathLike, listen: list[str]) -> dict:
    """A zenohd configuration for the official router (eclipse/zenoh): the users and the ACL of
    ``users_file``, listening on ``listen``, multicast scouting off."""
    users = read_users(users_file)
    return {"mode": "router", "listen": {"endpoints": list(listen)}, "scouting": {"multicast": {"enabled": False}},
            "transport": {"auth": {"usrpwd": {"dictionary_file": str(users_file)}}},
            "access_control": acl_for(users)}


def store_cli(prog: str, description: str, create_help: str) -> tuple:
    """The parser of a store's ``create`` command (common.auth's and common.tls's): ``--dir``, ``--run``
    and ``--roles``; returns the parser and the ``create`` subparser (for the store's own flags)."""
    from common.runtime import ArgumentParser

    ap = ArgumentParser(prog=prog, description=description)
    sub = ap.add_subparsers(dest="command", required=True)
    c = sub.add_parser("create", help=create_help)
    c.add_argument("--dir", required=True, help="the store's directory (created mode 0700)")
    c.add_argument("--run", action="append", required=True, help="run id (repeatable, or comma-separated)")
    c.add_argument("--roles", default=",".join(RUN_ROLES),
                   help=f"roles of every run (default {','.join(RUN_ROLES)}; also uplink, observer, l3..r11)")
    return ap, c


def main(argv: list[str] | None = None) -> int:
    """``python -m common.auth create --dir D --run R [--run R2 ...]``: write a credential store."""
    from common.runtime import UsageError, run_cli

    ap, c = store_cli("python -m common.auth", "Write per-run bus credentials (common.auth).",
                      "a credential store for the given runs")
    c.add_argument("--keep", action="store_true", help="users already in the store keep their passwords")
    c.add_argument("--zenohd-config", default=None, metavar="FILE",
                   help="also write a zenohd config (JSON5) admitting these users with the ACL")
    c.add_argument("--users-path", default=None, metavar="PATH",
                   help="the users file's path as zenohd will see it (default: its path here)")
    c.add_argument("--listen", action="append", default=None, help="zenohd listen endpoint (default tcp/[::]:7447)")
    def run() -> int:
        ns = ap.parse_args(argv)
        runs = [r.strip() for v in ns.run for r in v.split(",") if r.strip()]
        roles = [r.strip() for r in ns.roles.split(",") if r.strip()]
        try:
            store = CredentialStore.create(ns.dir, {r: roles for r in runs}, keep=ns.keep)
            if ns.zenohd_config:
                cfg = zenohd_config(store.users_file, ns.listen or ["tcp/[::]:7447"])
                cfg["transport"]["auth"]["usrpwd"]["dictionary_file"] = ns.users_path or str(store.users_file)
                _write_private(Path(ns.zenohd_config), json.dumps(cfg, indent=1) + "\n")
        except AuthError as exc:
            raise UsageError(str(exc)) from None
        except OSError as exc:
            raise UsageError(f"cannot write {ns.zenohd_config}: {exc.strerror or exc}") from None
        print(f"credentials for {len(store.users())} users in {store.root}")
        return 0

    return run_cli("python -m common.auth", run)


if __name__ == "__main__":
    raise SystemExit(main())
