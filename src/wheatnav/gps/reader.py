"""Byte streams to NMEA sentences to position states, skipping and counting bad input.

`NmeaReader` never raises on input bytes: it splits lines (CR, LF or both), resyncs on
``$``/``!`` after binary junk (UBX, SiRF...), bounds its buffer, understands Android
GnssLogger lines (``NMEA,<sentence>,<unix_ms>``) and counts every rejected line by
reason. `NmeaStream` adds decoding and epoch assembly.
"""

from __future__ import annotations

import re
from collections import Counter
from dataclasses import dataclass, field

from wheatnav.gps import nmea
from wheatnav.gps.assembler import EpochAssembler
from wheatnav.gps.fix import PositionState
from wheatnav.textlog import next_eol

_GNSSLOGGER_TAIL = re.compile(rb"(\*[0-9A-Fa-f]{2}),\d{9,16}$")
_GNSSLOGGER_TAIL_NOCK = re.compile(rb",\d{12,16}$")


@dataclass
class ReaderStats:
    """What a reader saw.

    Attributes
    ----------
    sentences : int
        Well-framed sentences (checksum right or absent-and-allowed).
    decoded : int
        Sentences of a supported type decoded into records.
    rejected : Counter
        Rejected lines by reason: ``checksum``, ``format``, ``field``, ``overflow``.
    no_checksum : int
        Accepted sentences without a checksum.
    other_lines : int
        Printable lines that are not NMEA (comments, GnssLogger records): ignored.
    junk_bytes : int
        Bytes skipped while resyncing (binary protocols, noise).
    samples : list of (reason, message, raw bytes)
        The first few rejections, for diagnostics.
    """

    sentences: int = 0
    decoded: int = 0
    rejected: Counter = field(default_factory=Counter)
    no_checksum: int = 0
    other_lines: int = 0
    junk_bytes: int = 0
    by_type: Counter = field(default_factory=Counter)
    samples: list = field(default_factory=list)

    @property
    def rejected_total(self) -> int:
        return sum(self.rejected.values())

    def summary(self) -> str:
        parts = ", ".join(f"{k} {v}" for k, v in sorted(self.rejected.items())) or "none"
        return (
            f"{self.sentences} sentences, {self.decoded} decoded, "
            f"{self.rejected_total} rejected ({parts}), {self.no_checksum} without checksum, "
            f"{self.junk_bytes} junk bytes skipped"
        )

    def reject(self, reason: str, exc: Exception | None, raw: bytes, keep: int) -> None:
        self.rejected[reason] += 1
        if len(self.samples) < keep:
            self.samples.append((reason, str(exc) if exc else reason, bytes(raw[:120])))


