"""The real firmware in simavr, driven through its emulated UART, checked in simulated time."""

from __future__ import annotations

import random
import time

import pytest
import serial

from wheatnav.interfaces import Actuator, ActuatorState, DriveCommand
from wheatnav.motor import protocol as p
from wheatnav.motor.arduino import ArduinoActuator

MOTOR_SIGNALS = ("lduty", "rduty", "steer_duty", "steer_us", "cutter")


def wait_until(fn, timeout_s=5.0, what="condition"):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        v = fn()
        if v:
            return v
        time.sleep(0.01)
    raise AssertionError(f"timed out waiting for {what}")


def raw_port(sim):
    return serial.Serial(sim.pty, 115200, timeout=0.05)


def read_frames(port, reader, seconds):
    out = []
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        out += reader.feed(port.read(512))
    return out


def request(port, reader, seq, msg_type, payload=b"", timeout_s=1.0):
    """Send one frame, return the first reply that acknowledges it."""
    port.write(p.encode_frame(seq, msg_type, payload))
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        for f in reader.feed(port.read(512)):
            m = p.decode_message(f)
            if isinstance(m, p.Telemetry) and m.ack_seq == seq:
                return m
            if isinstance(m, p.Nack) and m.seq == seq:
                return m
            if isinstance(m, p.Pong) and msg_type == p.MsgType.PING:
                return m
    raise AssertionError(f"no reply to frame seq {seq}")


def test_power_on_is_safe_and_driver_connects(sim):
    sim.wait_sim(0.3)
    st = sim.status()
    assert [st[k] for k in MOTOR_SIGNALS] == [0, 0, 0, 0, 0]
    assert st["resets"] == 0
    moved = [e for e in sim.poll_events() if e.name in MOTOR_SIGNALS and e.value != 0]
    assert moved == []
    act = ArduinoActuator(sim.pty)
    try:
        assert isinstance(act, Actuator)
        assert act.state() == ActuatorState.READY, act.last_error
        assert act.info.version == "1.0.0" and act.info.steering == "servo"
        t = act.telemetry()
        assert t.state == p.ControllerState.STOPPED
        assert t.reset_cause & 0x01  # power-on reset flag
    finally:
        act.close()


def test_command_gives_commanded_pwm_and_direction(sim):
    act = ArduinoActuator(sim.pty)
    try:
        assert act.state() != ActuatorState.NOT_CONNECTED, act.last_error
        act.send(DriveCommand(steering_deg=10.0, speed_mps=0.5, cutter_on=True))
        # 127 PWM steps at 2 per ms: settled after 64 ms of ramp
        st = sim.wait_for(lambda s: s["lduty"] > 0.49 and s["rduty"] > 0.49, what="forward PWM")
        sim.wait_sim(0.1)
        st = sim.status()
        assert st["lduty"] == pytest.approx(128 / 256, abs=1e-5)  # OCR0A = 500 * 255 // 1000 = 127
        assert st["rduty"] == pytest.approx(128 / 256, abs=1e-5)
        # the waveform on the pins (high time of PD6 / PD5 over 10 ms) agrees
        assert st["lduty_pin"] == pytest.approx(0.5, abs=0.01)
        assert st["rduty_pin"] == pytest.approx(0.5, abs=0.01)
        assert (st["ldir"], st["rdir"]) == (0, 0)
        assert st["steer_us"] == pytest.approx(1500 + 10 * 15, abs=0.5)
        assert st["cutter"] == 1
        wait_until(lambda: act.telemetry().pwm_left == 127, what="telemetry PWM")
        odo = act.odometry()
        assert odo.speed_mps == pytest.approx(127 / 255, abs=1e-9)
        assert odo.steering_deg == pytest.approx(10.0)

        sim.poll_events()
        act.send(DriveCommand(steering_deg=-20.0, speed_mps=-0.3, cutter_on=False))
        sim.wait_for(lambda s: s["ldir"] == 1 and s["lduty"] > 0.29, what="reverse PWM")
        sim.wait_sim(0.1)
        st = sim.status()
        assert st["lduty"] == pytest.approx(77 / 256, abs=1e-5)  # -300 * 255 / 1000 -> -76
        assert st["lduty_pin"] == pytest.approx(77 / 256, abs=0.01)
        assert (st["ldir"], st["rdir"]) == (1, 1)
        assert st["steer_us"] == pytest.approx(1500 - 20 * 15, abs=0.5)
        assert st["cutter"] == 0
        # the direction pin only changes after a sample with the PWM output off
        events = sim.poll_events()
        flips = [e.t_s for e in events if e.name == "ldir"]
        assert len(flips) == 1
        before = [e.value for e in events if e.name == "lduty" and e.t_s < flips[0]]
        assert before and before[-1] == 0.0, f"direction flipped under PWM {before[-1:]}"
        assert act.state() == ActuatorState.READY
    finally:
        act.close()
    sim.wait_for(lambda s: s["lduty"] == 0 and s["steer_us"] == 0, what="stop on close")


