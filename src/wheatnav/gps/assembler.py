"""Combine NMEA sentences of one receiver cycle (epoch) into one position state.

An epoch is the run of sentences that share one UTC time of day (GGA, RMC, GLL, GNS,
ZDA carry it; GSA and VTG do not and join the epoch they arrive in; GST joins the
epoch of the same time).

When a state is reported follows gpsd's end-of-cycle detector: the last timed sentence
type seen before the time changes is learnt as a cycle ender, and from then on the
epoch is reported as soon as that sentence arrives (no waiting for the next epoch).
GLL is, as in gpsd's sentence table, a cycle-continuation sentence: a GLL that opens
a new cycle (a receiver that stamps GLL with the next second) does not make the
sentence before it an ender, so the report for that second stays the GLL's.
Until an ender is known -- and for an epoch whose later sentences correct its time,
position or mode -- the state is reported when the epoch closes: a sentence with a new
time, or `flush` (end of a file, or an idle link).

The fix mode follows gpsd's NMEA driver, applied sentence by sentence in arrival order
within the epoch:

* RMC/GLL status ``A`` give 3D when an altitude is known (this cycle's, or the previous
  cycle's for the sentence that opens a cycle: gpsd clears its fix only after it) or
  the last GGA/GSA used more than 3 satellites; otherwise 2D (RMC: 3D after a 3D
  cycle; GLL: keeps a 3D held with an altitude); status ``V`` (or FAA mode ``N``) is no
  fix;
* GGA quality 0 means no fix; a GGA with quality > 0 gives 2D, 3D when it has an
  altitude and at least 4 satellites, no fix with fewer than 3; a GGA whose time equals
  the previous GGA's is a receiver that lost lock but repeats itself: no fix, and the
  GSA that follows it is not trusted (gpsd's "latch");
* GSA sets the mode from its fix-type field;
* no 2D (RMC, GLL, GGA, GSA) lowers a 3D once an altitude has been seen (gpsd's "don't
  downgrade"; Garmin and SiRF send "GSA 2" with a GGA altitude).
"""

from __future__ import annotations

import datetime as dt
from dataclasses import dataclass, field

from wheatnav.gps import nmea
from wheatnav.gps.fix import Fix, NoFix, NoFixReason, PositionState

_KNOTS_TO_MPS = 1852.0 / 3600.0
# gpsd's range errors for its HDOP-based eph (metres, 1 sigma), so that our eph is
# comparable with gpsd's TPV eph when no GST is given.
_GPSD_H_UERE = {False: 15.0 / 1.5811, True: 3.75 / 1.5811}
_CYCLE_CONTINUE = frozenset({"GLL"})
_RMC_FAA_QUALITY = {"A": 1, "D": 2, "P": 3, "R": 4, "F": 5, "E": 6, "M": 7, "S": 8}


@dataclass
class _Epoch:
    time_text: str = ""
    time_s: float | None = None
    date: dt.date | None = None
    lat: float | None = None
    lon: float | None = None
    alt: float | None = None
    geoid_sep: float | None = None
    mode: int = 1
    quality: int | None = None
    faa_quality: int | None = None
    no_fix_reason: NoFixReason = NoFixReason.NO_FIX
    satellites: int | None = None
    gsa_prns: set = field(default_factory=set)
    hdop: float | None = None
    pdop: float | None = None
    vdop: float | None = None
    speed_knots: float | None = None
    track: float | None = None
    gst: nmea.GST | None = None
    sentences: int = 0
    timed: int = 0  # timed sentences so far (the first one opened the cycle)
    reported: object = None  # state already reported at a cycle end
    report_open: bool = False  # after a cycle ender, until the next timed sentence
    when: object = None
    jump: float | None = None


def _completes(reported: PositionState, state: PositionState) -> bool:
    return (reported.time is None and state.time is not None) or (not reported.has_fix and state.has_fix)


def _essentials(state: PositionState) -> tuple:
    return (type(state), state.time, state.mode, getattr(state, "lat_deg", None), getattr(state, "lon_deg", None))


@dataclass
class AssemblerStats:
    """Counts over the life of an assembler."""

    epochs: int = 0
    fixes: int = 0
    no_fixes: int = 0
    time_jumps: int = 0
    dateless_epochs: int = 0


