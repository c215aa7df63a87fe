"""A farm that runs only the studio's own work: ``usdfire render`` on a TLS
scheduler and worker started by hand (certificates of a CA made by the test,
see conftest.py and certs.py), the one-line refusals (exit code 5, nothing
written) and a ``local:N`` job that a client from outside cannot join.

Everything listens on 127.0.0.1; every wait is bounded (connect timeout 4 s
in the refusal cases, so a refusal must come within about that).
"""
from __future__ import annotations

import os
import re
import socket
import ssl
import subprocess
import sys
import threading
import time
from pathlib import Path

import dask
import pytest
from certs import CA, other_key, passphrase_key
from conftest import FRAMES, TINY, assert_same_images, frame_files

from usdfire import cli, exitcodes

TIMEOUT = 4.0                      # distributed.comm.timeouts.connect in the refusal cases, s
#: slack over TIMEOUT for the work before connecting (variant, stage and frame checks) on a loaded CI box
SLACK = 6.0


def _render_args(shot, out: Path, scheduler: str, frames: str = "23:24") -> list[str]:
    return ["render", str(shot[1]), "-o", str(out / "f.####.png"), "--frames", frames, *TINY,
            "--scheduler", scheduler]


def test_tls_farm_renders_the_serial_frames_with_the_dask_configuration(shot, serial_frames, tls_farm,
                                                                         tmp_path):
    with dask.config.set(tls_farm.config()):
        assert cli.main(_render_args(shot, tmp_path, tls_farm.address, "21:24")) == 0
    got = frame_files(tmp_path)
    assert sorted(got) == [21, 22, 23, 24]
    assert_same_images(got, serial_frames)


def test_tls_flags_stand_for_the_configuration(shot, serial_frames, tls_farm, tmp_path):
    ca, (cert, key) = tls_farm.ca.ca_file, tls_farm.client
    args = _render_args(shot, tmp_path, tls_farm.address, "24:24")
    assert cli.main(args + ["--tls-ca-file", str(ca), "--tls-cert", str(cert), "--tls-key", str(key)]) == 0
    assert_same_images(frame_files(tmp_path), serial_frames)
    # the flags imply require-encryption: the same files with a tcp:// address are refused unconnected
    plain = tls_farm.address.replace("tls://", "tcp://")
    assert cli.main(_render_args(shot, tmp_path / "b", plain) + ["--tls-ca-file", str(ca), "--tls-cert",
                                                                 str(cert), "--tls-key", str(key)]) \
        == exitcodes.SCHEDULER
    assert not (tmp_path / "b").exists()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def strangers(tmp_path_factory):
    """Files a client may wrongly hold: another CA's pair, a farm-CA leaf that has
    expired, a leaf of another CA beside the farm's CA file, a stray key."""
    folder = tmp_path_factory.mktemp("strangers")
    other = CA(folder, "other-ca")
    return {"other": (other.ca_file, *other.leaf("client")), "folder": folder, "other_ca": other}


def _case(name, tls_farm, dask_cluster, strangers):
    """(address, Dask configuration, words the refusal must contain) of one refusal case."""
    far, other = tls_farm, strangers["other"]
    port = far.address.rsplit(":", 1)[1]
    if name == "no certificate":
        return far.address, {}, ["no client certificate", "distributed.comm.tls.client.cert"]
    if name == "another CA":
        return far.address, far.config(*other), ["not signed by the CA", "another CA"]
    if name == "client cert of another CA":
        return far.address, far.config(cert=other[1], key=other[2]), ["rejected the client certificate",
                                                                      "not signed by the farm's CA"]
    if name == "expired":
        cert, key = far.ca.leaf("old-client", expired=True)
        return far.address, far.config(cert=cert, key=key), ["expired on"]
    if name == "mismatched key":
        return far.address, far.config(key=other_key(strangers["folder"])), ["does not match the certificate"]
    if name == "passphrase key":
        return far.address, far.config(key=passphrase_key(strangers["folder"])), ["protected by a passphrase"]
    if name == "down":
        return f"tls://127.0.0.1:{_free_port()}", far.config(), ["nothing listens there"]
    if name == "tls to a plain scheduler":
        return dask_cluster.replace("tcp://", "tls://"), far.config(), ["does not speak TLS"]
    if name == "tcp to a TLS scheduler":
        return f"tcp://127.0.0.1:{port}", {}, ["no Dask handshake within", "use tls://"]
    if name == "tcp with require-encryption":
        return (f"tcp://127.0.0.1:{_free_port()}", {"distributed.comm.require-encryption": True},
                ["refused before connecting"])
    raise AssertionError(name)


