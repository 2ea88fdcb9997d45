"""Certificates for mutual-TLS tests, generated into a directory with the ``cryptography`` package.

One lab CA signs a certificate per identity (common name = the identity,
subject alternative names ``localhost`` and ``127.0.0.1``); a second,
unrelated CA signs an impostor certificate with a trusted-looking name.
"""

from __future__ import annotations

import datetime
import ipaddress
from dataclasses import dataclass
from pathlib import Path

from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import NameOID

VALID_FOR = datetime.timedelta(days=1)


@dataclass(frozen=True)
class Identity:
    """A certificate and its private key (PEM files)."""

    cert: str
    key: str


@dataclass(frozen=True)
class LabCerts:
    """``ca`` signs every identity in ``identities``; ``impostor`` is signed by another CA."""

    ca: str
    identities: dict[str, Identity]
    impostor: Identity

    def __getitem__(self, name: str) -> Identity:
        return self.identities[name]


def _name(common_name: str) -> x509.Name:
    return x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, common_name)])


def _write(directory: Path, stem: str, key: ec.EllipticCurvePrivateKey, cert: x509.Certificate) -> Identity:
    key_path, cert_path = directory / f"{stem}.key", directory / f"{stem}.pem"
    key_path.write_bytes(key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8, serialization.NoEncryption()))
    cert_path.write_bytes(cert.public_bytes(serialization.Encoding.PEM))
    return Identity(str(cert_path), str(key_path))


def _authority(common_name: str) -> tuple[ec.EllipticCurvePrivateKey, x509.Certificate]:
    key = ec.generate_private_key(ec.SECP256R1())
    now = datetime.datetime.now(datetime.UTC)
    cert = (
        x509.CertificateBuilder()
        .subject_name(_name(common_name))
        .issuer_name(_name(common_name))
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - datetime.timedelta(minutes=5))
        .not_valid_after(now + VALID_FOR)
        .add_extension(x509.BasicConstraints(ca=True, path_length=None), critical=True)
        .sign(key, hashes.SHA256())
    )
    return key, cert


def _leaf(
    common_name: str, ca_key: ec.EllipticCurvePrivateKey, ca_cert: x509.Certificate
) -> tuple[ec.EllipticCurvePrivateKey, x509.Certificate]:
    key = ec.generate_private_key(ec.SECP256R1())
    now = datetime.datetime.now(datetime.UTC)
    names = [x509.DNSName("localhost"), x509.IPAddress(ipaddress.ip_address("127.0.0.1"))]
    cert = (
        x509.CertificateBuilder()
        .subject_name(_name(common_name))
        .issuer_name(ca_cert.subject)
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - datetime.timedelta(minutes=5))
        .not_valid_after(now + VALID_FOR)
        .add_extension(x509.SubjectAlternativeName(names), critical=False)
        .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
        .sign(ca_key, hashes.SHA256())
    )
    return key, cert


def make_lab_certs(directory: Path, names: tuple[str, ...] = ("gcs", "operator", "viewer")) -> LabCerts:
    """A lab CA, one certificate per name, and an impostor named ``operator`` from a foreign CA."""
    directory.mkdir(parents=True, exist_ok=True)
    ca_key, ca_cert = _authority("flysafe-lab-ca")
    ca = _write(directory, "ca", ca_key, ca_cert).cert
    identities = {name: _write(directory, name, *_leaf(name, ca_key, ca_cert)) for name in names}
    foreign_key, foreign_cert = _authority("foreign-ca")
    impostor = _write(directory, "impostor", *_leaf("operator", foreign_key, foreign_cert))
    return LabCerts(ca, identities, impostor)
