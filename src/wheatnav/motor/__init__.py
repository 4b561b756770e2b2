"""wheatnav.motor: motor controllers behind the :class:`wheatnav.interfaces.Actuator` interface.

* ``arduino:PORT[?baud=115200]``: the wheatnav Arduino firmware (``firmware/``) over a
  serial port, :class:`wheatnav.motor.arduino.ArduinoActuator`.
* ``mavlink:CONNECTION[?target=1&max_speed=1.0&max_steer=30&cutter_relay=N]``: an ArduPilot Rover via
  MAVLink MANUAL_CONTROL, :class:`wheatnav.motor.mavlink.MavlinkActuator`; CONNECTION is a
  pymavlink connection string such as ``udpout:127.0.0.1:14550``.
* ``sim`` is reserved for the simulator (``wheatnav.sim.harness``).

Protocol details: ``docs/motor-protocol.md``.
"""

from __future__ import annotations

from urllib.parse import parse_qsl

from wheatnav.interfaces import Actuator

__all__ = ["open_actuator", "parse_spec"]

_ARDUINO_OPTS = {"baud": int, "heartbeat": float, "handshake": float}
_MAVLINK_OPTS = {"target": int, "max_speed": float, "max_steer": float, "rate": float, "cutter_relay": int}
_MAY_BE_ZERO = {"cutter_relay"}


def parse_spec(spec: str) -> tuple[str, str, dict[str, float | int]]:
    """Split ``KIND:ADDRESS[?key=value&...]`` into (kind, address, typed options).

    Raises
    ------
    ValueError
        Unknown kind, empty address, unknown option or a value of the wrong type.
    """
    if not isinstance(spec, str) or ":" not in spec:
        raise ValueError(f"controller spec {spec!r}: expected arduino:PORT[?baud=N] or mavlink:CONNECTION")
    kind, rest = spec.split(":", 1)
    if kind not in ("arduino", "mavlink"):
        raise ValueError(f"controller spec {spec!r}: unknown kind {kind!r} (arduino, mavlink or sim)")
    address, _, query = rest.partition("?")
    if not address:
        raise ValueError(f"controller spec {spec!r}: missing {'serial port' if kind == 'arduino' else 'connection'}")
    allowed = _ARDUINO_OPTS if kind == "arduino" else _MAVLINK_OPTS
    opts: dict[str, float | int] = {}
    for key, value in parse_qsl(query, keep_blank_values=True):
        if key not in allowed:
            raise ValueError(f"controller spec {spec!r}: unknown option {key!r} (allowed: {', '.join(allowed)})")
        try:
            opts[key] = allowed[key](value)
        except ValueError:
            raise ValueError(
                f"controller spec {spec!r}: option {key}={value!r} is not a {allowed[key].__name__}"
            ) from None
        if opts[key] < 0 or (opts[key] == 0 and key not in _MAY_BE_ZERO):
            raise ValueError(
                f"controller spec {spec!r}: option {key}={value} must be {'>= 0' if key in _MAY_BE_ZERO else 'positive'}"
            )
    return kind, address, opts


def open_actuator(spec: str, *, wait: bool = True) -> Actuator:
    """Open the motor controller named by ``spec``.

    A controller that cannot be reached is still returned: its ``state()`` is
    ``NOT_CONNECTED`` and its ``last_error`` says why (one line); it keeps trying to
    reconnect. Only a malformed spec raises ``ValueError``.
    """
    if spec == "sim":
        raise ValueError("controller 'sim' is the simulated vehicle: it is created by wheatnav.sim.harness, not by open_actuator")
    kind, address, opts = parse_spec(spec)
    if kind == "arduino":
        from wheatnav.motor.arduino import ArduinoActuator

        kw = {}
        if "heartbeat" in opts:
            kw["heartbeat_s"] = float(opts["heartbeat"])
        if "handshake" in opts:
            kw["handshake_s"] = float(opts["handshake"])
        return ArduinoActuator(address, int(opts.get("baud", 115200)), wait=wait, name=spec, **kw)
    from wheatnav.motor.mavlink import MavlinkActuator

    return MavlinkActuator(
        address,
        target_system=int(opts.get("target", 1)),
        max_speed_mps=float(opts.get("max_speed", 1.0)),
        max_steer_deg=float(opts.get("max_steer", 30.0)),
        rate_hz=float(opts.get("rate", 10.0)),
        cutter_relay=int(opts["cutter_relay"]) if "cutter_relay" in opts else None,
    )