CASES = ["no certificate", "another CA", "client cert of another CA", "expired", "mismatched key",
         "passphrase key", "down",
         "tls to a plain scheduler", "tcp to a TLS scheduler", "tcp with require-encryption"]


@pytest.mark.parametrize("name", CASES)
def test_refused_in_one_line_with_exit_code_5_and_nothing_written(name, shot, tls_farm, dask_cluster,
                                                                    strangers, tmp_path, capsys):
    address, config, words = _case(name, tls_farm, dask_cluster, strangers)
    out = tmp_path / "out"
    capsys.readouterr()
    with dask.config.set({**config, "distributed.comm.timeouts.connect": f"{TIMEOUT}s"}):
        t0 = time.monotonic()
        rc = cli.main(_render_args(shot, out, address))
        elapsed = time.monotonic() - t0
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert rc == exitcodes.SCHEDULER, err
    assert len(lines) == 1 and lines[0].startswith(f"usdfire render: --scheduler {address}: "), err
    assert all(w in lines[0] for w in words), lines[0]
    assert lines[0].endswith("nothing run, nothing written")
    assert not out.exists(), "a refused job created its output folder"
    assert elapsed < TIMEOUT + SLACK, f"refused after {elapsed:.1f} s"


def test_refusal_from_the_environment_in_a_fresh_process_has_no_traceback(shot, tls_farm, strangers,
                                                                           tmp_path):
    """The Dask configuration read from ``DASK_*`` variables, as a farm job sets it."""
    ca, cert, key = strangers["other"]
    env = {**os.environ, "DASK_DISTRIBUTED__COMM__TLS__CA_FILE": str(ca),
           "DASK_DISTRIBUTED__COMM__TLS__CLIENT__CERT": str(cert),
           "DASK_DISTRIBUTED__COMM__TLS__CLIENT__KEY": str(key),
           "DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT": f"{TIMEOUT}s"}
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "usdfire.cli", *_render_args(shot, out, tls_farm.address)],
                       env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == exitcodes.SCHEDULER, r.stderr
    assert "Traceback" not in r.stderr and r.stderr.count("\n") == 1, r.stderr
    assert "not signed by the CA" in r.stderr and tls_farm.address in r.stderr
    assert not out.exists()


def test_wedge_refused_before_any_wedge_folder(shot, tls_farm, tmp_path, capsys):
    out = tmp_path / "wedges"
    rc = cli.main(["wedge", str(shot[0]), "--vary", "fire:spread:speed=0.2,0.6", "-o", str(out), "-q",
                   "--scheduler", tls_farm.address])
    assert rc == exitcodes.SCHEDULER
    assert "usdfire wedge: --scheduler" in capsys.readouterr().err
    assert not out.exists()


# --- local:N: closed to everyone but the job ---------------------------------------------------

def _listen_addresses(port: int) -> set[str]:
    """Local IPv4/IPv6 addresses (hex, as /proc/net shows them) listening on ``port``."""
    found = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        if not os.path.exists(table):
            continue
        for line in open(table).read().splitlines()[1:]:
            local, state = line.split()[1], line.split()[3]
            addr, p = local.split(":")
            if state == "0A" and int(p, 16) == port:     # 0A: LISTEN
                found.add(addr)
    return found


