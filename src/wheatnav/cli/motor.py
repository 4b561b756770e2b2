"""``wheatnav motor ping|status|drive|estop|estop-reset --controller SPEC``: talk to a motor controller."""

from __future__ import annotations

import json
import math
import time

from wheatnav.interfaces import ActuatorState, DriveCommand

HELP_SPEC = "arduino:PORT[?baud=115200] or mavlink:CONNECTION (e.g. mavlink:udpout:127.0.0.1:14550)"


def register(sub) -> None:
    p = sub.add_parser("motor", help="talk to the motor controller (Arduino firmware or MAVLink rover)")
    msub = p.add_subparsers(dest="motor_cmd", metavar="ACTION", required=True)

    def add(name: str, help_text: str):
        sp = msub.add_parser(name, help=help_text)
        sp.add_argument("--controller", required=True, metavar="SPEC", help=HELP_SPEC)
        sp.add_argument("--timeout", type=float, default=3.0, metavar="S", help="connection timeout, s (default 3)")
        return sp

    add("ping", "check the link and the firmware version")
    sp = add("status", "print the controller's telemetry")
    sp.add_argument("--json", action="store_true", help="machine-readable output")
    sp = add("drive", "drive for a while, then stop")
    sp.add_argument("--steer", type=float, default=0.0, metavar="DEG", help="steering angle, degrees, + left")
    sp.add_argument("--speed", type=float, default=0.0, metavar="M/S", help="speed, m/s, negative = reverse")
    sp.add_argument("--duration", type=float, default=1.0, metavar="S", help="seconds to drive (default 1)")
    sp.add_argument("--cutter", action="store_true", help="run the cutter bar")
    add("estop", "latch the emergency stop")
    add("estop-reset", "release a latched emergency stop (the e-stop switch must be released)")
    p.set_defaults(func=run)


def _connect(args):
    from wheatnav.motor import open_actuator

    act = open_actuator(args.controller)
    wait = getattr(act, "wait_connected", None)
    if wait is not None:
        wait(args.timeout)
    if act.state() == ActuatorState.NOT_CONNECTED:
        msg = getattr(act, "last_error", None) or f"{args.controller}: not connected"
        act.close()
        raise OSError(msg)
    return act


def run(args) -> int:
    if args.motor_cmd == "drive" and not 0 < args.duration <= 600:
        raise ValueError(f"--duration {args.duration}: must be in (0, 600] s")
    if args.motor_cmd == "drive":
        for flag, v in (("--speed", args.speed), ("--steer", args.steer)):
            if not math.isfinite(v):
                raise ValueError(f"{flag} {v}: must be a finite number")
    act = _connect(args)
    try:
        return _ACTIONS[args.motor_cmd](act, args)
    finally:
        act.close()


def _is_arduino(act) -> bool:
    return hasattr(act, "estop_reset")


def _ping(act, args) -> int:
    if not _is_arduino(act):
        print(f"{args.controller}: vehicle type {act.vehicle_type} answers, state {act.state().value}")
        return 0
    info = act.ping()
    if info is None:
        raise OSError(f"{args.controller}: no answer to PING")
    print(
        f"{args.controller}: wheatnav motor firmware {info.version} (protocol {info.protocol_version}), "
        f"steering {info.steering}, full speed {info.max_speed_mps:g} m/s, steering limit "
        f"{info.steer_max_deg:g} deg, command timeout {info.timeout_s * 1000:.0f} ms, "
        f"round trip {info.round_trip_s * 1000:.1f} ms"
    )
    return 0


def _status(act, args) -> int:
    state = act.state()
    if not _is_arduino(act):
        odo = act.odometry()
        out = {"state": state.value, "speed_mps": odo.speed_mps if odo else None}
        print(json.dumps(out) if args.json else f"state {state.value}, ground speed {out['speed_mps']}")
        return 0
    t = act.request_status() or act.telemetry()
    if t is None:
        raise OSError(f"{args.controller}: no telemetry")
    from wheatnav.motor.protocol import ControllerState, TelemetryFlag

    out = {
        "state": state.value,
        "controller_state": ControllerState(t.state).name.lower(),
        "flags": [f.name.lower() for f in TelemetryFlag if t.flags & f],
        "steer_target_deg": t.steer_target_cdeg / 100,
        "steer_measured_deg": t.steer_meas_cdeg / 100,
        "pwm_left": t.pwm_left,
        "pwm_right": t.pwm_right,
        "pwm_steer": t.pwm_steer,
        "uptime_s": t.uptime_ms / 1000,
        "reset_cause": t.reset_cause,
        "frames_ok": t.frames_ok,
        "crc_errors": t.crc_errors,
        "bad_frames": t.bad_frames,
        "rx_overruns": t.rx_overruns,
        "timeouts": t.timeouts,
        "seq_gaps": t.seq_gaps,
        "pot_adc": t.pot_adc,
    }
    if args.json:
        print(json.dumps(out))
    else:
        for k, v in out.items():
            print(f"{k:20s} {', '.join(v) if isinstance(v, list) else v}")
    return 0


def _drive(act, args) -> int:
    cmd = DriveCommand(steering_deg=args.steer, speed_mps=args.speed, cutter_on=args.cutter)
    end = time.monotonic() + args.duration
    next_print = 0.0
    while time.monotonic() < end:
        act.send(cmd)  # the driver also sends heartbeats by itself
        state = act.state()
        if state in (ActuatorState.ESTOP, ActuatorState.FAULT, ActuatorState.NOT_CONNECTED):
            raise OSError(f"{args.controller}: controller went to {state.value} while driving")
        if time.monotonic() >= next_print:
            odo = act.odometry()
            if odo is not None:
                print(f"state {state.value}  speed {odo.speed_mps:+.3f} m/s  steering {odo.steering_deg:+.2f} deg")
            next_print = time.monotonic() + 0.5
        time.sleep(0.05)
    return 0


def _estop(act, args) -> int:
    if not _is_arduino(act):
        raise ValueError(f"{args.controller}: e-stop over MAVLink is not supported; use the vehicle's own kill switch")
    act.estop()
    print(f"{args.controller}: emergency stop latched")
    return 0


def _estop_reset(act, args) -> int:
    if not _is_arduino(act):
        raise ValueError(f"{args.controller}: e-stop reset over MAVLink is not supported")
    from wheatnav.motor.protocol import Nack

    reply = act.estop_reset()
    if isinstance(reply, Nack):
        print(f"{args.controller}: reset refused, the e-stop input is still pressed")
        return 1
    if reply is None:
        raise OSError(f"{args.controller}: no answer to the reset")
    time.sleep(0.05)
    print(f"{args.controller}: state {act.state().value}")
    return 0 if act.state() not in (ActuatorState.ESTOP, ActuatorState.FAULT) else 1


_ACTIONS = {"ping": _ping, "status": _status, "drive": _drive, "estop": _estop, "estop-reset": _estop_reset}
