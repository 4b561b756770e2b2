import pytest

from wheatnav.textlog import host_port, next_eol, open_log


@pytest.mark.parametrize(("data", "start", "want"), [
    (b"ab\ncd", 0, 2), (b"ab\r\ncd", 0, 2), (b"ab\r\ncd", 3, 3), (b"ab\rcd\n", 0, 2),
    (b"ab\rcd\n", 3, 5), (b"abcd", 0, -1), (b"", 0, -1),
])
def test_next_eol(data, start, want):
    assert next_eol(bytearray(data), start) == want


def test_open_log_errors_name_the_path(tmp_path):
    with pytest.raises(FileNotFoundError, match=r"nope\.log: no such file"):
        open_log(tmp_path / "nope.log", "a log file")
    with pytest.raises(IsADirectoryError, match="is a directory, not a sensor log"):
        open_log(tmp_path, "a sensor log")
    p = tmp_path / "x.log"
    p.write_bytes(b"$GPGGA\r\n")
    with open_log(p, "a log file") as fh:
        assert fh.read() == b"$GPGGA\r\n"


@pytest.mark.parametrize(("spec", "default", "want"), [
    ("tcp://10.0.0.2:5000", None, ("10.0.0.2", 5000)), ("tcp://:5000", None, ("", 5000)),
    ("gpsd://phone", 2947, ("phone", 2947)),
])
def test_host_port(spec, default, want):
    assert host_port(spec, default) == want


def test_host_port_errors_name_the_spec():
    with pytest.raises(ValueError, match=r"tcp://h:99999: port is not a number"):
        host_port("tcp://h:99999")
    with pytest.raises(ValueError, match=r"tcp://h: needs a port, e.g. tcp://h:5000"):
        host_port("tcp://h", example_port=5000)
