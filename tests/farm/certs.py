"""Certificates for the TLS farm tests, made with ``cryptography`` as a studio's
CA would make them with openssl: a CA, then per-role keys and certificates
signed by it (EC P-256 keys: fast to generate, accepted by OpenSSL at Dask's
minimum TLS 1.2)."""
from __future__ import annotations

import datetime as dt
import ipaddress
from pathlib import Path

from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import NameOID

DAY = dt.timedelta(days=1)


def _key():
    return ec.generate_private_key(ec.SECP256R1())


def _write_key(key, path: Path) -> Path:
    path.write_bytes(key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                                       serialization.NoEncryption()))
    return path


def _write_cert(cert, path: Path) -> Path:
    path.write_bytes(cert.public_bytes(serialization.Encoding.PEM))
    return path


def _name(cn: str) -> x509.Name:
    return x509.Name([x509.NameAttribute(NameOID.ORGANIZATION_NAME, "test studio"),
                      x509.NameAttribute(NameOID.COMMON_NAME, cn)])


class CA:
    """A certificate authority in ``folder``: ``ca.pem`` and signed leaves."""

    def __init__(self, folder: Path, name: str):
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.name = name
        self.key = _key()
        now = dt.datetime.now(dt.timezone.utc)
        self.cert = (x509.CertificateBuilder().subject_name(_name(name)).issuer_name(_name(name))
                     .public_key(self.key.public_key()).serial_number(x509.random_serial_number())
                     .not_valid_before(now - DAY).not_valid_after(now + 30 * DAY)
                     .add_extension(x509.BasicConstraints(ca=True, path_length=None), critical=True)
                     .add_extension(x509.KeyUsage(digital_signature=True, key_cert_sign=True, crl_sign=True,
                                                  content_commitment=False, key_encipherment=False,
                                                  data_encipherment=False, key_agreement=False,
                                                  encipher_only=False, decipher_only=False), critical=True)
                     .sign(self.key, hashes.SHA256()))
        self.ca_file = _write_cert(self.cert, self.folder / f"{name}.pem")

    def leaf(self, cn: str, expired: bool = False) -> tuple[Path, Path]:
        """(cert.pem, key.pem) of ``cn`` signed by this CA; ``expired``: valid until yesterday."""
        key = _key()
        now = dt.datetime.now(dt.timezone.utc)
        start, end = (now - 10 * DAY, now - DAY) if expired else (now - DAY, now + 30 * DAY)
        cert = (x509.CertificateBuilder().subject_name(_name(cn)).issuer_name(self.cert.subject)
                .public_key(key.public_key()).serial_number(x509.random_serial_number())
                .not_valid_before(start).not_valid_after(end)
                .add_extension(x509.SubjectAlternativeName([x509.DNSName("localhost"),
                                                            x509.IPAddress(ipaddress.ip_address("127.0.0.1"))]),
                               critical=False)
                .sign(self.key, hashes.SHA256()))
        stem = f"{self.name}-{cn}"
        return _write_cert(cert, self.folder / f"{stem}.pem"), _write_key(key, self.folder / f"{stem}.key")


def other_key(folder: Path) -> Path:
    """A private key that belongs to no certificate (for a mismatched cert/key pair)."""
    return _write_key(_key(), Path(folder) / "stray.key")


def passphrase_key(folder: Path) -> Path:
    """A private key encrypted with a passphrase (a client cannot use it unattended)."""
    path = Path(folder) / "locked.key"
    path.write_bytes(_key().private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                                          serialization.BestAvailableEncryption(b"secret")))
    return path
