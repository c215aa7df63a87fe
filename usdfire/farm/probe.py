"""One look at a running scheduler before the Dask client connects, so that a
farm that cannot be used is refused in one line, within the connect timeout.

Dask's own connect retries every failure (a refused connection, a TLS
handshake that fails) until its timeout and then reports the last error with
a traceback; here one connection tells which case it is:

* nothing listens at the address (the scheduler is down, a wrong port);
* ``tls://``: the scheduler's certificate is not signed by the configured CA
  (the client's files come from another CA than the farm's), or has expired;
  the scheduler rejected the client's certificate (signed by another CA,
  expired, revoked); the other side does not speak TLS (a plain ``tcp://``
  scheduler, a web server);
* ``tcp://``: no Dask handshake arrives (a TLS scheduler, which waits for a
  TLS hello, or another service).

A Dask scheduler writes its handshake as soon as a connection is accepted,
so after the TLS handshake the first byte read is either its handshake (all
is well: the probe closes, the scheduler drops the half-open comm) or the
alert with which it rejects the client's certificate (TLS 1.3 sends it after
the client's handshake is already done). Other schemes (``ws://``, ``ucx://``)
are left to Dask.
"""
from __future__ import annotations

import socket
import ssl
import time

from usdfire.farm.secure import TLS_KEYS, SchedulerRefused

#: TLS alerts with which a scheduler rejects the client's certificate -> why
_REJECTED = {
    "TLSV1_ALERT_UNKNOWN_CA": "it is not signed by the farm's CA",
    "SSLV3_ALERT_CERTIFICATE_EXPIRED": "it has expired",
    "SSLV3_ALERT_CERTIFICATE_REVOKED": "it was revoked",
    "SSLV3_ALERT_BAD_CERTIFICATE": "the scheduler calls it bad",
    "SSLV3_ALERT_CERTIFICATE_UNKNOWN": "the scheduler cannot use it",
    "TLSV1_ALERT_DECRYPT_ERROR": "its signature does not verify",
    "TLSV13_ALERT_CERTIFICATE_REQUIRED": "the scheduler requires one and none was sent",
    "TLSV1_ALERT_ACCESS_DENIED": "the scheduler denies it access",
}
#: what OpenSSL says when the other side's bytes are not TLS records
_NOT_TLS = ("WRONG_VERSION_NUMBER", "RECORD_LAYER_FAILURE", "PACKET_LENGTH_TOO_LONG", "HTTP_REQUEST",
            "UNEXPECTED_EOF_WHILE_READING", "UNEXPECTED_RECORD", "TLSV1_ALERT_PROTOCOL_VERSION")


def _host_port(address: str) -> tuple[str, int]:
    from distributed.comm import parse_address, parse_host_port

    _, loc = parse_address(address)
    try:
        return parse_host_port(loc)
    except ValueError:
        raise SchedulerRefused(f"{address}: no port; a scheduler's address is like tls://host:8786") from None


def _open(address: str, host: str, port: int, timeout: float) -> socket.socket:
    try:
        return socket.create_connection((host, port), timeout=timeout)
    except socket.gaierror as exc:
        raise SchedulerRefused(f"{address}: unknown host {host!r} ({exc.strerror})") from None
    except ConnectionRefusedError:
        raise SchedulerRefused(f"{address}: nothing listens there (connection refused): is the scheduler "
                               f"running? start it, or give the address it printed") from None
    except TimeoutError:
        raise SchedulerRefused(f"{address}: no answer within {timeout:g} s (distributed.comm.timeouts.connect): "
                               f"host down or a firewall drops the connection") from None
    except OSError as exc:
        raise SchedulerRefused(f"{address}: cannot connect ({exc.strerror or exc})") from None


def _left(deadline: float) -> float:
    return max(0.05, deadline - time.monotonic())


