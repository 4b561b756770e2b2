"""Fixtures: the real firmware running in simavr (firmware/build/harness), timed in simulated cycles."""

from __future__ import annotations

import os
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
FIRMWARE = REPO / "firmware"
BUILD = FIRMWARE / "build"


def _ensure_built() -> None:
    """Build firmware + harness if needed (CI builds them in `make test`; never skip)."""
    wanted = [BUILD / "harness", BUILD / "wheatnav-motor-servo.elf", BUILD / "wheatnav-motor-dc.elf"]
    if not all(p.exists() for p in wanted):
        subprocess.run(["make", "-C", str(FIRMWARE)], check=True, capture_output=True, timeout=300)


@dataclass
class Event:
    t_s: float  # simulated seconds
    name: str
    value: float


class SimAvr:
    """One harness process: ATmega328P + firmware, UART on a pty, control on pipes."""

    def __init__(self, variant: str = "servo", *, plant: bool = False, realtime: float = 1.0):
        _ensure_built()
        self.elf = BUILD / f"wheatnav-motor-{variant}.elf"
        args = [str(BUILD / "harness"), str(self.elf), "--realtime", str(realtime)]
        if plant:
            args.append("--plant")
        self._err = open(os.devnull, "w")  # noqa: SIM115 - closed in close()
        self.proc = subprocess.Popen(
            args, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=self._err, text=True, bufsize=1
        )
        first = self.proc.stdout.readline().split()
        assert first and first[0] == "pty", f"harness did not start: {first}"
        self.pty = first[1]
        self.freq = int(first[2].split("=")[1])
        self.events: list[Event] = []

    def cmd(self, line: str) -> str:
        self.proc.stdin.write(line + "\n")
        self.proc.stdin.flush()
        return self.proc.stdout.readline().strip()

    def status(self) -> dict[str, float]:
        reply = self.cmd("status").split()
        assert reply[0] == "status", reply
        return {k: float(v) for k, v in (kv.split("=") for kv in reply[1:])}

    def now_s(self) -> float:
        return self.status()["cycle"] / self.freq

    def poll_events(self) -> list[Event]:
        self.proc.stdin.write("events\n")
        self.proc.stdin.flush()
        new = []
        while True:
            line = self.proc.stdout.readline()
            assert line, "harness died"
            if line.startswith("end"):
                break
            _, cycle, name, value = line.split()
            new.append(Event(int(cycle) / self.freq, name, float(value)))
        self.events += new
        return new

    def wait_sim(self, seconds: float, timeout_s: float = 30.0) -> None:
        """Wait until the simulated clock has advanced by ``seconds``."""
        t_end = self.now_s() + seconds
        deadline = time.monotonic() + timeout_s
        while self.now_s() < t_end:
            assert time.monotonic() < deadline, "simulation stalled"
            time.sleep(0.01)

    def wait_for(self, predicate, timeout_s: float = 10.0, what: str = "condition"):
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            st = self.status()
            if predicate(st):
                return st
            time.sleep(0.01)
        raise AssertionError(f"timed out waiting for {what}: {self.status()}")

    def symbol(self, name: str) -> int:
        out = subprocess.run(["avr-nm", str(self.elf)], check=True, capture_output=True, text=True).stdout
        for line in out.splitlines():
            parts = line.split()
            if len(parts) == 3 and parts[2] == name:
                return int(parts[0], 16)
        raise KeyError(name)

    def close(self) -> None:
        if self.proc.poll() is None:
            try:
                self.cmd("quit")
                self.proc.wait(timeout=5)
            except Exception:  # noqa: BLE001
                self.proc.kill()
                self.proc.wait()
        self._err.close()


@pytest.fixture
def sim():
    s = SimAvr("servo")
    yield s
    s.close()


@pytest.fixture
def sim_dc():
    s = SimAvr("dc", plant=True)
    yield s
    s.close()


@pytest.fixture
def make_sim():
    made: list[SimAvr] = []

    def factory(*args, **kw) -> SimAvr:
        s = SimAvr(*args, **kw)
        made.append(s)
        return s

    yield factory
    for s in made:
        s.close()
