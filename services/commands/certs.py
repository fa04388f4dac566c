"""``comanip certs DIR``: the lab CA, one TLS key + certificate per identity, their Zenoh configs.

Writes into ``DIR`` (docs/security.md)::

    ca.crt ca.key                    the lab CA (keep ca.key offline once issued)
    router.crt router.key            the router's certificate (names: localhost, 127.0.0.1,
                                     zenohd and every --router-host)
    <identity>.crt <identity>.key    CN = identity: sim, ur_bridge, sensor_io, safety,
                                     controller, operator
    zenoh/router.json5               the router's config: TLS listen, mutual auth, the ACL
    zenoh/<identity>.json5           each client's config (ZenohSettings.config_file)

Keys are EC P-256 (PKCS #8 PEM), mode 0600, made in process with the ``cryptography`` package;
certificates are signed with ECDSA-SHA256. Nothing is replaced unless ``--force`` is given;
``--reuse-ca`` issues new certificates from the CA already in ``DIR`` (rotation without handing
out a new ``ca.crt``).
"""

from __future__ import annotations

import argparse
import os
import secrets
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Final

if TYPE_CHECKING:
    from cryptography import x509
    from cryptography.hazmat.primitives.asymmetric import ec, rsa

    SigningKey = ec.EllipticCurvePrivateKey | rsa.RSAPrivateKey

HELP: Final = "make the lab CA, a TLS key + certificate per service and their Zenoh configs"

EXIT_USAGE: Final = 2
"""Exit code for bad options, existing files without --force, or files that cannot be made."""

DEFAULT_DAYS: Final = 365
"""Lifetime of the router's and the identities' certificates, [days]."""

DEFAULT_CA_DAYS: Final = 3650
"""Lifetime of the lab CA's certificate, [days]."""

ROUTER_NAMES: Final = ("localhost", "127.0.0.1", "zenohd")
"""Names always in the router's certificate: this machine, and its compose service name."""

ORGANIZATION: Final = "comanip lab"
"""O of every subject; the CA's CN is :data:`CA_NAME`, each other certificate's its identity."""

CA_NAME: Final = "comanip lab CA"


class CertError(Exception):
    """The CA to issue from is missing or unreadable, or the files cannot be written."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Declare the options of ``comanip certs``."""
    parser.add_argument(
        "dir", type=Path, nargs="?", default=None, metavar="DIR", help="folder to write to"
    )
    parser.add_argument("--force", action="store_true", help="replace existing files in DIR")
    parser.add_argument(
        "--reuse-ca",
        action="store_true",
        help="issue from DIR/ca.key + ca.crt instead of making a new CA (rotation)",
    )
    parser.add_argument(
        "--days", type=int, default=DEFAULT_DAYS, help="certificate lifetime [days]"
    )
    parser.add_argument(
        "--ca-days", type=int, default=DEFAULT_CA_DAYS, help="CA certificate lifetime [days]"
    )
    parser.add_argument(
        "--router-host",
        action="append",
        default=[],
        metavar="NAME_OR_IP",
        help="another name the clients reach the router by (repeatable)",
    )
    parser.add_argument(
        "--listen", default=None, metavar="ENDPOINT", help="router endpoint in its config"
    )
    parser.add_argument(
        "--connect", default=None, metavar="ENDPOINT", help="router endpoint in client configs"
    )
    parser.add_argument(
        "--print-router-config",
        action="store_true",
        help="print config/secure/router.json5 (the containers' router config) and exit",
    )
    parser.add_argument(
        "--print-client-config",
        action="store_true",
        help="print config/secure/client.json5 (the containers' service config) and exit",
    )