def _probe_tls(address: str, sock: socket.socket, ctx: ssl.SSLContext, deadline: float,
               timeout: float) -> None:
    try:
        tls = ctx.wrap_socket(sock, server_hostname=None, do_handshake_on_connect=False)
    except ssl.SSLError as exc:  # pragma: no cover - only on a context Dask would not build
        raise SchedulerRefused(f"{address}: TLS setup failed ({exc.reason or exc})") from None
    try:
        tls.settimeout(_left(deadline))
        tls.do_handshake()
        tls.settimeout(_left(deadline))
        first = tls.recv(1)
    except ssl.SSLCertVerificationError as exc:
        if exc.verify_code == 10:       # X509_V_ERR_CERT_HAS_EXPIRED
            why = "the scheduler's certificate has expired: the farm must renew it"
        else:
            why = (f"the scheduler's certificate is not signed by the CA in {TLS_KEYS['ca_file']} "
                   f"({exc.verify_message}): your certificates come from another CA than this farm's; "
                   f"set {TLS_KEYS['ca_file']}, {TLS_KEYS['cert']} and {TLS_KEYS['key']} to the farm's")
        raise SchedulerRefused(f"{address}: {why}") from None
    except ssl.SSLError as exc:
        reason = exc.reason or ""
        if reason in _REJECTED:
            raise SchedulerRefused(
                f"{address}: the scheduler rejected the client certificate ({_REJECTED[reason]}); set "
                f"{TLS_KEYS['cert']} and {TLS_KEYS['key']} to a certificate signed by the farm's CA") from None
        if reason in _NOT_TLS or isinstance(exc, ssl.SSLEOFError):
            said = reason or "closed during the TLS handshake"
            raise SchedulerRefused(f"{address}: does not speak TLS ({said}); a plain Dask scheduler "
                                   f"is tcp://, a TLS one is tls://") from None
        raise SchedulerRefused(f"{address}: TLS handshake failed ({reason or exc})") from None
    except (TimeoutError, socket.timeout):
        raise SchedulerRefused(f"{address}: no TLS handshake within {timeout:g} s "
                               f"(distributed.comm.timeouts.connect): not a Dask scheduler?") from None
    except OSError as exc:                # reset by the peer mid-handshake
        raise SchedulerRefused(f"{address}: the connection was closed during the TLS handshake "
                               f"({exc.strerror or exc}): not a TLS scheduler?") from None
    finally:
        tls.close()
    if not first:
        raise SchedulerRefused(f"{address}: the scheduler closed the connection after the TLS handshake "
                               f"without a Dask handshake: not a Dask scheduler?")


def _probe_tcp(address: str, sock: socket.socket, deadline: float, timeout: float) -> None:
    try:
        sock.settimeout(_left(deadline))
        first = sock.recv(8)
    except (TimeoutError, socket.timeout):
        raise SchedulerRefused(f"{address}: no Dask handshake within {timeout:g} s: if it is a TLS scheduler "
                               f"use tls://host:port and set {TLS_KEYS['ca_file']}, {TLS_KEYS['cert']}, "
                               f"{TLS_KEYS['key']}; else it is another service") from None
    except OSError as exc:
        raise SchedulerRefused(f"{address}: the connection was closed ({exc.strerror or exc})") from None
    finally:
        sock.close()
    if not first:
        raise SchedulerRefused(f"{address}: closed the connection without a Dask handshake: "
                               f"another service, or a scheduler refusing this host")


def probe(address: str, ctx: ssl.SSLContext | None, timeout: float) -> None:
    """Raise :class:`SchedulerRefused` unless a Dask scheduler answers at
    ``address`` with ``ctx`` (the client's TLS context for ``tls://``, None for
    ``tcp://``) within ``timeout`` seconds. Other schemes pass unprobed."""
    scheme = address.split("://", 1)[0]
    if scheme not in ("tcp", "tls"):
        return
    deadline = time.monotonic() + timeout
    host, port = _host_port(address)
    sock = _open(address, host, port, timeout)
    if scheme == "tls":
        _probe_tls(address, sock, ctx, deadline, timeout)
    else:
        _probe_tcp(address, sock, deadline, timeout)
