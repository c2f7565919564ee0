"""A host name whose lookup never ends does not hold up Ctrl-C, and is given up in 10 s.

The monitor runs in a mount namespace of its own (``unshare``, root) whose /etc/resolv.conf
names a name server on a loopback address of this test: a socket that takes every query and
never answers, with the C resolver told to wait 30 s per try, 5 tries. The test sends SIGINT
once the query has arrived (the monitor is inside its lookup), so nothing depends on timing.
"""

from __future__ import annotations

import random
import shutil
import signal
import socket
import subprocess
import sys

import pytest

from support.proc import READY_TIMEOUT_S

#: Mount a file over /etc/resolv.conf in a private mount namespace, then run the command.
_WITH_RESOLV_CONF = 'mount --bind "$0" /etc/resolv.conf && exec "$@"'


@pytest.fixture
def silent_name_server():
    """A UDP socket on port 53 of a free loopback address that never answers."""
    import os

    if os.geteuid() != 0 or shutil.which("unshare") is None:
        pytest.skip("needs root and unshare to give the monitor its own resolv.conf")
    rng = random.Random()
    for _ in range(50):
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        host = f"127.{rng.randrange(1, 255)}.{rng.randrange(0, 255)}.{rng.randrange(1, 255)}"
        try:
            sock.bind((host, 53))
        except OSError:
            sock.close()
            continue
        yield sock
        sock.close()
        return
    pytest.skip("no free loopback address for port 53")


@pytest.mark.parametrize("connection", ["tcp:slow-name.example:5760", "udpout:slow.example:1"])
def test_sigint_during_a_lookup_that_never_ends_stops_the_monitor(
    tmp_path, silent_name_server, connection
):
    conf = tmp_path / "resolv.conf"
    conf.write_text(
        f"nameserver {silent_name_server.getsockname()[0]}\noptions timeout:30 attempts:5\n"
    )
    rrd = tmp_path / "r.rrd"
    cmd = [sys.executable, "-m", "mavframes", "live", connection, "--rrd", str(rrd)]
    proc = subprocess.Popen(
        ["unshare", "--mount", "--propagation", "private", "sh", "-c", _WITH_RESOLV_CONF,
         str(conf), *cmd],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        silent_name_server.settimeout(READY_TIMEOUT_S)
        query, _ = silent_name_server.recvfrom(512)  # the monitor is waiting for its answer
        assert connection.split(":")[1].split(".")[0].encode() in query
        proc.send_signal(signal.SIGINT)
        # The resolver alone would wait 150 s, the monitor's own lookup timeout 10 s (exit 2).
        out, err = proc.communicate(timeout=READY_TIMEOUT_S)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 130, err
    assert err.strip().endswith("mavframes: interrupted") and "Traceback" not in err
    assert not rrd.exists()  # nothing was opened before the link could work


def test_a_name_service_that_never_answers_is_one_line_and_exit_2(tmp_path, silent_name_server):
    """No signal: the monitor gives the lookup up itself (10 s), before any output is opened."""
    conf = tmp_path / "resolv.conf"
    conf.write_text(
        f"nameserver {silent_name_server.getsockname()[0]}\noptions timeout:30 attempts:5\n"
    )
    rrd = tmp_path / "r.rrd"
    cmd = [sys.executable, "-m", "mavframes", "live", "udpout:slow.example:1", "--rrd", str(rrd)]
    r = subprocess.run(
        ["unshare", "--mount", "--propagation", "private", "sh", "-c", _WITH_RESOLV_CONF,
         str(conf), *cmd],
        capture_output=True, text=True, timeout=READY_TIMEOUT_S,
    )  # fmt: skip
    assert r.returncode == 2, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "no answer from the name service in 10 s" in lines[0], r.stderr
    assert not rrd.exists()
