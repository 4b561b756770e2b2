"""``wheatnav run``: the same navigator on the real robot (phone camera, GPS, motor controller).

    wheatnav run --camera 0 --controller arduino:/dev/ttyUSB0 --field 20x12 [--gps gpsd:// --origin LAT,LON]
                 [--gyro tcp://PHONE:PORT]

The camera is read with OpenCV (`cv2.VideoCapture`: a device number or a stream URL such as a
phone's ``http://.../video``), frames go through `wheatnav.vision.observe`, the navigator
(`wheatnav.nav`) produces drive commands for `wheatnav.motor.open_actuator`. GPS
(`wheatnav.gps.open_source`, optional) feeds the geofence: positions are converted to field
metres with the field's lower-left corner ``--origin`` (field x axis east, y north). Camera
intrinsics/mount and the platform come from a scenario file's [camera] and [vehicle] sections
(``--scenario``, default: the packaged defaults). Ctrl-C stops the motors.

The camera is read in a background thread (a stalled USB or phone camera blocks
``VideoCapture.read`` for seconds); each frame's content digest (`wheatnav.camera.digest`) goes
to the navigator, which stops on no new frame for ``safety.camera_timeout_s`` or on
``safety.frozen_frames`` identical frames (docs/navigation.md, "Faults").

``--gyro`` (optional) reads the phone's gyroscope (`wheatnav.imu.open_yaw_source`: a GnssLogger
log replayed at its own timing, or ``tcp://HOST:PORT`` / ``tcp://:PORT`` for a live stream of
GnssLogger-format sensor lines): the turn rate about the vertical, with the bias learnt while
the wheels stand still (docs/imu.md). It goes to the navigator as ``yaw_rate=``, which then
integrates its heading from the yaw rate ([gyro] in the nav config; docs/navigation.md, "Phone
gyroscope"). Without it the heading comes from the wheels and the steering angle. A program
may pass any other `wheatnav.interfaces.YawRateSource` to `cmd_run` (``yaw_source``).
"""

from __future__ import annotations

import math
import sys
import threading
import time
from pathlib import Path


def _parse_field(text: str) -> tuple[float, float]:
    try:
        a, b = (float(v) for v in text.lower().split("x"))
    except ValueError:
        raise ValueError(f"--field {text!r}: expected LENGTHxWIDTH in metres, e.g. 20x12") from None
    if not (math.isfinite(a) and math.isfinite(b)) or a <= 0 or b <= 0:
        raise ValueError(f"--field {text!r}: both sides must be finite and > 0 m")
    return a, b


def _check_numbers(args) -> None:
    """One line for a bad number flag, before any device is opened (``--fps 0`` divided by zero
    with the camera thread running)."""
    if not (math.isfinite(args.fps) and 0.0 < args.fps <= 120.0):
        raise ValueError(f"--fps {args.fps:g}: must be in (0, 120] frames per second")
    if not (math.isfinite(args.max_time) and args.max_time >= 0.0):
        raise ValueError(f"--max-time {args.max_time:g}: must be >= 0 s (0: no limit)")
    if not math.isfinite(args.gap):
        raise ValueError(f"--gap {args.gap:g}: must be a finite number of metres")


class _GpsThread(threading.Thread):
    """Reads a GPS source in the background; keeps the latest fix in field metres."""

    def __init__(self, spec: str, origin) -> None:
        super().__init__(daemon=True)
        from wheatnav.gps import open_source

        self.source = open_source(spec)
        self.origin = origin
        self.latest: tuple[float, float, float] | None = None  # (t, x, y)
        self.error: str | None = None

    def run(self) -> None:
        from wheatnav.field.enu import geodetic_to_enu
        from wheatnav.gps import Fix

        try:
            for st in self.source.states():
                if isinstance(st, Fix):
                    e, n, _u = geodetic_to_enu(st.lat_deg, st.lon_deg, st.alt_m or 0.0, self.origin)
                    self.latest = (time.monotonic(), float(e), float(n))
        except (OSError, ValueError) as exc:
            self.error = str(exc)

    def take(self) -> tuple[float, float] | None:
        """The newest fix once (None when there is no new one)."""
        v = self.latest
        self.latest = None
        return None if v is None else (v[1], v[2])