def _outsider_attempts(address: str) -> dict[str, str]:
    """What each outside client got: the exception's type, '' if it was let in."""
    from distributed import Client, Security

    port = int(address.rsplit(":", 1)[1])
    results = {}
    attempts = {"tcp://": (address.replace("tls://", "tcp://"), None),
                # another run's certificate: same subject (dask-internal), another key
                "tls:// other run's certificate": (address, Security.temporary())}
    for label, (addr, sec) in attempts.items():
        try:
            with Client(addr, security=sec, timeout=3):
                results[label] = ""
        except Exception as exc:  # noqa: BLE001 - any refusal will do; being let in is the failure
            results[label] = type(exc).__name__
    # a TLS client that trusts any server and shows no certificate: the scheduler must reject it
    ctx = ssl.create_default_context()
    ctx.check_hostname, ctx.verify_mode = False, ssl.CERT_NONE
    try:
        with socket.create_connection(("127.0.0.1", port), timeout=3) as raw, \
                ctx.wrap_socket(raw) as tls:
            tls.settimeout(3)
            results["tls:// no certificate"] = "" if tls.recv(1) else "closed"
    except (ssl.SSLError, OSError) as exc:
        results["tls:// no certificate"] = type(exc).__name__
    return results


def test_local_job_refuses_outside_clients_and_its_frames_are_unaffected(shot, serial_frames, tmp_path):
    out = tmp_path / "f.####.png"
    proc = subprocess.Popen([sys.executable, "-m", "usdfire.cli", "render", str(shot[1]), "-o", str(out),
                             "--frames", "9:24", *TINY, "--scheduler", "local:2"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    err: list[str] = []
    seen = threading.Event()
    address: list[str] = []

    def read():
        for chunk in proc.stderr:
            err.append(chunk)
            m = re.search(r"local:2: scheduler (tls://127\.0\.0\.1:\d+)", chunk)
            if m and not address:
                address.append(m.group(1))
                seen.set()

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    try:
        assert seen.wait(120), "".join(err)[-2000:]
        port = int(address[0].rsplit(":", 1)[1])
        assert _listen_addresses(port) == {"0100007F"}, "the scheduler listens beyond 127.0.0.1"
        results = _outsider_attempts(address[0])
        still_running = proc.poll() is None
        proc.wait(timeout=240)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=30)
    reader.join(timeout=10)
    assert all(results.values()), f"an outside client got in: {results}"
    assert still_running, "the job ended before the outsiders had tried: nothing was shown"
    assert proc.returncode == 0, "".join(err)[-3000:]
    got = frame_files(tmp_path)
    assert sorted(got) == list(range(9, 25))
    assert_same_images({f: p for f, p in got.items() if f >= FRAMES[0]}, serial_frames)


def _http_status(port: int, path: str) -> int:
    import urllib.error
    import urllib.request

    try:
        return urllib.request.urlopen(f"http://127.0.0.1:{port}{path}", timeout=5).status
    except urllib.error.HTTPError as exc:
        return exc.code


@pytest.mark.parametrize("dashboard", [None, "127.0.0.1:0"])
def test_local_cluster_is_tls_on_loopback_with_a_dashboard_only_when_asked(dashboard):
    from usdfire.farm.cluster import DASHBOARD_KEY, client_for, parse_scheduler

    with dask.config.set({DASHBOARD_KEY: dashboard}), client_for(parse_scheduler("local:1")) as client:
        info = client.scheduler_info()
        addresses = [client.scheduler.address, *info["workers"]]
        assert all(a.startswith("tls://127.0.0.1:") for a in addresses), addresses
        http = info["services"]["dashboard"]      # Dask's HTTP server, with or without pages
        assert _listen_addresses(http) == {"0100007F"}
        pages = {p: _http_status(http, p) for p in ("/status", "/info/main/workers.html", "/metrics")}
        worker_http = next(iter(info["workers"].values()))["services"]["dashboard"]
        pages["worker /metrics"] = _http_status(worker_http, "/metrics")
    expected = 404 if dashboard is None else 200   # nothing served unless asked for
    assert set(pages.values()) == {expected}, pages
