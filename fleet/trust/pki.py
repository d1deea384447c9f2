"""The fleet's own certificate authority: key pairs and certificates, written 0600.

Pure file work with ``cryptography`` (no zenoh): :func:`make_ca` makes the fleet's CA,
:func:`issue` a certificate for one identity (its common name is the identity: ``uav-<N>`` for
a drone, ``operator-<name>`` for an operator: :attr:`fleet.trust.zsec.Role.cn`), signed by the CA, valid
as both TLS server and client (a zenoh peer is both).  Keys are EC P-256 in PKCS#8 PEM.
:func:`check_private` refuses a key file that others than its owner can read or write.
Existing files are never overwritten unless ``force`` is given.
"""

from __future__ import annotations

import datetime as dt
import os
from pathlib import Path

from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from fleet.trust.files import (  # noqa: F401 (offered here too)
    CA_CERT, CA_KEY, KeyFileError, check_private, identity_files, write_private,
)

VALID_DAYS = 3650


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
