"""Mutual TLS on the bus: a per-run CA, a router certificate and one certificate per role.

The multi-machine alternative to usrpwd (:mod:`common.auth`): every process proves who it is with a
certificate whose common name (CN) is its user name ``<run>.<role>`` (:func:`common.auth.username`),
and the router admits only certificates signed by the deployment's CA (``enable_mtls``) and enforces
the same ACL as usrpwd, with ``cert_common_names`` as subjects (:func:`common.auth.acl_for`).

A *TLS store* (:class:`TlsStore`, mode 0700, keys 0600) holds::

    ca.pem  ca.key                       the CA (keep ca.key where certificates are made, not on a router)
    router/ ca.pem cert.pem key.pem clients.txt          the router's bundle
    <run>.<role>/ ca.pem cert.pem key.pem clients.txt    one bundle per process

``clients.txt``: the CNs a listener of that bundle admits.  Every certificate is good for both ends
of a link (EKU server and client, SAN 127.0.0.1 plus the store's hosts): a role's own certificate
also serves a peer that listens (the sim server and the trainer of the peer topology).

A bundle is what one machine needs: a process is given its own with ``--tls-dir DIR``
(:class:`BusTls`).  It presents ``cert.pem`` when it connects; a process that *listens* (every listen
endpoint must be ``tls/``) presents it to the peers or clients that connect, requires theirs, and
enforces the ACL of ``clients.txt`` on them: :func:`common.auth.acl_for`, or for a peer that also
connects out :func:`common.auth.peer_acl_for` (as usrpwd does).
"""

from __future__ import annotations

import datetime
import ipaddress
import os
import re
import secrets
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from common.auth import AuthError, _write_private, acl_for, parse_username, peer_acl_for, store_cli, username

CA_CERT, CA_KEY, CERT, KEY, CLIENTS = "ca.pem", "ca.key", "cert.pem", "key.pem", "clients.txt"
ROUTER = "router"

if TYPE_CHECKING:   # cryptography is imported where certificates are made, not by every process on the bus
    from cryptography import x509
#: the certificates' names (SAN) when none are given: the project's processes share a machine
DEFAULT_HOSTS = ("127.0.0.1",)
VALID_DAYS = 365
#: X.509's upper bound on a common name (RFC 5280 ub-common-name)
MAX_CN = 64
_DNS_NAME = re.compile(r"^(?=.{1,253}$)[A-Za-z0-9]([A-Za-z0-9-]{0,61}[A-Za-z0-9])?(\.[A-Za-z0-9]([A-Za-z0-9-]{0,61}[A-Za-z0-9])?)*$")


def _new_key():
    from cryptography.hazmat.primitives.asymmetric import ec

    return ec.generate_private_key(ec.SECP256R1())


def _key_pem(key) -> str:
    from cryptography.hazmat.primitives import serialization

    return key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                             serialization.NoEncryption()).decode()


def _cert_pem(cert: x509.Certificate) -> str:
    from cryptography.hazmat.primitives import serialization

    return cert.public_bytes(serialization.Encoding.PEM).decode()


def _name(cn: str) -> x509.Name:
    from cryptography import x509
    from cryptography.x509.oid import NameOID

    return x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, cn)])


def _san(host: str) -> x509.GeneralName:
    from cryptography import x509

    try:
        return x509.IPAddress(ipaddress.ip_address(host.strip("[]")))
    except ValueError:
        return x509.DNSName(host)