class EpochAssembler:
    """Turns decoded NMEA records into one `Fix`/`NoFix` per receiver epoch.

    Parameters
    ----------
    max_gap_s : float
        A forward jump of the epoch time larger than this (seconds) is flagged as a time
        jump on the fix (``time_jump_s``); any backward step is one too.
    """

    def __init__(self, max_gap_s: float = 30.0, report_at_cycle_end: bool = True):
        self.max_gap_s = float(max_gap_s)
        self.report_at_cycle_end = report_at_cycle_end
        # gpsd's end-of-cycle detector: the last timed sentence type before the time
        # changes ends a cycle; once learnt, the state is reported when it arrives.
        self._enders: set[str] = set()
        self._lasttag = ""
        self.stats = AssemblerStats()
        self._epoch: _Epoch | None = None
        self._date: dt.date | None = None
        self._date_time_s: float | None = None  # time of day when _date was learnt
        self._last_gga_time = ""
        self._latch = False
        self._last_time: dt.datetime | None = None
        self._pending_gst: nmea.GST | None = None
        # Like gpsd, the fix mode carries over from one cycle to the next: a GLL-only
        # cycle after a 3D cycle stays 3D until something lowers it.
        self._mode = 1
        # gpsd's memory used by its mode rules: did the previous cycle give an altitude
        # (its oldfix/lastfix), and how many satellites the last GSA used.
        self._prev_alt = False
        self._sats_used = 0

    # ------------------------------------------------------------------ feeding

    def feed(self, record: nmea.Record, talker: str = "GP") -> list[PositionState]:
        """Add one decoded record; returns the states of the epochs it closed (0 or 1)."""
        out: list[PositionState] = []
        time_text = getattr(record, "time_text", "")
        if isinstance(record, nmea.GST):
            self._feed_gst(record)
            return out
        kind = type(record).__name__
        if time_text:
            if self._epoch is not None and self._epoch.time_text and time_text != self._epoch.time_text:
                # gpsd flags GLL as a cycle-continuation sentence: a GLL that opens a new
                # cycle does not make the sentence before it a cycle ender.
                if self._lasttag and kind not in _CYCLE_CONTINUE:
                    self._enders.add(self._lasttag)
                out.extend(self.flush())
            if self._epoch is None:
                self._epoch = _Epoch(mode=self._mode)
            if not self._epoch.time_text:
                self._epoch.time_text = time_text
                self._epoch.time_s = record.time_s
        elif self._epoch is None:
            self._epoch = _Epoch(mode=self._mode)
        ep = self._epoch
        ep.sentences += 1
        if time_text:
            ep.timed += 1
        if isinstance(record, nmea.GGA):
            self._apply_gga(ep, record)
        elif isinstance(record, nmea.RMC):
            self._apply_rmc(ep, record)
        elif isinstance(record, nmea.GSA):
            self._apply_gsa(ep, record, talker)
        elif isinstance(record, nmea.GLL):
            self._apply_status_position(ep, record.status, record.faa_mode, record.lat_deg,
                                        record.lon_deg, "GLL")
        elif isinstance(record, nmea.GNS):
            self._apply_gns(ep, record)
        elif isinstance(record, nmea.VTG):
            if record.faa_mode != "N":
                if record.speed_knots is not None:
                    ep.speed_knots = record.speed_knots
                elif record.speed_kmh is not None:
                    ep.speed_knots = record.speed_kmh / 1.852
                if record.track_true_deg is not None:
                    ep.track = record.track_true_deg
        elif isinstance(record, nmea.ZDA):
            if record.date is not None:
                self._set_date(record.date, record.time_s)
                ep.date = record.date
        if time_text and kind != "ZDA":
            # gpsd: a timed sentence of a learnt ender type reports the cycle, and the
            # untimed sentences right after it (GSA, VTG) extend that report; another
            # timed sentence closes the report window.
            ep.report_open = self.report_at_cycle_end and kind in self._enders
            if ep.report_open:
                self._report(ep, out)
            self._lasttag = kind
        elif not time_text and ep.report_open:
            self._report(ep, out)
        return out

    def _report(self, ep: _Epoch, out: list) -> None:
        state = self._state(ep)
        if ep.reported is None or _essentials(state) != _essentials(ep.reported):
            out.append(state)
            ep.reported = state

    def _set_date(self, date: dt.date, time_s: float | None) -> None:
        self._date = date
        self._date_time_s = time_s

    @staticmethod
    def _set_position(ep: _Epoch, lat: float, lon: float) -> None:
        # Last position of the epoch wins, as in gpsd (sentences of a sane receiver agree).
        ep.lat, ep.lon = lat, lon

    def _alt_known(self, ep: _Epoch) -> bool:
        # gpsd tests the fix it holds: this cycle's so far, or for the sentence that opens
        # a cycle, the previous cycle's (the fix is cleared only after that sentence).
        return ep.alt is not None or (ep.timed <= 1 and self._prev_alt)

    def _set_mode(self, ep: _Epoch, mode: int) -> None:
        # gpsd's "don't downgrade": a 2D from RMC/GLL/GGA/GSA does not lower a 3D fix once
        # an altitude has been seen (Garmin, SiRF send "GSA 2" with a GGA altitude).
        if mode >= 2 and ep.mode == 3 and (self._prev_alt or ep.alt is not None):
            mode = 3
        ep.mode = mode

    def _apply_status_position(self, ep, status, faa, lat, lon, kind="RMC") -> None:
        if status == "A" and faa != "N" and lat is not None:
            self._set_position(ep, lat, lon)
            if self._alt_known(ep) or self._sats_used > 3:
                mode = 3
            elif kind == "RMC":
                mode = 3 if self._mode == 3 else 2
            elif ep.mode < 2 or not self._prev_alt:
                mode = 2
            else:
                mode = ep.mode
            self._set_mode(ep, mode)
            if faa in _RMC_FAA_QUALITY:
                ep.faa_quality = _RMC_FAA_QUALITY[faa]
        elif status in ("V", "A"):
            ep.mode = 1
            ep.no_fix_reason = NoFixReason.NO_FIX

    def _apply_rmc(self, ep: _Epoch, r: nmea.RMC) -> None:
        if r.date is not None:
            self._set_date(r.date, r.time_s)
            ep.date = r.date
        self._apply_status_position(ep, r.status, r.faa_mode, r.lat_deg, r.lon_deg)
        if r.status == "A":
            if r.speed_knots is not None:
                ep.speed_knots = r.speed_knots
            if r.track_deg is not None:
                ep.track = r.track_deg

    def _apply_gga(self, ep: _Epoch, g: nmea.GGA) -> None:
        self._latch = bool(g.time_text) and g.time_text == self._last_gga_time
        if not self._latch:
            self._last_gga_time = g.time_text
        if g.satellites is not None:
            ep.satellites = g.satellites
        if g.hdop is not None:
            ep.hdop = g.hdop
        if self._latch or g.quality == 0 or g.lat_deg is None:
            ep.mode = 1
            ep.quality = 0 if g.quality == 0 else ep.quality
            ep.no_fix_reason = NoFixReason.QUALITY_ZERO if g.quality == 0 else NoFixReason.NO_FIX
            return
        ep.quality = g.quality
        self._set_position(ep, g.lat_deg, g.lon_deg)
        # gpsd: 2D; 3D with an altitude and at least 4 satellites; fewer than 3 is no fix.
        sats = g.satellites or 0
        self._sats_used = sats
        mode = 2
        if g.alt_m is not None:
            ep.alt = g.alt_m
            if sats >= 4:
                mode = 3
        if sats < 3:
            ep.mode = 1
            ep.no_fix_reason = NoFixReason.NO_FIX
        else:
            self._set_mode(ep, mode)
        if g.geoid_sep_m is not None:
            ep.geoid_sep = g.geoid_sep_m

    def _apply_gns(self, ep: _Epoch, g: nmea.GNS) -> None:
        if g.lat_deg is None or not g.modes or set(g.modes) <= {"N"}:
            ep.mode = 1
            return
        self._set_position(ep, g.lat_deg, g.lon_deg)
        if g.satellites is not None:
            ep.satellites = g.satellites
        if g.hdop is not None:
            ep.hdop = g.hdop
        if g.alt_m is not None:
            ep.alt = g.alt_m
            ep.mode = 3
        else:
            ep.mode = max(ep.mode, 2)

    def _apply_gsa(self, ep: _Epoch, g: nmea.GSA, talker: str) -> None:
        ep.gsa_prns.update((talker, p) for p in g.prns)
        if g.pdop is not None:
            ep.pdop = g.pdop
        if g.hdop is not None:
            ep.hdop = ep.hdop if ep.hdop is not None else g.hdop
        if g.vdop is not None:
            ep.vdop = g.vdop
        if ep.gsa_prns:
            self._sats_used = len(ep.gsa_prns)
        if self._latch or g.fix_type is None or not g.complete:
            return
        self._set_mode(ep, g.fix_type)

    def _feed_gst(self, g: nmea.GST) -> None:
        ep = self._epoch
        if ep is not None and (not ep.time_text or g.time_text == ep.time_text or not g.time_text):
            ep.gst = g
        else:
            self._pending_gst = g

    # ------------------------------------------------------------------ closing

    def flush(self) -> list[PositionState]:
        """Close the open epoch; returns its state (or nothing if none is open)."""
        ep, self._epoch = self._epoch, None
        if ep is None or ep.sentences == 0:
            if ep is not None and ep.gst is not None:
                self._pending_gst = ep.gst
            return []
        if ep.gst is None and self._pending_gst is not None:
            if self._pending_gst.time_text == ep.time_text:
                ep.gst = self._pending_gst
            self._pending_gst = None
        self.stats.epochs += 1
        state = self._state(ep)
        self._mode = ep.mode
        self._prev_alt = ep.alt is not None
        if ep.when is None and ep.time_s is not None:
            self.stats.dateless_epochs += 1
        if isinstance(state, Fix):
            self.stats.fixes += 1
        else:
            self.stats.no_fixes += 1
        if ep.reported is not None and not _completes(ep.reported, state):
            # Reported at its cycle end, as gpsd does; timed sentences of the same second
            # that come after the report window (a GGA stamped with the wrong second) are
            # not reported. Only a report that lacked its time or its fix is completed.
            return []
        return [state]

    def _state(self, ep: _Epoch) -> PositionState:
        """The epoch's state as it stands now (called at a cycle end and at the close)."""
        if ep.when is None:
            # A date may still arrive later in the epoch (GGA before RMC): until the time is
            # known, keep asking; the jump is measured once, with the first full time.
            when = ep.when = self._epoch_time(ep)
            jump = 0.0
            if when is not None and self._last_time is not None:
                step = (when - self._last_time).total_seconds()
                if step < 0 or step > self.max_gap_s:
                    jump = step
                    self.stats.time_jumps += 1
            if when is not None:
                self._last_time = when
                ep.jump = jump
        when, jump = ep.when, ep.jump or 0.0
        # The mode rules (gpsd's, sentence by sentence) already ran in _apply_*.
        mode = ep.mode
        sats = ep.satellites if ep.satellites is not None else (len(ep.gsa_prns) or None)
        if mode < 2 or ep.lat is None or ep.lon is None:
            return NoFix(ep.no_fix_reason if mode < 2 else NoFixReason.NO_FIX, when, sats)
        quality = ep.quality if ep.quality is not None else ep.faa_quality
        std_lat = std_lon = std_alt = eph = epv = None
        if ep.gst is not None:
            std_lat, std_lon, std_alt = ep.gst.lat_err_m, ep.gst.lon_err_m, ep.gst.alt_err_m
            if std_lat is not None and std_lon is not None:
                eph = 2.0 * (std_lat**2 + std_lon**2) ** 0.5
            if std_alt is not None:
                epv = 2.0 * std_alt
        dgps = quality in (2, 4, 5)
        if eph is None and ep.hdop is not None:
            eph = 2.0 * ep.hdop * _GPSD_H_UERE[dgps]
        if epv is None and ep.vdop is not None and mode == 3:
            epv = 2.0 * ep.vdop * _GPSD_H_UERE[dgps]
        return Fix(
            time=when,
            lat_deg=ep.lat,
            lon_deg=ep.lon,
            alt_m=ep.alt if mode == 3 else None,
            mode=mode,
            quality=quality,
            satellites=sats,
            hdop=ep.hdop,
            pdop=ep.pdop,
            vdop=ep.vdop,
            std_lat_m=std_lat,
            std_lon_m=std_lon,
            std_alt_m=std_alt,
            eph_m=eph,
            epv_m=epv,
            speed_mps=None if ep.speed_knots is None else ep.speed_knots * _KNOTS_TO_MPS,
            track_deg=ep.track,
            geoid_sep_m=ep.geoid_sep,
            time_jump_s=jump,
        )

    def _epoch_time(self, ep: _Epoch) -> dt.datetime | None:
        if ep.time_s is None:
            return None
        date = ep.date or self._date
        if date is None:
            return None
        if ep.date is None and self._date_time_s is not None and ep.time_s < self._date_time_s - 43200:
            # GGA past midnight before the next RMC/ZDA brings the new date.
            date = date + dt.timedelta(days=1)
        midnight = dt.datetime(date.year, date.month, date.day, tzinfo=dt.UTC)
        # Keep milliseconds exact: NMEA times are decimal, floats are not.
        return midnight + dt.timedelta(milliseconds=round(ep.time_s * 1000.0))