def test_silence_stops_motors_within_250ms(sim):
    port = raw_port(sim)
    reader = p.FrameReader()
    drive = p.Drive(500, 600, True).encode()
    for seq in range(1, 6):  # heartbeats every 100 ms, then silence
        port.write(p.encode_frame(seq, p.MsgType.DRIVE, drive))
        time.sleep(0.1)
    st = sim.wait_for(lambda s: s["lduty"] == 0 and s["cutter"] == 0, what="timeout stop")
    last_frame_end = st["last_rx_cycle"] / sim.freq + 11 / 115200  # last byte's stop bit
    events = sim.poll_events()
    starts = [e.t_s for e in events if e.name == "cutter" and e.value == 1]
    stops = [e.t_s for e in events if e.name == "lduty" and e.value == 0]
    assert len(starts) == 1 and len(stops) == 1, events
    silence = stops[0] - last_frame_end
    print(f"motors off {silence * 1000:.2f} ms after the end of the last DRIVE frame (simulated time)")
    assert 0.245 <= silence <= 0.250, f"motors stopped {silence * 1000:.2f} ms after the last frame"
    # all outputs stop at the same instant, steering servo pulses included
    for name in ("rduty", "steer_us", "cutter"):
        t_off = [e.t_s for e in events if e.name == name and e.value == 0]
        assert t_off and abs(t_off[0] - stops[0]) < 2e-4, name
    tel = request(port, reader, 6, p.MsgType.GET_STATUS)
    assert tel.state == p.ControllerState.STOPPED
    assert tel.flags & p.TelemetryFlag.TIMEOUT
    assert tel.timeouts == 1
    assert tel.seq_gaps == 0
    port.close()


def test_cable_cut_stops_motors_and_driver_recovers(sim):
    act = ArduinoActuator(sim.pty, reconnect_s=0.2, handshake_s=0.5)
    try:
        act.send(DriveCommand(steering_deg=0.0, speed_mps=0.8, cutter_on=True))
        sim.wait_for(lambda s: s["lduty"] > 0.7, what="driving")
        sim.cmd("unplug")
        t_cut = sim.now_s()
        st = sim.wait_for(lambda s: s["lduty"] == 0 and s["cutter"] == 0, what="timeout stop")
        assert st["cycle"] / sim.freq - t_cut <= 0.26
        wait_until(lambda: act.state() == ActuatorState.NOT_CONNECTED, what="NOT_CONNECTED")
        assert act.last_error and "\n" not in act.last_error
        sim.cmd("plug")
        # the driver reconnects by itself and resumes the latest command
        wait_until(lambda: act.state() == ActuatorState.READY, timeout_s=5, what="reconnect")
        sim.wait_for(lambda s: s["lduty"] > 0.7, what="driving again")
        assert act.connects >= 2
        assert act.telemetry().timeouts >= 1
    finally:
        act.close()