def _issue(subject_cn: str, key, issuer: x509.Name, issuer_key, *, ca: bool = False,
           usage: Iterable[str] = (), hosts: Iterable[str] = ()) -> x509.Certificate:
    """A certificate for ``subject_cn`` signed by ``issuer_key``; ``usage``: ``server``/``client`` (EKU)."""
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes
    from cryptography.x509.oid import ExtendedKeyUsageOID

    eku = {"server": ExtendedKeyUsageOID.SERVER_AUTH, "client": ExtendedKeyUsageOID.CLIENT_AUTH}
    now = datetime.datetime.now(datetime.UTC)
    builder = (x509.CertificateBuilder()
               .subject_name(_name(subject_cn))
               .issuer_name(issuer).public_key(key.public_key()).serial_number(x509.random_serial_number())
               .not_valid_before(now - datetime.timedelta(minutes=5))
               .not_valid_after(now + datetime.timedelta(days=VALID_DAYS))
               .add_extension(x509.BasicConstraints(ca=ca, path_length=0 if ca else None), critical=True)
               .add_extension(x509.KeyUsage(digital_signature=True, key_cert_sign=ca, crl_sign=ca,
                                            content_commitment=False, key_encipherment=False,
                                            data_encipherment=False, key_agreement=False, encipher_only=False,
                                            decipher_only=False), critical=True))
    if usage:
        builder = builder.add_extension(x509.ExtendedKeyUsage([eku[u] for u in usage]), critical=False)
    names = [_san(h) for h in hosts]
    if names:
        builder = builder.add_extension(x509.SubjectAlternativeName(names), critical=False)
    return builder.sign(issuer_key, hashes.SHA256())


def _check_host(host: str) -> str:
    host = host.strip()
    if not _DNS_NAME.match(host):
        try:
            ipaddress.ip_address(host.strip("[]"))
        except ValueError:
            raise AuthError(f"bad host {host!r} for the router certificate: use a DNS name or an IP address") from None
    return host


class TlsStore:
    """A directory of per-run certificates (see the module docstring); create with :meth:`create`."""

    def __init__(self, root: str | os.PathLike) -> None:
        self.root = Path(root)

    @classmethod
    def create(cls, root: str | os.PathLike, runs: Mapping[str, Iterable[str]],
               hosts: Iterable[str] = ()) -> TlsStore:
        """A fresh CA, the router's bundle and one bundle per ``run -> roles`` (SAN 127.0.0.1 plus ``hosts``).

        Replaces whatever certificates the store held: a new CA invalidates every old bundle.
        """
        store = cls(root)
        users = sorted({username(run, role) for run, roles in runs.items() for role in roles})
        if not users:
            raise AuthError("no run or role to make certificates for")
        too_long = [u for u in users if len(u) > MAX_CN]
        if too_long:
            raise AuthError(f"user name {too_long[0]!r} is longer than the {MAX_CN} characters of a certificate's "
                            "common name: use a shorter run id")
        names = list(dict.fromkeys([*DEFAULT_HOSTS, *(_check_host(h) for h in hosts)]))
        try:
            store._mkdir(store.root)
            ca_key = _new_key()
            ca_cn = f"freekick CA {secrets.token_hex(8)}"   # one CA per store, told apart by its name
            ca_name = _name(ca_cn)
            ca = _issue(ca_cn, ca_key, ca_name, ca_key, ca=True)
            _write_private(store.root / CA_KEY, _key_pem(ca_key))
            _write_private(store.root / CA_CERT, _cert_pem(ca))
            # every certificate serves both ends: the router links to another router as its client, a
            # role's process may listen as a peer (the peer topology's server and trainer)
            for cn, name in (("freekick-router", ROUTER), *((u, u) for u in users)):
                key = _new_key()
                cert = _issue(cn, key, ca_name, ca_key, usage=("server", "client"), hosts=names)
                store._bundle(name, ca, cert, key, clients=users)
        except OSError as exc:
            raise AuthError(f"cannot write certificates to {store.root}: {exc.strerror or exc}") from None
        return store

    @staticmethod
    def _mkdir(path: Path) -> None:
        path.mkdir(parents=True, exist_ok=True)
        os.chmod(path, 0o700)

    def _bundle(self, name: str, ca: x509.Certificate, cert: x509.Certificate, key, clients: list[str]) -> None:
        d = self.root / name
        self._mkdir(d)
        _write_private(d / CA_CERT, _cert_pem(ca))
        _write_private(d / CERT, _cert_pem(cert))
        _write_private(d / KEY, _key_pem(key))
        _write_private(d / CLIENTS, "".join(f"{c}\n" for c in clients))

    @property
    def router_dir(self) -> Path:
        return self.root / ROUTER

    def tls_dir(self, run: str, role: str) -> Path:
        """The ``--tls-dir`` of ``run``'s ``role``; AuthError when the store has none."""
        path = self.root / username(run, role)
        if not (path / CERT).is_file():
            raise AuthError(f"the TLS store {self.root} has no certificate for {username(run, role)}")
        return path


