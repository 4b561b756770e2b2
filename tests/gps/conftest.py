"""Shared fixtures for GPS tests."""

import socket

import pytest

from wheatnav.gps.nmeagen import walk


def _free_port(kind=socket.SOCK_STREAM):
    s = socket.socket(socket.AF_INET, kind)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


@pytest.fixture
def free_port():
    return _free_port


@pytest.fixture
def epochs_log(tmp_path):
    data, truth = walk(20)
    p = tmp_path / "walk.nmea"
    p.write_bytes(data)
    return p, data, truth
