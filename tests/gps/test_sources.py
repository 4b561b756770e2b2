"""Sources against real sockets, a pseudo-terminal serial port, stdin and files."""

import os
import socket
import subprocess
import sys
import threading
import time

import pytest

from wheatnav.gps.fix import Fix
from wheatnav.gps.nmeagen import walk as make_epochs
from wheatnav.gps.sources import open_source


def _collect(source, n, timeout_s=5.0):
    out = []
    for s in source.states(timeout_s=timeout_s):
        if isinstance(s, Fix):
            out.append(s)
            if len(out) >= n:
                break
    source.close()
    return out


def _check_positions(fixes, truth):
    assert len(fixes) == len(truth)
    for f, (_, lat, lon) in zip(fixes, truth, strict=True):
        assert abs(f.lat_deg - lat) < 1e-7 and abs(f.lon_deg - lon) < 1e-7
        assert f.mode == 3 and f.satellites == 12


def test_file_source(epochs_log):
    path, _, truth = epochs_log
    _check_positions(_collect(open_source(str(path)), 100), truth)


def test_tcp_client_against_real_server():
    data, truth = make_epochs(15)
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(1)
    port = srv.getsockname()[1]

    def serve():
        conn, _ = srv.accept()
        for i in range(0, len(data), 97):  # odd chunking: sentences split across packets
            conn.sendall(data[i : i + 97])
        conn.close()
        srv.close()

    threading.Thread(target=serve, daemon=True).start()
    _check_positions(_collect(open_source(f"tcp://127.0.0.1:{port}"), 100), truth)


def test_tcp_server_receives_from_a_pushing_client(free_port):
    data, truth = make_epochs(10)
    port = free_port()
    source = open_source(f"tcp://:{port}", listen_once=True)

    def push():
        time.sleep(0.2)
        with socket.create_connection(("127.0.0.1", port)) as c:
            c.sendall(data)

    threading.Thread(target=push, daemon=True).start()
    _check_positions(_collect(source, 100, timeout_s=5.0), truth)


def test_udp_datagrams_one_sentence_each_without_line_ends(free_port):
    data, truth = make_epochs(8)
    port = free_port(socket.SOCK_DGRAM)
    source = open_source(f"udp://127.0.0.1:{port}")

    def send():
        time.sleep(0.2)
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        for line in data.split(b"\r\n"):
            if line:
                s.sendto(line, ("127.0.0.1", port))
                time.sleep(0.002)
        s.close()

    threading.Thread(target=send, daemon=True).start()
    fixes = _collect(source, len(truth), timeout_s=2.0)
    # The last epoch closes on idle (no following sentence): all 8 arrive.
    _check_positions(fixes, truth)


def test_serial_port_on_a_pseudo_terminal():
    data, truth = make_epochs(6)
    master, slave = os.openpty()
    name = os.ttyname(slave)
    source = open_source(name, baud=9600)

    def write():
        time.sleep(0.2)
        os.write(master, data)

    threading.Thread(target=write, daemon=True).start()
    fixes = _collect(source, len(truth), timeout_s=2.0)
    os.close(master)
    os.close(slave)
    _check_positions(fixes, truth)


def test_stdin_via_cli(epochs_log):
    _, data, truth = epochs_log
    out = subprocess.run([sys.executable, "-m", "wheatnav.cli.main", "gps", "read", "-", "--json"],
                         input=data, capture_output=True, timeout=30)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.decode().splitlines()
    assert len(lines) == len(truth)
    assert '"time": "2021-06-05T12:00:00.000Z"' in lines[0]
    assert b"0 rejected" in out.stderr


@pytest.mark.parametrize("spec, words", [
    ("tcp://127.0.0.1:{port}", "connection refused"),
    ("gpsd://127.0.0.1:{port}", "connection refused"),
    ("/dev/ttyNOSUCH0", "no such serial port"),
    ("/nonexistent/log.nmea", "no such file"),
    ("bogus://x:1", "unknown scheme"),
    ("tcp://127.0.0.1", "needs a port"),
])
def test_unreachable_sources_give_one_line_errors(spec, words, free_port):
    spec = spec.format(port=free_port())
    out = subprocess.run([sys.executable, "-m", "wheatnav.cli.main", "gps", "read", spec],
                         capture_output=True, timeout=30)
    err = out.stderr.decode()
    assert out.returncode == 2
    assert len(err.strip().splitlines()) == 1 and words in err and "Traceback" not in err
