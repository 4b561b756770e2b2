"""MAVLink output checked by decoding what it sends with pymavlink over UDP."""

from __future__ import annotations

import socket
import time

from pymavlink import mavutil

from wheatnav.interfaces import ActuatorState, DriveCommand
from wheatnav.motor import open_actuator

MAV = mavutil.mavlink


def free_udp_port() -> int:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def recv(vehicle, kind: str, timeout_s: float = 2.0, where=lambda m: True):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        m = vehicle.recv_match(type=kind, blocking=True, timeout=0.1)
        if m is not None and where(m):
            return m
    raise AssertionError(f"no {kind} within {timeout_s} s")


def test_mavlink_manual_control_as_ardupilot_rover_reads_it():
    port = free_udp_port()
    vehicle = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=1, source_component=1)
    act = open_actuator(f"mavlink:udpout:127.0.0.1:{port}?max_speed=2.0&max_steer=25")
    try:
        hb = recv(vehicle, "HEARTBEAT")
        assert hb.type == MAV.MAV_TYPE_GCS
        assert act.state() == ActuatorState.NOT_CONNECTED  # no vehicle heartbeat yet

        act.send(DriveCommand(steering_deg=10.0, speed_mps=0.5))
        m = recv(vehicle, "MANUAL_CONTROL", where=lambda m: m.z != 0)
        assert m.target == 1
        assert m.y == -400  # 10 deg left of 25 deg full lock; ArduPilot steers right for +y
        assert m.z == 250  # 0.5 of 2.0 m/s
        assert (m.x, m.r) == (0, 0)
        assert m.get_srcSystem() == 255

        act.send(DriveCommand(steering_deg=-40.0, speed_mps=-3.0))  # beyond limits: clipped
        m = recv(vehicle, "MANUAL_CONTROL", where=lambda m: m.z < 0)
        assert (m.y, m.z) == (1000, -1000)

        # the vehicle answers: armed rover in MANUAL, moving at 0.8 m/s
        t0 = time.monotonic()
        act.send(DriveCommand(steering_deg=5.0, speed_mps=1.0))
        while time.monotonic() - t0 < 2.0 and act.state() == ActuatorState.NOT_CONNECTED:
            vehicle.mav.heartbeat_send(MAV.MAV_TYPE_GROUND_ROVER, MAV.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                       MAV.MAV_MODE_FLAG_SAFETY_ARMED | MAV.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                                       0, MAV.MAV_STATE_ACTIVE)
            vehicle.mav.vfr_hud_send(0.0, 0.8, 0, 20, 0.0, 0.0)
            time.sleep(0.05)
        assert act.state() == ActuatorState.READY
        assert act.vehicle_type == MAV.MAV_TYPE_GROUND_ROVER
        time.sleep(0.1)
        odo = act.odometry()
        assert odo is not None and abs(odo.speed_mps - 0.8) < 1e-6 and odo.steering_deg == 5.0

        # MANUAL_CONTROL keeps coming at about 10 Hz (ArduPilot drops overrides after 3 s)
        vehicle.recv_match(type="MANUAL_CONTROL", blocking=False)
        t0 = time.monotonic()
        n = 0
        while time.monotonic() - t0 < 0.5:
            if vehicle.recv_match(type="MANUAL_CONTROL", blocking=True, timeout=0.1):
                n += 1
        assert 3 <= n <= 8

        vehicle.mav.heartbeat_send(MAV.MAV_TYPE_GROUND_ROVER, MAV.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0,
                                   MAV.MAV_STATE_EMERGENCY)
        deadline = time.monotonic() + 2
        while act.state() != ActuatorState.ESTOP and time.monotonic() < deadline:
            time.sleep(0.02)
        assert act.state() == ActuatorState.ESTOP
    finally:
        act.close()
    # close sends neutral controls
    m = recv(vehicle, "MANUAL_CONTROL", where=lambda m: m.z == 0)
    assert m.y == 0
    vehicle.close()


def test_mavlink_without_vehicle_is_not_connected_and_never_blocks():
    port = free_udp_port()
    t0 = time.monotonic()
    act = open_actuator(f"mavlink:udpout:127.0.0.1:{port}")
    for _ in range(50):
        act.send(DriveCommand(steering_deg=1.0, speed_mps=0.2))
    assert act.state() == ActuatorState.NOT_CONNECTED
    assert act.odometry() is None
    act.close()
    assert time.monotonic() - t0 < 3.0


def test_mavlink_cutter_relay_follows_the_command():
    port = free_udp_port()
    vehicle = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=1, source_component=1)
    act = open_actuator(f"mavlink:udpout:127.0.0.1:{port}?cutter_relay=2")
    try:
        act.send(DriveCommand(steering_deg=0.0, speed_mps=0.3, cutter_on=True))
        on = recv(vehicle, "COMMAND_LONG", where=lambda m: m.param2 == 1.0)
        assert on.command == MAV.MAV_CMD_DO_SET_RELAY and on.param1 == 2.0
        assert (on.target_system, on.target_component) == (1, 1)
        act.send(DriveCommand(steering_deg=0.0, speed_mps=0.3, cutter_on=False))
        off = recv(vehicle, "COMMAND_LONG", where=lambda m: m.param2 == 0.0)
        assert off.command == MAV.MAV_CMD_DO_SET_RELAY and off.param1 == 2.0
        act.send(DriveCommand(steering_deg=0.0, speed_mps=0.3, cutter_on=True))
        recv(vehicle, "COMMAND_LONG", where=lambda m: m.param2 == 1.0)
    finally:
        act.close()
    # closing switches the cutter off
    recv(vehicle, "COMMAND_LONG", where=lambda m: m.param2 == 0.0)
    vehicle.close()


def test_mavlink_non_finite_command_is_neutral_and_cutter_off():
    act = open_actuator(f"mavlink:udpout:127.0.0.1:{free_udp_port()}?max_speed=2.0&max_steer=25")
    try:
        # clamped, NaN was +1000: full throttle and full lock
        assert act.manual_control_axes(DriveCommand(float("nan"), float("nan"))) == (0, 0)
        assert act.manual_control_axes(DriveCommand(0.0, float("inf"))) == (0, 0)
        assert act.manual_control_axes(DriveCommand(10.0, 1.0)) == (-400, 500)
    finally:
        act.close()
