"""The fleet's own certificate authority: key pairs and certificates, written 0600.

Pure file work with ``cryptography`` (no zenoh): :func:`make_ca` makes the fleet's CA,
:func:`issue` a certificate for one identity (its common name is the identity: ``uav-<N>`` for
a drone, ``operator-<name>`` for an operator, see :func:`common_name`), signed by the CA, valid
as both TLS server and client (a zenoh peer is both).  Keys are EC P-256 in PKCS#8 PEM.
:func:`check_private` refuses a key file that others than its owner can read or write.
Existing files are never overwritten unless ``force`` is given.
"""

from __future__ import annotations

import datetime as dt
import os
import stat
from pathlib import Path

from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from fleet.errors import FleetError

CA_CERT, CA_KEY = "ca.pem", "ca.key"
VALID_DAYS = 3650


class KeyFileError(FleetError):
    """A key or certificate file is missing, unsafe or would be overwritten."""


def common_name(uav: int | None = None, operator: str | None = None) -> str:
    if (uav is None) == (operator is None):
        raise ValueError("exactly one of uav and operator")
    return f"uav-{uav}" if uav is not None else f"operator-{operator}"


def identity_files(out: Path, cn: str) -> tuple[Path, Path]:
    """(certificate, private key) of identity ``cn`` in the keys folder ``out``."""
    return out / f"{cn}.pem", out / f"{cn}.key"


def write_private(path: Path, data: bytes, force: bool) -> None:
    """Write ``data`` to ``path`` readable by its owner only (0600 from the start)."""
    if path.exists() and not force:
        raise KeyFileError(f"{path} exists: not overwritten (use --force to replace it)")
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    try:
        os.fchmod(fd, 0o600)
        os.write(fd, data)
    finally:
        os.close(fd)
    os.replace(tmp, path)


def check_private(path: str | os.PathLike[str]) -> Path:
    """``path`` if it is a regular file that only its owner can read or write."""
    p = Path(path)
    try:
        st = p.stat()
    except OSError as exc:
        raise KeyFileError(f"key file {p}: {exc.strerror}") from None
    if not stat.S_ISREG(st.st_mode):
        raise KeyFileError(f"key file {p} is not a regular file")
    if st.st_mode & 0o077:
        raise KeyFileError(f"key file {p} has mode {stat.S_IMODE(st.st_mode):04o}: others can "
                           f"read it; refused (chmod 600 {p})")
    return p


def _name(cn: str, fleet: str) -> x509.Name:
    return x509.Name([x509.NameAttribute(NameOID.ORGANIZATION_NAME, f"fleet {fleet}"),
                      x509.NameAttribute(NameOID.COMMON_NAME, cn)])


def _key_pem(key: ec.EllipticCurvePrivateKey) -> bytes:
    return key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                             serialization.NoEncryption())


def make_ca(out: Path, fleet: str, force: bool = False) -> Path:
    """A new CA for ``fleet`` in ``out`` (``ca.pem``, ``ca.key``); returns the certificate."""
    cert_path, key_path = out / CA_CERT, out / CA_KEY
    for p in (cert_path, key_path):
        if p.exists() and not force:
            raise KeyFileError(f"{p} exists: not overwritten (use --force to replace it)")
    key = ec.generate_private_key(ec.SECP256R1())
    name = _name(f"fleet-{fleet}-ca", fleet)
    now = dt.datetime.now(dt.timezone.utc)
    cert = (x509.CertificateBuilder().subject_name(name).issuer_name(name)
            .public_key(key.public_key()).serial_number(x509.random_serial_number())
            .not_valid_before(now - dt.timedelta(minutes=5))
            .not_valid_after(now + dt.timedelta(days=VALID_DAYS))
            .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
            .add_extension(x509.KeyUsage(digital_signature=False, content_commitment=False,
                                         key_encipherment=False, data_encipherment=False,
                                         key_agreement=False, key_cert_sign=True, crl_sign=True,
                                         encipher_only=False, decipher_only=False), critical=True)
            .add_extension(x509.SubjectKeyIdentifier.from_public_key(key.public_key()),
                           critical=False)
            .sign(key, hashes.SHA256()))
    write_private(key_path, _key_pem(key), force)
    write_private(cert_path, cert.public_bytes(serialization.Encoding.PEM), True)
    return cert_path


def load_ca(out: Path) -> tuple[x509.Certificate, ec.EllipticCurvePrivateKey]:
    cert_path, key_path = out / CA_CERT, out / CA_KEY
    if not cert_path.exists():
        raise KeyFileError(f"no CA in {out}: run `fleet keys init` first")
    check_private(key_path)
    cert = x509.load_pem_x509_certificate(cert_path.read_bytes())
    key = serialization.load_pem_private_key(key_path.read_bytes(), password=None)
    if not isinstance(key, ec.EllipticCurvePrivateKey):
        raise KeyFileError(f"{key_path} is not an EC key made by `fleet keys init`")
    return cert, key


def issue(out: Path, cn: str, force: bool = False, days: int = VALID_DAYS) -> tuple[Path, Path]:
    """A certificate and key for identity ``cn``, signed by the CA in ``out``."""
    cert_path, key_path = identity_files(out, cn)
    for p in (cert_path, key_path):
        if p.exists() and not force:
            raise KeyFileError(f"{p} exists: not overwritten (use --force to replace it)")
    ca_cert, ca_key = load_ca(out)
    fleet = ca_cert.subject.get_attributes_for_oid(NameOID.ORGANIZATION_NAME)[0].value
    key = ec.generate_private_key(ec.SECP256R1())
    now = dt.datetime.now(dt.timezone.utc)
    cert = (x509.CertificateBuilder().subject_name(_name(cn, str(fleet).removeprefix("fleet ")))
            .issuer_name(ca_cert.subject).public_key(key.public_key())
            .serial_number(x509.random_serial_number())
            .not_valid_before(now - dt.timedelta(minutes=5))
            .not_valid_after(now + dt.timedelta(days=days))
            .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
            .add_extension(x509.SubjectAlternativeName([x509.DNSName(cn)]), critical=False)
            .add_extension(x509.ExtendedKeyUsage([ExtendedKeyUsageOID.SERVER_AUTH,
                                                  ExtendedKeyUsageOID.CLIENT_AUTH]),
                           critical=False)
            .add_extension(x509.KeyUsage(digital_signature=True, content_commitment=False,
                                         key_encipherment=False, data_encipherment=False,
                                         key_agreement=True, key_cert_sign=False,
                                         crl_sign=False, encipher_only=False,
                                         decipher_only=False), critical=True)
            .add_extension(x509.AuthorityKeyIdentifier.from_issuer_public_key(
                ca_key.public_key()), critical=False)
            .sign(ca_key, hashes.SHA256()))
    write_private(key_path, _key_pem(key), force)
    write_private(cert_path, cert.public_bytes(serialization.Encoding.PEM), True)
    return cert_path, key_path


def write_signing_key(path: Path, force: bool = False) -> Path:
    """A fresh 32-byte MAVLink 2 signing secret, hex, 0600."""
    write_private(path, os.urandom(32).hex().encode() + b"\n", force)
    return path