def test_corrupt_frames_rejected_and_counted(sim):
    port = raw_port(sim)
    reader = p.FrameReader()
    rng = random.Random(6)
    good = p.encode_frame(1, p.MsgType.DRIVE, p.Drive(1000, 900, True).encode())
    n_crc = 0
    for i in range(20):  # one flipped bit in SEQ..CRC keeps the frame length: CRC error
        bad = bytearray(p.encode_frame(10 + i, p.MsgType.DRIVE, p.Drive(1000, 900, True).encode()))
        bad[rng.randrange(3, len(bad))] ^= 1 << rng.randrange(8)
        port.write(bytes(bad))
        n_crc += 1
        time.sleep(0.003)
    port.write(b"\xa5\x5a\x40")  # length 64 > 32: bad frame
    time.sleep(0.02)
    port.write(p.encode_frame(40, 0x7F))  # well framed, unknown type -> NACK
    port.write(p.encode_frame(41, p.MsgType.DRIVE, b"\x00\x01"))  # DRIVE with 2-byte payload -> NACK
    port.write(good[:7])  # truncated: the parser drops it after a 10 ms gap
    time.sleep(0.05)
    frames = read_frames(port, reader, 0.3)
    nacks = [p.decode_message(f) for f in frames if f.type == p.MsgType.NACK]
    assert [(n.seq, n.reason) for n in nacks] == [(40, p.NackReason.UNKNOWN_TYPE), (41, p.NackReason.BAD_LENGTH)]
    tel = request(port, reader, 42, p.MsgType.GET_STATUS)
    assert tel.crc_errors == n_crc
    assert tel.bad_frames == 4  # length, unknown type, bad payload length, truncated
    assert tel.frames_ok == 1  # only the GET_STATUS
    assert tel.state == p.ControllerState.STOPPED
    moved = [e for e in sim.poll_events() if e.name in MOTOR_SIGNALS and e.value != 0]
    assert moved == [], "a corrupt frame moved a motor"
    # the link still works afterwards
    tel = request(port, reader, 43, p.MsgType.DRIVE, p.Drive(0, 1000, False).encode())
    assert tel.state == p.ControllerState.RUNNING
    sim.wait_for(lambda s: s["lduty"] == 1.0, what="full PWM")
    port.close()


def test_estop_latched_until_reset(sim):
    act = ArduinoActuator(sim.pty)
    try:
        cmd = DriveCommand(steering_deg=5.0, speed_mps=1.0, cutter_on=True)
        act.send(cmd)
        sim.wait_for(lambda s: s["lduty"] == 1.0, what="driving")
        t_press = float(sim.cmd("estop 1").split("cycle=")[1]) / sim.freq
        st = sim.wait_for(lambda s: s["lduty"] == 0, what="e-stop")
        stops = [e.t_s for e in sim.poll_events() if e.name == "lduty" and e.value == 0]
        print(f"e-stop: outputs off {(stops[-1] - t_press) * 1000:.2f} ms after the input went high")
        assert stops[-1] - t_press <= 0.0012  # next 1 ms tick
        assert st["cutter"] == 0 and st["steer_us"] == 0
        wait_until(lambda: act.state() == ActuatorState.ESTOP, what="ESTOP state")
        # released but latched: the heartbeat keeps sending the drive command, nothing moves
        sim.cmd("estop 0")
        sim.wait_sim(0.5)
        assert act.state() == ActuatorState.ESTOP
        assert [e for e in sim.poll_events() if e.name in MOTOR_SIGNALS and e.value != 0] == []
        # reset while pressed is refused
        sim.cmd("estop 1")
        sim.wait_sim(0.01)
        reply = act.estop_reset()
        assert isinstance(reply, p.Nack) and reply.reason == p.NackReason.ESTOP_ACTIVE
        assert act.state() == ActuatorState.ESTOP
        sim.cmd("estop 0")
        reply = act.estop_reset()
        assert isinstance(reply, p.Telemetry) and reply.state == p.ControllerState.STOPPED
        assert sim.status()["lduty"] == 0  # a reset alone never restarts the motors
        act.send(cmd)
        sim.wait_for(lambda s: s["lduty"] == 1.0, what="driving after reset")
        # a software e-stop latches the same way
        act.estop()
        sim.wait_for(lambda s: s["lduty"] == 0, what="software e-stop")
        wait_until(lambda: act.state() == ActuatorState.ESTOP, what="ESTOP state")
        assert act.telemetry().flags & p.TelemetryFlag.SW_ESTOP
    finally:
        act.close()


