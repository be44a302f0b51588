"""A site's bus credentials: a CA, one TLS certificate per role, user/password files (`mapg bus gen-certs`).

Zenoh's TLS (rustls + webpki) wants X.509 v3: the CA with basicConstraints CA:TRUE and keyCertSign,
each leaf not a CA, with subjectAltName (the name a client checks when `verify_name_on_connect`) and
both serverAuth and clientAuth (a node listens and connects), keys as PKCS#8 PEM. The role is the
certificate's common name: Zenoh's access control matches it (`cert_common_names`).

`check_certificate` is what the bus runs before opening a TLS session, so an expired certificate,
one from another CA or a key that does not belong to it is one sentence instead of a handshake
that fails somewhere on the other side. Libraries raise MapgError; nothing prints here.
"""

from __future__ import annotations

import datetime as dt
import ipaddress
import os
import secrets
from dataclasses import dataclass, field
from pathlib import Path

from mapg_robot.errors import MapgError

#: The roles of a site: the robot (its rmw_zenoh router, the base and the simulator), the control
#: node (the only publisher of cmd_vel), the other pipeline nodes, and the operator consoles.
DEFAULT_ROLES = ("robot", "control", "node", "console")
DEFAULT_HOSTS = ("localhost", "127.0.0.1", "::1")
CA_NAME = "ca"


@dataclass
class SiteFiles:
    """What `generate_site` wrote."""

    directory: Path
    ca_certificate: Path
    certificates: dict[str, tuple[Path, Path]] = field(default_factory=dict)  # role -> (cert, key)
    password_files: dict[str, Path] = field(default_factory=dict)  # role -> file with its password
    dictionary_file: Path | None = None  # user:password lines for the listening side


def _now() -> dt.datetime:
    return dt.datetime.now(dt.timezone.utc)


def _crypto():
    try:
        from cryptography import x509
        from cryptography.hazmat.primitives import hashes, serialization
        from cryptography.hazmat.primitives.asymmetric import ec
        from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID
    except ImportError as exc:  # a dependency of the package; only a broken install lacks it
        raise MapgError("the 'cryptography' package is missing: reinstall mapg-robot (pip install -e .)") from exc
    return x509, hashes, serialization, ec, ExtendedKeyUsageOID, NameOID


def write_private(path: Path, data: bytes) -> None:
    """Write `data` readable by the owner only (a key or a password)."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "wb") as f:
        f.write(data)


def _san(hosts: list[str]):
    x509 = _crypto()[0]
    names = []
    for h in hosts:
        try:
            names.append(x509.IPAddress(ipaddress.ip_address(h.strip("[]"))))
        except ValueError:
            names.append(x509.DNSName(h))
    return x509.SubjectAlternativeName(names)


def make_ca(common_name: str = "mapg-site-ca", days: float = 3650, not_before: dt.datetime | None = None):
    """A self-signed CA: (private key, certificate)."""
    x509, hashes, _, ec, _, NameOID = _crypto()
    key = ec.generate_private_key(ec.SECP256R1())
    start = not_before or _now() - dt.timedelta(minutes=5)
    name = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, common_name)])
    ski = x509.SubjectKeyIdentifier.from_public_key(key.public_key())
    cert = (x509.CertificateBuilder().subject_name(name).issuer_name(name).public_key(key.public_key())
            .serial_number(x509.random_serial_number()).not_valid_before(start)
            .not_valid_after(start + dt.timedelta(days=days))
            .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
            .add_extension(x509.KeyUsage(digital_signature=True, key_cert_sign=True, crl_sign=True,
                                         content_commitment=False, key_encipherment=False, data_encipherment=False,
                                         key_agreement=False, encipher_only=False, decipher_only=False), critical=True)
            .add_extension(ski, critical=False)
            .sign(key, hashes.SHA256()))
    return key, cert


def issue(ca_key, ca_cert, common_name: str, hosts: list[str] | tuple[str, ...] = DEFAULT_HOSTS,
          days: float = 825, not_before: dt.datetime | None = None):
    """A leaf certificate for `common_name` signed by the CA: (private key, certificate)."""
    x509, hashes, _, ec, EKU, NameOID = _crypto()
    key = ec.generate_private_key(ec.SECP256R1())
    start = not_before or _now() - dt.timedelta(minutes=5)
    cert = (x509.CertificateBuilder()
            .subject_name(x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, common_name)]))
            .issuer_name(ca_cert.subject).public_key(key.public_key())
            .serial_number(x509.random_serial_number()).not_valid_before(start)
            .not_valid_after(start + dt.timedelta(days=days))
            .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
            .add_extension(x509.KeyUsage(digital_signature=True, key_cert_sign=False, crl_sign=False,
                                         content_commitment=False, key_encipherment=False, data_encipherment=False,
                                         key_agreement=False, encipher_only=False, decipher_only=False), critical=True)
            .add_extension(x509.ExtendedKeyUsage([EKU.SERVER_AUTH, EKU.CLIENT_AUTH]), critical=False)
            .add_extension(_san(list(hosts)), critical=False)
            .add_extension(x509.SubjectKeyIdentifier.from_public_key(key.public_key()), critical=False)
            .add_extension(x509.AuthorityKeyIdentifier.from_issuer_public_key(ca_key.public_key()), critical=False)
            .sign(ca_key, hashes.SHA256()))
    return key, cert


def write_pair(key, cert, cert_path: Path, key_path: Path | None = None) -> None:
    """Write a certificate (PEM) and, when given, its key (PKCS#8 PEM, mode 0600)."""
    _, _, serialization, *_ = _crypto()
    cert_path.write_bytes(cert.public_bytes(serialization.Encoding.PEM))
    if key_path is not None:
        write_private(key_path, key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                                                   serialization.NoEncryption()))


