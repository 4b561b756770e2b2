"""wheatnav.gps: GPS input from any source, NMEA 0183 decoding, fixes, fusion with odometry.

Main names: `open_source` (file, ``-``, serial, ``tcp://``, ``udp://``, ``gpsd://``),
`Fix`, `NoFix`, `NoFixReason`, `FixMonitor` (stale detection), `NmeaStream`,
`EpochAssembler`, and the parser in `wheatnav.gps.nmea`; `wheatnav.gps.fusion` holds the
GPS + odometry filter.
"""

from wheatnav.gps.assembler import EpochAssembler
from wheatnav.gps.fix import Fix, FixMonitor, NoFix, NoFixReason, PositionState, iso_time
from wheatnav.gps.nmea import ChecksumError, FieldError, FormatError, NmeaError
from wheatnav.gps.reader import NmeaReader, NmeaStream, ReaderStats, read_nmea_bytes
from wheatnav.gps.sources import GpsdSource, NmeaSource, open_source

__all__ = [
    "ChecksumError", "EpochAssembler", "FieldError", "Fix", "FixMonitor", "FormatError", "GpsdSource",
    "NmeaError", "NmeaReader", "NmeaSource", "NmeaStream", "NoFix", "NoFixReason", "PositionState",
    "ReaderStats", "iso_time", "open_source", "read_nmea_bytes",
]