def test_random_bytes_never_move_a_motor_nor_reset(sim):
    rng = random.Random(2026)
    seconds = 3.0
    rate = 115200 / 11  # what the emulated UART accepts per second
    # uniform noise rarely holds the sync pair (1 in 65536): also plant many sync pairs
    # followed by random headers and payloads so the parser really starts frames
    noise = bytearray()
    while len(noise) < int(seconds * rate):
        if rng.random() < 0.3:
            noise += p.SYNC + bytes([rng.choice((rng.randrange(256), rng.randrange(33)))])
        noise += bytes(rng.getrandbits(8) for _ in range(rng.randrange(1, 60)))
    noise = bytes(noise[: int(seconds * rate)])
    check = p.FrameReader()
    hidden = [f for f in check.feed(noise) if f.type < 0x80]
    assert hidden == [], "the noise happens to contain a valid command: pick another seed"
    port = raw_port(sim)
    t0 = sim.now_s()
    chunk = int(rate * 0.05)
    for i in range(0, len(noise), chunk):
        port.write(noise[i : i + chunk])
        time.sleep(0.05)
    sim.wait_for(lambda s: s["rx_bytes"] >= len(noise), timeout_s=20, what="all noise delivered")
    assert sim.now_s() - t0 >= seconds * 0.95
    st = sim.status()
    assert st["resets"] == 0 and st["crashed"] == 0
    moved = [e for e in sim.poll_events() if e.name in MOTOR_SIGNALS and e.value != 0]
    assert moved == [], moved[:5]
    reader = p.FrameReader()
    port.reset_input_buffer()
    tel = request(port, reader, 1, p.MsgType.GET_STATUS)
    assert tel.crc_errors + tel.bad_frames > 100
    assert tel.uptime_ms >= seconds * 1000 * 0.95  # no reboot in between
    assert tel.state == p.ControllerState.STOPPED and tel.pwm_left == 0
    pong = request(port, reader, 2, p.MsgType.PING)
    assert isinstance(pong, p.Pong)
    port.close()


def test_watchdog_resets_a_locked_up_loop_into_the_safe_state(sim):
    port = raw_port(sim)
    reader = p.FrameReader()
    request(port, reader, 1, p.MsgType.DRIVE, p.Drive(0, 1000, True).encode())
    sim.wait_for(lambda s: s["lduty"] == 1.0, what="driving")
    request(port, reader, 2, p.MsgType.DRIVE, p.Drive(0, 1000, True).encode())  # heartbeat
    sim.poll_events()
    # jump into avr-libc's `cli; rjmp .`: interrupts off, main loop gone, PWM still running
    t_hang = float(sim.cmd(f"jump {sim.symbol('_exit')}").split("cycle=")[1]) / sim.freq
    st = sim.wait_for(lambda s: s["resets"] == 1, what="watchdog reset")
    events = sim.poll_events()
    reset_t = [e.t_s for e in events if e.name == "reset"][0]
    off_t = [e.t_s for e in events if e.name == "lduty" and e.value == 0][0]
    print(f"watchdog reset {(reset_t - t_hang) * 1000:.2f} ms after the lock-up")
    assert 0.060 <= reset_t - t_hang <= 0.070  # WDTO_60MS = 64 ms
    assert off_t - reset_t < 2e-4
    assert st["lduty"] == 0 and st["cutter"] == 0
    tel = request(port, reader, 3, p.MsgType.GET_STATUS)
    assert tel.reset_cause & 0x08  # WDRF
    assert tel.state == p.ControllerState.STOPPED and tel.pwm_left == 0
    port.close()