class _CameraThread(threading.Thread):
    """Reads an OpenCV capture in the background; keeps the newest frame with its capture
    time (``time.monotonic()``) and content digest. A failed read is no frame (the navigator
    judges staleness by time); ``failed_reads`` counts them."""

    def __init__(self, cap) -> None:
        super().__init__(daemon=True)
        self.cap = cap
        self._lock = threading.Lock()
        self._latest = None
        self._quit = threading.Event()
        self.failed_reads = 0
        self.frames = 0

    def run(self) -> None:
        from wheatnav.camera.digest import frame_digest

        while not self._quit.is_set():
            ok, image = self.cap.read()
            t = time.monotonic()
            if not ok or image is None or image.ndim < 2 or image.size == 0:
                self.failed_reads += 1
                time.sleep(0.02)  # a closed stream fails at once: do not spin
                continue
            item = (t, image, frame_digest(image))
            with self._lock:
                self._latest = item
                self.frames += 1

    def take(self):
        """The newest frame once, as (t_monotonic_s, image, digest), or None when none is new."""
        with self._lock:
            v, self._latest = self._latest, None
        return v

    def stop(self, timeout_s: float = 1.0) -> bool:
        """Ask the thread to end; returns whether it did (a read may block longer)."""
        self._quit.set()
        self.join(timeout_s)
        return not self.is_alive()


STILL_MPS = 0.05
"""Standing still, for the gyro's zero-rate bias update: the last command asked for no motion
and the measured speed is below this, m/s. (A GPS ground speed, as MAVLink rovers report,
is rarely exactly 0 at rest; the command guards against a slow start read as standing.)"""


GYRO_MIN_FPS = 2.0
"""Below this loop rate the navigator sees every gyro read as a gap (> 0.5 s apart)."""


class _Gyro:
    """The phone gyroscope for the run loop: a `YawRateSource` with the standstill bias removed.

    ``clock`` is the run's clock (seconds since its start), so samples share the odometry's
    and frames' time scale.
    """

    def __init__(self, spec: str, clock) -> None:
        from wheatnav.imu.sources import ZeroRateSource, open_yaw_source

        self.source = ZeroRateSource(open_yaw_source(spec, clock=clock))
        self.samples = 0

    def read(self, odometry, commanded_still: bool = True):
        """The newest yaw-rate sample (None when none is new). The platform stands still when
        ``commanded_still`` (the last command was a stop or speed 0) and ``odometry`` measures
        under `STILL_MPS`."""
        self.source.set_stationary(commanded_still and odometry is not None
                                   and abs(odometry.speed_mps) < STILL_MPS)
        s = self.source.read()
        if s is not None:
            self.samples += 1
        return s

    def summary(self) -> str:
        inner = self.source.inner
        link = getattr(inner, "link", None)
        bias = self.source.bias
        text = f"gyro {self.source.name}: {self.samples} samples, bias {bias.bias_dps:+.3f} deg/s " \
               f"from {bias.updates} standstills"
        if link is not None:
            text += f", link {link.value}" + (f" ({inner.error})" if inner.error else "")
        rejected = inner.stats.rejected_total
        return text + (f", {rejected} bad lines skipped" if rejected else "")

    def close(self) -> None:
        self.source.close()


