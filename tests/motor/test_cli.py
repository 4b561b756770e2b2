"""`wheatnav motor ...` against the firmware in simavr, and its one-line errors."""

from __future__ import annotations

import json

from wheatnav.cli.main import main


def test_cli_against_the_emulated_controller(sim, capsys):
    spec = f"arduino:{sim.pty}"
    assert main(["motor", "ping", "--controller", spec]) == 0
    out = capsys.readouterr().out
    assert "firmware 1.0.0 (protocol 1), steering servo" in out
    assert "command timeout 250 ms" in out

    assert main(["motor", "drive", "--controller", spec, "--speed", "0.4", "--steer", "-5", "--duration", "0.5"]) == 0
    st = sim.status()
    assert st["lduty"] == 0  # stopped again at the end
    assert any(e.name == "lduty" and abs(e.value - 103 / 256) < 1e-5 for e in sim.poll_events())  # 0.4 m/s -> 102

    assert main(["motor", "estop", "--controller", spec]) == 0
    assert main(["motor", "status", "--controller", spec, "--json"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    status = json.loads(lines[-1])
    assert status["state"] == "estop" and "sw_estop" in status["flags"]
    assert status["frames_ok"] >= 5 and status["crc_errors"] == 0

    assert main(["motor", "estop-reset", "--controller", spec]) == 0
    assert "state ready" in capsys.readouterr().out


def test_cli_errors_are_one_line(capsys):
    assert main(["motor", "ping", "--controller", "arduino:/dev/nonexistent-tty", "--timeout", "0.5"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0
    assert err.startswith("wheatnav motor: error: arduino:/dev/nonexistent-tty: cannot open serial port")
    assert main(["motor", "status", "--controller", "serial:/dev/ttyUSB0"]) == 2
    assert "unknown kind 'serial'" in capsys.readouterr().err


def test_cli_drive_refuses_a_nan_speed_or_angle_before_connecting(capsys):
    # the controller does not exist: the flag check must come first, and NaN must never be sent
    for flag in ("--speed", "--steer"):
        assert main(["motor", "drive", "--controller", "arduino:/dev/nonexistent-tty", flag, "nan"]) == 2
        assert capsys.readouterr().err.strip() == f"wheatnav motor: error: {flag} nan: must be a finite number"
