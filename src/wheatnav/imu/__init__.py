"""wheatnav.imu: the phone's gyroscope as the navigator's turn-rate sensor.

`wheatnav.imu.gnsslogger` parses Android GnssLogger sensor lines (``Gyro``, ``UncalGyro``,
``Accel``, ``UncalAccel``, ``Mag``, ``UncalMag``, ``OrientationDeg``); `wheatnav.imu.yaw`
turns a phone's 3-axis rate, at any mounting, into the turn rate about the vertical;
`wheatnav.imu.bias` removes the gyro bias at standstills; `wheatnav.imu.sources` gives
`wheatnav.interfaces.YawRateSource` implementations (a log replay, a live TCP stream) and
`open_yaw_source`. Docs: docs/imu.md.
"""

from wheatnav.imu.bias import BiasParams, ZeroRateBias
from wheatnav.imu.gnsslogger import (
    FieldCountError,
    NonFiniteError,
    OrientationSample,
    SensorFieldError,
    SensorFormatError,
    SensorLogError,
    SensorLogReader,
    SensorLogStats,
    SensorSample,
    format_line,
    parse_line,
    read_sensor_bytes,
)
from wheatnav.imu.sources import (
    LinkState,
    LogYawRateSource,
    TcpYawRateSource,
    ZeroRateSource,
    open_yaw_source,
)
from wheatnav.imu.yaw import (
    GravityEstimator,
    YawParams,
    YawRateEstimator,
    vertical_rate_dps,
    yaw_rates,
)

__all__ = [
    "BiasParams", "FieldCountError", "GravityEstimator", "LinkState", "LogYawRateSource", "NonFiniteError",
    "OrientationSample", "SensorFieldError", "SensorFormatError", "SensorLogError", "SensorLogReader",
    "SensorLogStats", "SensorSample", "TcpYawRateSource", "YawParams", "YawRateEstimator", "ZeroRateBias",
    "ZeroRateSource", "format_line", "open_yaw_source", "parse_line", "read_sensor_bytes",
    "vertical_rate_dps", "yaw_rates",
]