def cmd_run(args, yaw_source=None) -> int:
    """Drive the robot until DONE, STOPPED, ``--max-time`` or Ctrl-C.

    Parameters
    ----------
    args : argparse.Namespace
        The ``wheatnav run`` options.
    yaw_source : wheatnav.interfaces.YawRateSource, optional
        A phone gyroscope to use instead of ``--gyro``'s; `read` is called once per step and its
        sample (the mean yaw rate since the previous one, stamped on this run's clock) goes to
        `Navigator.step` as ``yaw_rate``. None: ``--gyro``'s source, or no gyroscope.
    """
    import cv2

    from wheatnav.motor import open_actuator
    from wheatnav.nav.config import load_nav_config
    from wheatnav.nav.navigator import Navigator, NavState
    from wheatnav.nav.planner import RectSpiralPlanner
    from wheatnav.sim.harness import vehicle_params_from_scenario
    from wheatnav.sim.scenario import load_scenario
    from wheatnav.vision import load_profile, observe

    L, W = _parse_field(args.field)
    _check_numbers(args)
    scn = load_scenario(args.scenario)
    vp = vehicle_params_from_scenario(scn)
    cfg = load_nav_config(args.nav_config)
    if args.steering:
        cfg = cfg.with_values({"steering.controller": args.steering})
    profile = load_profile(args.profile)
    planner = RectSpiralPlanner(L, W, args.gap, vp, cfg.drive.overlap_m, cfg.turn.margin_m, cfg.turn.clearance_m)
    # Before anything starts: a field whose first-lap turns cannot stay inside field + gap would
    # drive out of it at the first corner (the simulator refuses it the same way).
    problem = planner.headland_problem()
    if problem is not None:
        raise ValueError(f"--gap {args.gap:g}: {problem}")
    from wheatnav.nav.control import edge_view_problem

    problem = edge_view_problem(vp, scn.camera_model().left_m, cfg.drive.overlap_m)
    if problem is not None:
        print(f"wheatnav run: warning: {problem}", file=sys.stderr, flush=True)
    t0 = time.monotonic()
    gyro = _Gyro(args.gyro, lambda: time.monotonic() - t0) if args.gyro and yaw_source is None else None
    if gyro is not None and args.fps < GYRO_MIN_FPS:
        # Each read is the mean since the previous one; the navigator takes samples more than
        # 0.5 s apart for a gap in the gyro and falls back on the wheels.
        print(f"wheatnav run: --gyro with --fps {args.fps:g} < {GYRO_MIN_FPS:g}: reads more than 0.5 s apart "
              "count as gyro gaps, the heading comes from the wheels", file=sys.stderr)
    cam_spec = int(args.camera) if args.camera.isdigit() else args.camera
    cap = cv2.VideoCapture(cam_spec)
    if not cap.isOpened():
        raise OSError(f"camera {args.camera!r}: cannot open (no such device or stream)")
    gps = None
    if args.gps:
        if not args.origin:
            raise ValueError("--gps needs --origin LAT,LON (the field's lower-left corner)")
        from wheatnav.field.enu import Origin

        try:
            lat, lon = (float(v) for v in args.origin.split(","))
        except ValueError:
            raise ValueError(f"--origin {args.origin!r}: expected LAT,LON in degrees") from None
        gps = _GpsThread(args.gps, Origin(lat, lon, 0.0))
        gps.start()
    actuator = open_actuator(args.controller)
    camera = None
    nav = None
    cmd = None
    reader = _CameraThread(cap)
    reader.start()
    t0 = time.monotonic()
    period = 1.0 / args.fps
    try:
        while True:
            t = time.monotonic() - t0
            got = reader.take()
            frame, frame_t, digest = (None, None, None) if got is None else (got[1], got[0] - t0, got[2])
            if frame is not None and (camera is None or (camera.width, camera.height) != frame.shape[1::-1]):
                camera = scn.camera_model().scaled(frame.shape[1], frame.shape[0])
                if nav is None:
                    nav = Navigator(planner, vp, cfg, camera)
            if nav is None:
                time.sleep(0.1)
                if t > 10.0:
                    raise OSError(f"camera {args.camera!r}: no frame in 10 s")
                continue
            obs = observe(frame, camera, profile) if frame is not None else None
            odometry = actuator.odometry()
            yaw = None
            if gyro is not None:
                yaw = gyro.read(odometry, cmd is None or cmd.stop or cmd.speed_mps == 0.0)
            elif yaw_source is not None:
                yaw = yaw_source.read()
            cmd = nav.step(t, obs, frame_t if obs is not None else None, odometry, actuator.state(),
                           gps.take() if gps is not None else None, frame_digest=digest, yaw_rate=yaw)
            actuator.send(cmd)
            if nav.state in (NavState.DONE, NavState.STOPPED):
                break
            if args.max_time and t > args.max_time:
                nav.request_stop(t)
                break
            time.sleep(max(0.0, period - (time.monotonic() - t0 - t)))
    except KeyboardInterrupt:
        if nav is not None:
            nav.request_stop(time.monotonic() - t0)
        print("wheatnav run: stopped by the operator", file=sys.stderr)
    finally:
        actuator.close()
        if gyro is not None:
            gyro.close()
        if reader.stop():
            cap.release()  # (not under a read still blocked in the thread)
    if nav is not None and args.log:
        import json

        from wheatnav.atomic import write_text_atomic

        log = {"transitions": nav.log.transitions, "end_of_field": nav.log.eof_events, "turns": nav.log.turns}
        write_text_atomic(Path(args.log), json.dumps(log, indent=1, default=str) + "\n")
    if reader.failed_reads:
        print(f"wheatnav run: {reader.failed_reads} failed camera reads", file=sys.stderr)
    if gyro is not None:
        print(f"wheatnav run: {gyro.summary()}", file=sys.stderr)
    state = nav.state.value if nav is not None else "no frames"
    print(f"wheatnav run: {state}" + (f" ({nav.stop_reason})" if nav is not None and nav.stop_reason else ""))
    return 0 if nav is not None and nav.state is NavState.DONE else 1


