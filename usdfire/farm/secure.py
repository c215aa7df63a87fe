"""Who may talk to the farm's scheduler: TLS settings of the client, checked
before anything connects.

A Dask scheduler runs whatever function a client sends it, so a farm is only
as closed as its comms. The client's certificates come from Dask's own
configuration, the same keys every Dask tool reads (a YAML file under
``~/.config/dask/`` or ``DASK_CONFIG``, or ``DASK_DISTRIBUTED__COMM__...``
environment variables):

* ``distributed.comm.tls.ca-file``      the farm's CA certificate (PEM);
* ``distributed.comm.tls.client.cert``  this client's certificate, signed by that CA;
* ``distributed.comm.tls.client.key``   its private key (may be inside the cert file);
* ``distributed.comm.require-encryption`` true: plain ``tcp://`` is refused.

``--tls-ca-file``/``--tls-cert``/``--tls-key`` on the command line set the same
keys for one command (:func:`flag_config`) and imply ``require-encryption``.

Everything that can be told without the network (a ``tcp://`` address while
encryption is required, a ``tls://`` address with no certificate configured,
a missing file, an expired certificate, a key that does not belong to the
certificate) is a :class:`SchedulerRefused` here, before any connection.
:mod:`usdfire.farm.probe` tells the rest (down, another protocol, another CA).

An embedded ``local:N`` cluster does not use this configuration: it gets
certificates made for the run (:func:`run_security`).
"""
from __future__ import annotations

import datetime as _dt
import ssl
from contextlib import nullcontext
from pathlib import Path

#: the Dask configuration keys of the client's TLS files, by what they hold
TLS_KEYS = {"ca_file": "distributed.comm.tls.ca-file", "cert": "distributed.comm.tls.client.cert",
            "key": "distributed.comm.tls.client.key"}
REQUIRE = "distributed.comm.require-encryption"
#: schemes whose comms are encrypted
ENCRYPTED = ("tls", "wss")


class SchedulerRefused(Exception):
    """The ``--scheduler`` cannot be used: one line naming the address, what is
    wrong and what to set. Raised before any task is submitted or file written."""


def _what_to_set(*keys: str) -> str:
    """The advice closing a refusal: which Dask configuration keys (or flags) to set."""
    keys = keys or tuple(TLS_KEYS.values())
    return f"set {', '.join(keys)} in your Dask configuration (or --tls-ca-file, --tls-cert, --tls-key)"


def flag_config(ca_file: str | None = None, cert: str | None = None, key: str | None = None):
    """A ``dask.config.set`` context holding the ``--tls-*`` flags given (paths
    made absolute) and ``require-encryption``; a no-op context without flags."""
    given = {TLS_KEYS["ca_file"]: ca_file, TLS_KEYS["cert"]: cert, TLS_KEYS["key"]: key}
    given = {k: str(Path(v).expanduser().resolve()) for k, v in given.items() if v}
    if not given:
        return nullcontext()
    import dask

    return dask.config.set({**given, REQUIRE: True})


def client_security():
    """A ``distributed.Security`` for a client of a running scheduler, from the Dask configuration."""
    from distributed import Security

    return Security()


def _pem_or_file(value: str, field: str, address: str) -> bytes:
    """The PEM text of the configured ``field`` (a key of :data:`TLS_KEYS`):
    inline PEM (Dask allows it) or a file's contents."""
    if "\n" in value:
        return value.encode()
    try:
        return Path(value).expanduser().read_bytes()
    except OSError as exc:
        raise SchedulerRefused(f"{address}: cannot read {TLS_KEYS[field]} = {value} "
                               f"({exc.strerror or exc}); {_what_to_set(TLS_KEYS[field])}") from None


def _check_cert_dates(pem: bytes, label: str, address: str) -> None:
    """An expired (or not yet valid) certificate, told from its own dates (UTC)."""
    from cryptography import x509

    try:
        cert = x509.load_pem_x509_certificate(pem)
    except ValueError:
        raise SchedulerRefused(f"{address}: {label} is not a PEM certificate; "
                               f"{_what_to_set(TLS_KEYS['cert'])}") from None
    now = _dt.datetime.now(_dt.timezone.utc)
    if cert.not_valid_after_utc < now:
        raise SchedulerRefused(f"{address}: the client certificate {label} expired on "
                               f"{cert.not_valid_after_utc:%Y-%m-%d %H:%M} UTC; ask the farm's CA for a "
                               f"new one and {_what_to_set(TLS_KEYS['cert'])}")
    if cert.not_valid_before_utc > now:
        raise SchedulerRefused(f"{address}: the client certificate {label} is valid only from "
                               f"{cert.not_valid_before_utc:%Y-%m-%d %H:%M} UTC (check this machine's clock)")


def client_context(security, address: str) -> ssl.SSLContext | None:
    """Check ``security`` against ``address`` and build the client's TLS context
    (None for an unencrypted address). ``SchedulerRefused`` for a plain address
    while encryption is required, no certificate configured for ``tls://``, an
    unreadable file, an expired certificate or a key that does not match."""
    scheme = address.split("://", 1)[0]
    if scheme not in ENCRYPTED:
        if security.require_encryption:
            raise SchedulerRefused(
                f"{address}: not encrypted, and {REQUIRE} is set (or --tls-* given), so it is refused "
                f"before connecting; use the scheduler's tls:// address")
        return None
    tls = security.get_tls_config_for_role("client")
    missing = [k for k in ("ca_file", "cert") if not tls.get(k)]
    if missing:
        what = ", ".join(TLS_KEYS[k] for k in missing)
        raise SchedulerRefused(f"{address}: no client certificate for TLS ({what} not set); {_what_to_set()}")
    _pem_or_file(tls["ca_file"], "ca_file", address)
    cert_pem = _pem_or_file(tls["cert"], "cert", address)
    key_pem = _pem_or_file(tls["key"], "key", address) if tls.get("key") else cert_pem
    if b"ENCRYPTED" in key_pem:          # OpenSSL would stop and ask for the passphrase on the terminal
        raise SchedulerRefused(f"{address}: the client key is protected by a passphrase, which Dask cannot "
                               f"give; set {TLS_KEYS['key']} to an unencrypted key readable only by you")
    label = "(inline)" if "\n" in tls["cert"] else tls["cert"]
    _check_cert_dates(cert_pem, label, address)
    try:
        return security.get_connection_args("client")["ssl_context"]
    except ssl.SSLError as exc:
        if "KEY_VALUES_MISMATCH" in str(exc) or getattr(exc, "reason", "") == "KEY_VALUES_MISMATCH":
            raise SchedulerRefused(f"{address}: the client key {tls.get('key') or '(in the cert file)'} "
                                   f"does not match the certificate {label}; set {TLS_KEYS['key']} "
                                   f"(or --tls-key) to the key that certificate was made for") from None
        raise SchedulerRefused(f"{address}: cannot load the client certificate and key ({exc}); "
                               f"{_what_to_set()}") from None


def run_security():
    """Certificates for one ``local:N`` run, in memory only (``Security.temporary``:
    a fresh self-signed key pair that the scheduler, the workers and this client
    share; a client without it is refused). Needs ``cryptography``."""
    from distributed import Security

    return Security.temporary()