def test_driver_notices_a_controller_reboot(sim):
    act = ArduinoActuator(sim.pty)
    try:
        act.send(DriveCommand(steering_deg=0.0, speed_mps=0.5))
        sim.wait_for(lambda s: s["lduty"] > 0.45, what="driving")
        sim.wait_sim(1.1)  # the reboot test needs uptime > 1 s before
        sim.cmd(f"jump {sim.symbol('_exit')}")
        wait_until(lambda: act.reboots == 1, what="reboot noticed")
        assert act.telemetry().reset_cause & 0x08
        # the link survives and the heartbeat drives again
        sim.wait_for(lambda s: s["lduty"] > 0.45 and s["resets"] == 1, what="driving after the reboot")
        assert act.state() == ActuatorState.READY
    finally:
        act.close()


def test_dc_steering_follows_the_command_under_position_control(sim_dc):
    sim = sim_dc
    act = ArduinoActuator(sim.pty)
    try:
        assert act.info.steering == "dc"
        t = act.telemetry()  # boots into STOPPED, not a potentiometer FAULT
        assert t.state == p.ControllerState.STOPPED and not t.flags & p.TelemetryFlag.POT_FAULT
        assert abs(t.pot_adc - 2500 * 1023 / 5000) <= 1 and abs(t.steer_meas_cdeg) <= 10
        for target in (15.0, -20.0, 0.0):
            act.send(DriveCommand(steering_deg=target, speed_mps=0.0, cutter_on=False))
            sim.wait_sim(1.2)  # 35 deg at 60 deg/s takes ~0.6 s
            st = sim.status()
            assert st["angle"] == pytest.approx(target, abs=0.6)  # deadband 0.5 deg
            wait_until(lambda t=target: abs(act.odometry().steering_deg - t) < 0.7, what="measured angle")
        assert act.state() == ActuatorState.READY
        # a broken potentiometer wire: fault, all motors off, latched until reset
        act.send(DriveCommand(steering_deg=10.0, speed_mps=0.5))
        sim.wait_for(lambda s: s["lduty"] > 0.45, what="driving")
        sim.cmd("pot 0")
        sim.wait_for(lambda s: s["lduty"] == 0 and s["steer_duty"] == 0, what="fault stop")
        wait_until(lambda: act.state() == ActuatorState.FAULT, what="FAULT")
        assert act.telemetry().flags & p.TelemetryFlag.POT_FAULT
        sim.cmd("plant 1 10")
        reply = act.estop_reset()
        assert isinstance(reply, p.Telemetry) and reply.state == p.ControllerState.STOPPED
        # a jammed steering (the angle stays put): fault after 3 s of > 3 deg error
        sim.cmd("pot 2500")
        t0 = sim.now_s()
        act.send(DriveCommand(steering_deg=12.0, speed_mps=0.3))
        st = sim.wait_for(lambda s: s["lduty"] == 0 and s["cycle"] / sim.freq - t0 > 1, timeout_s=10, what="stall fault")
        assert 3.0 <= st["cycle"] / sim.freq - t0 <= 3.3
        wait_until(lambda: act.state() == ActuatorState.FAULT, what="FAULT")
        assert act.telemetry().flags & p.TelemetryFlag.STALL_FAULT
    finally:
        act.close()


@pytest.mark.parametrize(
    ("prefix", "crc_errors", "bad_frames"),
    [
        (b"\xa5\x5a\x03", 1, 0),  # fake header: the real frame's first bytes end a bogus frame
        (b"\xa5\x5a\x20\x33", 0, 1),  # fake header wants 39 bytes: dropped after the 10 ms gap
        (b"\xa5\x5a\x40", 0, 1),  # impossible length
    ],
)
def test_frame_right_after_a_fake_header_is_still_obeyed(sim, prefix, crc_errors, bad_frames):
    port = raw_port(sim)
    reader = p.FrameReader()
    port.write(prefix + p.encode_frame(1, p.MsgType.DRIVE, p.Drive(0, 1000, True).encode()))
    sim.wait_for(lambda s: s["cutter"] == 1, timeout_s=5, what="the hidden DRIVE")
    tel = request(port, reader, 2, p.MsgType.GET_STATUS)
    assert (tel.frames_ok, tel.crc_errors, tel.bad_frames) == (2, crc_errors, bad_frames)
    assert tel.state == p.ControllerState.RUNNING
    port.close()