def _need(path: Path, what: str) -> Path:
    if not path.is_file():
        raise AuthError(f"--tls-dir {path.parent}: no {what} ({path.name})")
    return path.resolve()


def read_clients(path: str | os.PathLike) -> list[str]:
    """The common names of a ``clients.txt`` (one ``<run>.<role>`` a line)."""
    try:
        lines = Path(path).read_text().splitlines()
    except OSError as exc:
        raise AuthError(f"cannot read the clients file {path}: {exc.strerror or exc}") from None
    names = [line.strip() for line in lines if line.strip()]
    for name in names:
        parse_username(name)
    if not names:
        raise AuthError(f"clients file {path} lists no common name")
    return names


@dataclass(frozen=True, slots=True)
class BusTls:
    """One process's TLS bundle (``--tls-dir``): the CA, its certificate and key, and the common names a
    listener of it admits (``clients``; empty: the bundle cannot listen).

    ``peer_acl``: the process connects out as a peer as well as listening (:func:`common.auth.peer_acl_for`).
    """

    ca: Path
    cert: Path
    key: Path
    clients: tuple[str, ...] = ()
    peer_acl: bool = False

    def zenoh_settings(self, listens: bool = False) -> dict[str, object]:
        """Config key -> value (``transport/link/tls``, and when the process ``listens`` its
        ``access_control``) for zenoh; AuthError for a listener with no ``clients``."""
        # enable_mtls on a client too: without it zenoh does not send the client certificate
        tls: dict[str, object] = {"root_ca_certificate": str(self.ca), "connect_certificate": str(self.cert),
                                  "connect_private_key": str(self.key), "enable_mtls": True}
        out: dict[str, object] = {}
        if listens:
            if not self.clients:
                raise AuthError(f"--tls-dir {self.cert.parent}: no {CLIENTS}, the common names a TLS listener "
                                "admits")
            # the same key pair at both ends of a link: zenoh reads listen_* for the links it accepts
            tls.update(listen_certificate=str(self.cert), listen_private_key=str(self.key))
            acl = peer_acl_for if self.peer_acl else acl_for
            out["access_control"] = acl(self.clients, subject="cert_common_names")
        out["transport/link/tls"] = tls
        return out


def load_bus_tls(tls_dir: str | os.PathLike | None, peer_acl: bool = False) -> BusTls | None:
    """The :class:`BusTls` of a ``--tls-dir`` bundle (None when not given); AuthError naming what is missing.

    ``peer_acl``: as :class:`BusTls`."""
    if not tls_dir:
        return None
    d = Path(tls_dir)
    if not d.is_dir():
        raise AuthError(f"--tls-dir {d}: no such directory")
    clients = tuple(read_clients(d / CLIENTS)) if (d / CLIENTS).exists() else ()
    return BusTls(_need(d / CA_CERT, "CA certificate"), _need(d / CERT, "certificate"), _need(d / KEY, "private key"),
                  clients, peer_acl)


def main(argv: list[str] | None = None) -> int:
    """``python -m common.tls create --dir D --run R [--host H ...]``: write a TLS store."""
    from common.runtime import UsageError, run_cli

    ap, c = store_cli("python -m common.tls", "Write per-run bus certificates (common.tls).",
                      "a CA, a router certificate and one certificate per role")
    c.add_argument("--host", action="append", default=[], metavar="NAME",
                   help="a DNS name or IP address others reach a listener by, the router or a listening peer "
                        "(repeatable; 127.0.0.1 always)")

    def run() -> int:
        ns = ap.parse_args(argv)
        runs = [r.strip() for v in ns.run for r in v.split(",") if r.strip()]
        roles = [r.strip() for r in ns.roles.split(",") if r.strip()]
        hosts = [h.strip() for v in ns.host for h in v.split(",") if h.strip()]
        try:
            store = TlsStore.create(ns.dir, {r: roles for r in runs}, hosts)
        except AuthError as exc:
            raise UsageError(str(exc)) from None
        users = read_clients(store.router_dir / CLIENTS)
        print(f"certificates for {len(users)} users and the router in {store.root}")
        return 0

    return run_cli("python -m common.tls", run)


if __name__ == "__main__":
    raise SystemExit(main())