def _write(path: Path, data: bytes, mode: int) -> None:
    """Write ``data`` to a new file created with ``mode`` (not widened by the umask later)."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, mode)
    with os.fdopen(fd, "wb") as out:
        out.write(data)
    os.chmod(path, mode)


def _new_key(path: Path) -> ec.EllipticCurvePrivateKey:
    """A new EC P-256 key, written to ``path`` (PKCS #8 PEM, unencrypted, mode 0600)."""
    from cryptography.hazmat.primitives import serialization
    from cryptography.hazmat.primitives.asymmetric import ec

    key = ec.generate_private_key(ec.SECP256R1())
    pem = key.private_bytes(
        serialization.Encoding.PEM,
        serialization.PrivateFormat.PKCS8,
        serialization.NoEncryption(),
    )
    _write(path, pem, 0o600)
    return key


def _serial() -> int:
    return secrets.randbits(127) | 1  # positive, at most 16 bytes (RFC 5280)


def _name(common_name: str) -> x509.Name:
    from cryptography import x509
    from cryptography.x509.oid import NameOID

    return x509.Name(
        [
            x509.NameAttribute(NameOID.ORGANIZATION_NAME, ORGANIZATION),
            x509.NameAttribute(NameOID.COMMON_NAME, common_name),
        ]
    )


def _sign(builder: x509.CertificateBuilder, key: SigningKey, days: int, out: Path) -> None:
    """Give ``builder`` its serial and validity (now to now + ``days``), sign it with ``key``
    (ECDSA-SHA256) and write the certificate to ``out`` (PEM)."""
    import datetime

    from cryptography.hazmat.primitives import hashes, serialization

    now = datetime.datetime.now(datetime.UTC).replace(microsecond=0)
    certificate = (
        builder.serial_number(_serial())
        .not_valid_before(now)
        .not_valid_after(now + datetime.timedelta(days=days))
        .sign(key, hashes.SHA256())
    )
    out.write_bytes(certificate.public_bytes(serialization.Encoding.PEM))


def _key_usage(*, ca: bool) -> x509.KeyUsage:
    """What a key may do: a CA's signs certificates and CRLs only, any other's signs only
    (the TLS handshake)."""
    from cryptography import x509

    return x509.KeyUsage(
        digital_signature=not ca,
        content_commitment=False,
        key_encipherment=False,
        data_encipherment=False,
        key_agreement=False,
        key_cert_sign=ca,
        crl_sign=ca,
        encipher_only=False,
        decipher_only=False,
    )


def make_ca(work: Path, days: int) -> None:
    """Write ``work/ca.key`` and the self-signed ``work/ca.crt``."""
    from cryptography import x509

    key = _new_key(work / "ca.key")
    subject = _name(CA_NAME)
    builder = (
        x509.CertificateBuilder()
        .subject_name(subject)
        .issuer_name(subject)
        .public_key(key.public_key())
        .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
        .add_extension(_key_usage(ca=True), critical=True)
        .add_extension(x509.SubjectKeyIdentifier.from_public_key(key.public_key()), critical=False)
    )
    _sign(builder, key, days, work / "ca.crt")


def _load_ca(ca_dir: Path) -> tuple[x509.Certificate, SigningKey]:
    from cryptography import x509
    from cryptography.hazmat.primitives import serialization
    from cryptography.hazmat.primitives.asymmetric import ec, rsa

    try:
        certificate = x509.load_pem_x509_certificate((ca_dir / "ca.crt").read_bytes())
        key = serialization.load_pem_private_key((ca_dir / "ca.key").read_bytes(), None)
    except ValueError as exc:
        raise CertError(f"cannot read the CA in {ca_dir}: {exc}") from None
    if not isinstance(key, ec.EllipticCurvePrivateKey | rsa.RSAPrivateKey):
        raise CertError(f"{ca_dir / 'ca.key'}: an EC or RSA key is needed to sign with SHA-256")
    return certificate, key


def issue(work: Path, ca_dir: Path, name: str, days: int, hosts: Sequence[str] = ()) -> None:
    """Write ``work/<name>.key`` and ``work/<name>.crt`` (CN = ``name``) signed by the CA.

    Args:
        hosts: DNS names and IP addresses of a server certificate; empty: a client's.
    """
    import ipaddress

    from cryptography import x509
    from cryptography.x509.oid import ExtendedKeyUsageOID

    ca_certificate, ca_key = _load_ca(ca_dir)
    key = _new_key(work / f"{name}.key")
    usages = [ExtendedKeyUsageOID.CLIENT_AUTH]
    if hosts:
        usages.insert(0, ExtendedKeyUsageOID.SERVER_AUTH)
    try:
        ca_key_id = x509.AuthorityKeyIdentifier.from_issuer_subject_key_identifier(
            ca_certificate.extensions.get_extension_for_class(x509.SubjectKeyIdentifier).value
        )
    except x509.ExtensionNotFound:  # a CA made elsewhere: its key's hash, as openssl does
        ca_key_id = x509.AuthorityKeyIdentifier.from_issuer_public_key(ca_key.public_key())
    builder = (
        x509.CertificateBuilder()
        .subject_name(_name(name))
        .issuer_name(ca_certificate.subject)
        .public_key(key.public_key())
        .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
        .add_extension(_key_usage(ca=False), critical=True)
        .add_extension(x509.ExtendedKeyUsage(usages), critical=False)
        .add_extension(x509.SubjectKeyIdentifier.from_public_key(key.public_key()), critical=False)
        .add_extension(ca_key_id, critical=False)
    )
    if hosts:
        alt: list[x509.GeneralName] = []
        for host in hosts:
            try:
                alt.append(x509.IPAddress(ipaddress.ip_address(host)))
            except ValueError:
                alt.append(x509.DNSName(host))
        builder = builder.add_extension(x509.SubjectAlternativeName(alt), critical=False)
    _sign(builder, ca_key, days, work / f"{name}.crt")


def planned_files(identities: Sequence[str]) -> list[str]:
    """The file names ``comanip certs`` writes, relative to DIR (CA files first)."""
    from ..runtime.security import ROUTER_IDENTITY

    names = [ROUTER_IDENTITY, *identities]
    files = ["ca.crt", "ca.key"]
    files += [f"{n}.{ext}" for n in names for ext in ("crt", "key")]
    files += [f"zenoh/{n}.json5" for n in names]
    return files


def make_lab_certs(
    out: Path,
    *,
    force: bool = False,
    reuse_ca: bool = False,
    days: int = DEFAULT_DAYS,
    ca_days: int = DEFAULT_CA_DAYS,
    router_hosts: Sequence[str] = (),
    listen: str | None = None,
    connect: str | None = None,
) -> list[Path]:
    """Make the CA (unless ``reuse_ca``), every certificate and every Zenoh config in ``out``.

    Args:
        out: The folder (created, mode 0700).
        force: Replace existing files; otherwise any existing one stops everything.
        reuse_ca: Issue from ``out/ca.key`` and ``out/ca.crt`` (rotation) instead of a new CA.
        days: Lifetime of the router's and identities' certificates, [days].
        ca_days: Lifetime of a new CA certificate, [days].
        router_hosts: More DNS names or IP addresses of the router's certificate.
        listen: The router's endpoint in its config; None: ``tls/127.0.0.1:7447``.
        connect: The endpoint in the clients' configs; None: ``tls/localhost:7447``.

    Returns:
        The files written.

    Raises:
        FileExistsError: A file would be replaced and ``force`` is False.
        CertError: ``reuse_ca`` without a (readable) CA in ``out``.
    """
    from ..runtime import security

    out = out.resolve()
    files = planned_files(security.IDENTITIES)
    keep = {"ca.crt", "ca.key"} if reuse_ca else set()
    if reuse_ca and not all((out / f).is_file() for f in keep):
        raise CertError(f"--reuse-ca: no ca.crt and ca.key in {out}")
    existing = [f for f in files if f not in keep and (out / f).exists()]
    if existing and not force:
        raise FileExistsError(f"{out} already has {', '.join(existing)} (--force replaces them)")
    out.mkdir(mode=0o700, parents=True, exist_ok=True)
    (out / "zenoh").mkdir(mode=0o700, exist_ok=True)
    hosts = list(dict.fromkeys([*ROUTER_NAMES, *router_hosts]))
    with tempfile.TemporaryDirectory(dir=out, prefix=".certs-") as tmp:
        work = Path(tmp)
        (work / "zenoh").mkdir()
        ca_dir = out if reuse_ca else work
        if not reuse_ca:
            make_ca(work, ca_days)
        issue(work, ca_dir, security.ROUTER_IDENTITY, days, hosts)
        for name in security.IDENTITIES:
            issue(work, ca_dir, name, days)
        header = [f"Generated by `comanip certs {out}`."]
        router = security.router_config(out, (listen or security.DEFAULT_SECURE_LISTEN,))
        text = security.render_json5(router, [*security.ROUTER_HEADER[:1], *header])
        (work / "zenoh" / "router.json5").write_text(text)
        for name in security.IDENTITIES:
            client = security.client_config(
                out, name, (connect or security.DEFAULT_SECURE_CONNECT,)
            )
            text = security.render_json5(client, [*security.CLIENT_HEADER[:1], *header])
            (work / "zenoh" / f"{name}.json5").write_text(text)
        written = [f for f in files if f not in keep]
        for name in written:
            os.replace(work / name, out / name)  # replace() keeps each file's own mode
    return [out / f for f in written]


def run(args: argparse.Namespace) -> int:
    """Write the certificates and configs, or print the router's container config."""
    from ..runtime import security

    if args.print_router_config or args.print_client_config:
        if args.print_router_config:
            sys.stdout.write(security.container_router_json5())
        if args.print_client_config:
            sys.stdout.write(security.container_client_json5())
        return 0
    if args.dir is None:
        print("comanip certs: DIR is required", file=sys.stderr)
        return EXIT_USAGE
    if args.days <= 0 or args.ca_days <= 0:
        print("comanip certs: --days and --ca-days must be > 0", file=sys.stderr)
        return EXIT_USAGE
    try:
        written = make_lab_certs(
            args.dir,
            force=args.force,
            reuse_ca=args.reuse_ca,
            days=args.days,
            ca_days=args.ca_days,
            router_hosts=args.router_host,
            listen=args.listen,
            connect=args.connect,
        )
    except (FileExistsError, CertError, OSError) as exc:
        print(f"comanip certs: {exc}; nothing written", file=sys.stderr)
        return EXIT_USAGE
    print(f"comanip certs: wrote {len(written)} files to {args.dir.resolve()}")
    print(f"  identities: {', '.join(security.IDENTITIES)}; valid {args.days} days")
    if not args.reuse_ca:
        print("  keep ca.key offline (it issues identities); hand out only ca.crt")
    return 0


if __name__ == "__main__":
    _parser = argparse.ArgumentParser(prog="comanip certs", description=HELP)
    add_arguments(_parser)
    sys.exit(run(_parser.parse_args()))