def test_a_flood_of_send_calls_is_rate_limited_and_the_latest_wins(sim):
    act = ArduinoActuator(sim.pty)
    try:
        t0 = time.monotonic()
        n = 0
        while time.monotonic() - t0 < 1.0:
            act.send(DriveCommand(steering_deg=0.0, speed_mps=0.2 + 0.1 * (n % 2)))
            n += 1
        act.send(DriveCommand(steering_deg=5.0, speed_mps=0.6))
        sim.wait_for(lambda s: abs(s["lduty"] - 154 / 256) < 1e-5, what="latest command")  # 600 -> 153
        tel = act.request_status()
        assert n > 1000
        assert 10 <= tel.frames_ok <= 1.2 / 0.02 + 5  # <= 50 commands/s (+ handshake, request)
        assert (tel.crc_errors, tel.bad_frames, tel.rx_overruns) == (0, 0, 0)
        assert tel.steer_target_cdeg == 500
    finally:
        act.close()


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_firmware_parser_agrees_with_the_host_parser(sim, seed):
    """Differential check: a stream of good, corrupt and truncated frames and sync-rich junk,
    fed back to back in simulated time; the firmware must find exactly the frames, CRC errors
    and impossible lengths that the host reference parser finds."""
    rng = random.Random(seed)
    stream = bytearray()
    while len(stream) < 2500:
        kind = rng.random()
        frame = bytearray(p.encode_frame(rng.randrange(256), rng.choice((p.MsgType.PING, p.MsgType.GET_STATUS))))
        if kind < 0.35:
            stream += frame
        elif kind < 0.55:
            frame[rng.randrange(2, len(frame))] ^= 1 << rng.randrange(8)
            stream += frame
        elif kind < 0.7:
            stream += frame[: rng.randrange(1, len(frame))]
        else:
            stream += p.SYNC[: rng.randrange(1, 3)] + bytes(rng.getrandbits(8) for _ in range(rng.randrange(0, 12)))
    stream += bytes(45)  # flush: any frame still open completes (and fails) before the end
    ref = p.FrameReader()
    found = ref.feed(bytes(stream))
    assert ref.pending == 0
    good = [f for f in found if f.type in (p.MsgType.PING, p.MsgType.GET_STATUS) and not f.payload]
    assert len(good) == len(found) > 20 and ref.stats.crc_errors > 20

    port = raw_port(sim)
    reader = p.FrameReader()
    for i in range(0, len(stream), 1500):
        assert sim.cmd("inject " + stream[i : i + 1500].hex()).startswith("ok queued=")
    sim.wait_for(lambda s: s["rx_bytes"] >= len(stream), what="stream delivered")
    port.reset_input_buffer()
    tel = request(port, reader, 0x55, p.MsgType.GET_STATUS)
    assert tel.frames_ok == len(good) + 1
    assert tel.crc_errors == ref.stats.crc_errors
    assert tel.bad_frames == ref.stats.length_errors
    assert tel.rx_overruns == 0
    port.close()


@pytest.mark.parametrize("bad", [DriveCommand(steering_deg=float("nan"), speed_mps=float("nan")),
                                 DriveCommand(steering_deg=0.0, speed_mps=float("inf")),
                                 DriveCommand(steering_deg=float("-inf"), speed_mps=0.3)])
def test_a_non_finite_command_stops_the_motors(sim, bad):
    # clamped to the limits, NaN became full speed and full lock (min(vmax, nan) is vmax)
    act = ArduinoActuator(sim.pty)
    try:
        act.send(DriveCommand(steering_deg=10.0, speed_mps=0.5, cutter_on=True))
        sim.wait_for(lambda s: s["lduty"] > 0.49 and s["cutter"] == 1, what="forward PWM")
        act.send(bad)
        sim.wait_for(lambda s: s["lduty"] == 0 and s["rduty"] == 0 and s["cutter"] == 0, what="stop")
        sim.wait_sim(0.2)
        st = sim.status()
        assert (st["lduty"], st["rduty"], st["cutter"]) == (0, 0, 0)
        assert wait_until(lambda: act.telemetry().state == p.ControllerState.STOPPED, what="STOPPED")
    finally:
        act.close()