def register(sub) -> None:
    p = sub.add_parser("run", help="drive the real robot (camera + GPS + motor controller)",
                       description=__doc__.split("\n\n", 1)[1] if __doc__ else None)
    p.add_argument("--camera", required=True, metavar="N|URL", help="camera device number or stream URL")
    p.add_argument("--controller", required=True, metavar="SPEC",
                   help="motor controller, e.g. arduino:/dev/ttyUSB0 or mavlink:udpout:127.0.0.1:14550")
    p.add_argument("--field", required=True, metavar="LxW", help="field size in metres, e.g. 20x12")
    p.add_argument("--gap", type=float, default=2.0,
                   help="free strip (path, bund) between the field and its neighbours, metres (default 2); "
                        "the first lap turns in it")
    p.add_argument("--gps", metavar="SOURCE", help="GPS source (file, -, tcp://, udp://, gpsd://, serial)")
    p.add_argument("--origin", metavar="LAT,LON", help="geodetic position of the field's lower-left corner")
    p.add_argument("--gyro", metavar="SOURCE",
                   help="phone gyroscope: GnssLogger log file, tcp://HOST:PORT or tcp://:PORT (docs/imu.md)")
    p.add_argument("--scenario", metavar="FILE", help="camera and vehicle keys (default: packaged)")
    p.add_argument("--nav-config", metavar="FILE", help="navigation config TOML (default: packaged)")
    p.add_argument("--steering", choices=("edge", "centroid"), help="steering controller (default: config)")
    p.add_argument("--profile", metavar="NAME|FILE", help="vision profile (default: packaged)")
    p.add_argument("--fps", type=float, default=5.0, help="frames per second processed (default 5)")
    p.add_argument("--max-time", type=float, default=0.0, help="stop after this many seconds (0: no limit)")
    p.add_argument("--log", metavar="FILE", help="write the navigator's events as JSON")
    p.set_defaults(func=cmd_run)