def generate_site(directory: str | Path, roles: list[str] | tuple[str, ...] = DEFAULT_ROLES,
                  hosts: list[str] | tuple[str, ...] = (), days: float = 825, overwrite: bool = False) -> SiteFiles:
    """A CA and, per role, `<role>.pem` + `<role>.key` (common name = role) and a password file
    `<role>.password`; `usrpwd.txt` holds every `role:password` line for the listening side."""
    d = Path(directory)
    roles = list(dict.fromkeys(roles))
    if not roles:
        raise MapgError("give at least one role to issue a certificate for (e.g. robot, control, node, console)")
    for role in roles:
        if role == CA_NAME:
            raise MapgError(f"the role '{CA_NAME}' would overwrite the CA's files: call it something else")
        if not role.replace("_", "").replace("-", "").isascii() or not role.replace("_", "").replace("-", "").isalnum():
            raise MapgError(f"the role '{role}' is not a plain name (letters, digits, '-' and '_')")
    if d.exists() and not d.is_dir():
        raise MapgError(f"{d} exists and is not a directory")
    existing = [p.name for p in (d / f"{CA_NAME}.pem", d / f"{CA_NAME}.key", d / "usrpwd.txt") if p.exists()]
    if existing and not overwrite:
        raise MapgError(f"{d} already holds a site ({', '.join(existing)}): pass --overwrite to replace it, "
                        "which invalidates every certificate issued from it")
    alt = list(dict.fromkeys([*DEFAULT_HOSTS, *hosts]))
    from mapg_robot.config.bus import check_robot_host

    for h in hosts:
        try:
            check_robot_host(h)
        except ValueError:
            raise MapgError(f"the host '{h}' is not a host name or an IP address (e.g. ai-worker.local or "
                            "192.168.1.10)") from None
    try:
        d.mkdir(parents=True, exist_ok=True)
        ca_key, ca_cert = make_ca(days=max(days, 3650))
        files = SiteFiles(d, d / f"{CA_NAME}.pem")
        write_pair(ca_key, ca_cert, files.ca_certificate, d / f"{CA_NAME}.key")
        lines = []
        for role in roles:
            key, cert = issue(ca_key, ca_cert, role, alt, days)
            files.certificates[role] = (d / f"{role}.pem", d / f"{role}.key")
            write_pair(key, cert, *files.certificates[role])
            password = secrets.token_urlsafe(24)
            files.password_files[role] = d / f"{role}.password"
            write_private(files.password_files[role], (password + "\n").encode())
            lines.append(f"{role}:{password}")
        files.dictionary_file = d / "usrpwd.txt"
        write_private(files.dictionary_file, ("\n".join(lines) + "\n").encode())
    except OSError as exc:
        raise MapgError(f"could not write the site credentials to {d}: {exc.strerror or exc}") from None
    return files


def _load_cert(path: Path, what: str):
    x509 = _crypto()[0]
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise MapgError(f"the {what} {path} cannot be read: {exc.strerror or exc}") from None
    try:
        return x509.load_pem_x509_certificate(data)
    except ValueError:
        raise MapgError(f"the {what} {path} is not a PEM certificate") from None


def load_certificate(path: Path):
    """A PEM certificate; raises MapgError in one sentence."""
    return _load_cert(path, "certificate")


def load_private_key(path: Path):
    """An unencrypted PEM private key; raises MapgError in one sentence."""
    serialization = _crypto()[2]
    try:
        return serialization.load_pem_private_key(Path(path).read_bytes(), password=None)
    except OSError as exc:
        raise MapgError(f"the private key {path} cannot be read: {exc.strerror or exc}") from None
    except (ValueError, TypeError):
        raise MapgError(f"the private key {path} is not an unencrypted PEM private key") from None


def common_name(cert) -> str | None:
    """The certificate's subject common name (what Zenoh's ACL matches), if it has one."""
    NameOID = _crypto()[5]
    attrs = cert.subject.get_attributes_for_oid(NameOID.COMMON_NAME)
    return str(attrs[0].value) if attrs else None


def check_certificate(cert_path: Path, key_path: Path | None, ca_path: Path | None) -> str | None:
    """Raise MapgError in one sentence unless the certificate is valid now, signed by the CA and matches
    its key; returns its common name."""
    _, _, serialization, ec, *_ = _crypto()
    cert = _load_cert(cert_path, "certificate")
    now = _now()
    if now > cert.not_valid_after_utc:
        raise MapgError(f"the certificate {cert_path} expired on {cert.not_valid_after_utc:%Y-%m-%d %H:%M} UTC: "
                        "issue a new one (mapg bus gen-certs)")
    if now < cert.not_valid_before_utc:
        raise MapgError(f"the certificate {cert_path} is not valid before {cert.not_valid_before_utc:%Y-%m-%d %H:%M} "
                        "UTC: check this machine's clock")
    if ca_path is not None:
        ca = _load_cert(ca_path, "CA certificate")
        try:
            cert.verify_directly_issued_by(ca)
        except Exception as exc:  # InvalidSignature, or a key type that does not match
            raise MapgError(f"the certificate {cert_path} was not issued by the CA {ca_path} "
                            f"({type(exc).__name__}): use certificates of this site's CA") from None
    if key_path is not None:
        key = load_private_key(key_path)
        pub = serialization.PublicFormat.SubjectPublicKeyInfo
        if key.public_key().public_bytes(serialization.Encoding.PEM, pub) != \
                cert.public_key().public_bytes(serialization.Encoding.PEM, pub):
            raise MapgError(f"the private key {key_path} does not belong to the certificate {cert_path}")
    return common_name(cert)