class NmeaReader:
    """Incremental line splitter and sentence framer. Never raises on data.

    Parameters
    ----------
    require_checksum : bool
        Reject sentences without ``*hh``.
    keep_samples : int
        How many rejected lines to keep in ``stats.samples``.
    """

    def __init__(self, require_checksum: bool = False, keep_samples: int = 20):
        self.require_checksum = require_checksum
        self.keep_samples = keep_samples
        self.stats = ReaderStats()
        self._buf = bytearray()

    def feed(self, data: bytes) -> list[nmea.Sentence]:
        """Add bytes; returns the sentences completed by them."""
        self._buf += data
        out: list[nmea.Sentence] = []
        buf = self._buf
        start = 0
        n = len(buf)
        while True:
            cut = next_eol(buf, start)
            if cut < 0:
                break
            line = bytes(buf[start:cut])
            start = cut + 1
            if line:
                self._line(line, out)
        del buf[:start]
        if len(buf) > nmea.MAX_SENTENCE_BYTES:
            # No line end for too long: binary data or a runaway line. Keep only what could
            # still become a sentence (from the last '$'), skip the rest.
            keep_from = max(buf.rfind(b"$"), buf.rfind(b"!"))
            if keep_from < 0 or len(buf) - keep_from > nmea.MAX_SENTENCE_BYTES:
                keep_from = len(buf)
                self.stats.reject("overflow", None, bytes(buf[:80]), self.keep_samples)
            self.stats.junk_bytes += keep_from
            del buf[:keep_from]
        del n
        return out

    def finish(self) -> list[nmea.Sentence]:
        """End of data: frame what is left without a line end (a truncated last line)."""
        out: list[nmea.Sentence] = []
        if self._buf:
            line = bytes(self._buf)
            self._buf.clear()
            self._line(line, out)
        return out

    def _line(self, line: bytes, out: list[nmea.Sentence]) -> None:
        stats = self.stats
        line = line.strip(b" \t\x00")
        if not line:
            return
        if line.startswith(b"NMEA,"):
            # Android GnssLogger: NMEA,<sentence>,<unix ms>
            line = line[5:]
            m = _GNSSLOGGER_TAIL.search(line)
            if m:
                line = line[: m.start()] + m.group(1)
            else:
                m = _GNSSLOGGER_TAIL_NOCK.search(line)
                if m:
                    line = line[: m.start()]
        at = max(line.rfind(b"$"), line.rfind(b"!"))
        if at < 0:
            if line[:1] == b"#" or not nmea._NONPRINTABLE.search(line):
                stats.other_lines += 1
            else:
                stats.junk_bytes += len(line)
            return
        if at > 0:
            prefix = line[:at]
            if b"*" in prefix and not nmea._NONPRINTABLE.search(prefix):
                # A complete-looking sentence before this one: two sentences glued together.
                stats.reject("format", None, line, self.keep_samples)
            else:
                stats.junk_bytes += at
            line = line[at:]
        try:
            sentence = nmea.parse_sentence(line, require_checksum=self.require_checksum)
        except nmea.ChecksumError as exc:
            stats.reject("checksum", exc, line, self.keep_samples)
            return
        except nmea.NmeaError as exc:
            stats.reject("format", exc, line, self.keep_samples)
            return
        stats.sentences += 1
        stats.by_type[sentence.kind if sentence.talker != "P" else "P" + sentence.kind[:3]] += 1
        if not sentence.has_checksum:
            stats.no_checksum += 1
        out.append(sentence)


class NmeaStream:
    """Bytes in, position states out: framing, decoding and epoch assembly.

    ``feed(data)`` returns the states of completed epochs; ``flush()`` closes the open one
    (call it at the end of a file or when the link has been idle for a while). Never
    raises on data.
    """

    def __init__(self, require_checksum: bool = False, max_gap_s: float = 30.0):
        self.reader = NmeaReader(require_checksum=require_checksum)
        self.assembler = EpochAssembler(max_gap_s=max_gap_s)

    @property
    def stats(self) -> ReaderStats:
        return self.reader.stats

    def feed(self, data: bytes) -> list[PositionState]:
        return self._sentences(self.reader.feed(data))

    def flush(self) -> list[PositionState]:
        return self.assembler.flush()

    def finish(self) -> list[PositionState]:
        """End of data: the truncated last line, then the open epoch."""
        return self._sentences(self.reader.finish()) + self.assembler.flush()

    def _sentences(self, sentences: list[nmea.Sentence]) -> list[PositionState]:
        out: list[PositionState] = []
        for s in sentences:
            try:
                record = nmea.decode(s)
            except nmea.FieldError as exc:
                self.reader.stats.reject("field", exc, s.raw, self.reader.keep_samples)
                continue
            if record is None:
                continue
            self.reader.stats.decoded += 1
            out.extend(self.assembler.feed(record, s.talker))
        return out


def read_nmea_bytes(data: bytes, *, require_checksum: bool = False,
                    chunk: int = 65536) -> tuple[list[PositionState], ReaderStats]:
    """All states from a whole byte string (a log file); convenience for batch use."""
    stream = NmeaStream(require_checksum=require_checksum)
    states: list[PositionState] = []
    for i in range(0, len(data), chunk):
        states.extend(stream.feed(data[i : i + chunk]))
    states.extend(stream.finish())
    return states, stream.stats
