"""Stream reader: bad input skipped and counted; fuzzing never raises or hangs."""

import time

from hypothesis import given, settings
from hypothesis import strategies as st

from wheatnav.gps import nmea
from wheatnav.gps.reader import NmeaReader, NmeaStream

GOOD = nmea.encode_sentence("GP", "GGA", ["123519", "4807.038", "N", "01131.000", "E", "1", "08", "0.9", "545.4", "M", "46.9", "M", "", ""])


def test_counts_each_kind_of_rejection():
    bad_ck = GOOD[:-4] + b"00\r\n"
    junk_field = nmea.encode_sentence("GP", "GGA", ["123519", "48x7.038", "N", "01131.000", "E", "1", "08", "0.9", "1", "M", "", "M", "", ""])
    data = GOOD + bad_ck + b"\x00\xff\xb5b\x01\x07binary\r\n" + junk_field + b"$GP,1,2\r\n" + b"# comment\r\n" + GOOD
    s = NmeaStream()
    s.feed(data)
    s.finish()
    st_ = s.stats
    assert st_.rejected["checksum"] == 1
    assert st_.rejected["field"] == 1
    assert st_.rejected["format"] == 1
    assert st_.sentences == 3 and st_.decoded == 2
    assert st_.junk_bytes > 0 and st_.other_lines == 1
    assert st_.samples[0][2] == bad_ck.strip()


def test_gnsslogger_lines():
    line = b"NMEA," + GOOD.strip() + b",1699400577561\n"
    r = NmeaReader()
    out = r.feed(line + b"Fix,GPS,37.1,-122.1\n")
    assert len(out) == 1 and out[0].kind == "GGA" and r.stats.other_lines == 1


def test_resync_after_binary_and_runaway_line_bounded():
    r = NmeaReader()
    r.feed(b"\xb5\x62" * 5000)  # UBX-like binary, no line end
    assert len(r._buf) <= nmea.MAX_SENTENCE_BYTES
    out = r.feed(b"\r\n" + GOOD)
    assert [s.kind for s in out] == ["GGA"]


@settings(max_examples=300, deadline=2000)
@given(st.lists(st.binary(max_size=300), max_size=8))
def test_fuzz_arbitrary_bytes_never_raise_or_hang(chunks):
    s = NmeaStream()
    t0 = time.monotonic()
    for c in chunks:
        s.feed(c)
    s.finish()
    assert time.monotonic() - t0 < 0.5
    assert s.stats.sentences >= 0


_ALPHABET = st.sampled_from([b"$", b"*", b",", b"\r", b"\n", b"GP", b"GGA", b"RMC", b"GSA", b"GST", b"VTG",
                             b"1", b"0", b"4807.038", b"N", b"E", b"A", b"V", b"FF", b".", b"-", b"NMEA,", b"\x00"])


@settings(max_examples=300, deadline=2000)
@given(st.lists(_ALPHABET, max_size=120), st.integers(min_value=0, max_value=5))
def test_fuzz_nmea_like_tokens_never_raise(tokens, dup):
    data = b"".join(tokens) + GOOD * dup
    s = NmeaStream()
    states = s.feed(data) + s.finish()
    assert s.stats.rejected_total >= 0
    assert len(states) <= s.stats.decoded + 1


@settings(max_examples=200, deadline=2000)
@given(st.binary(max_size=200))
def test_fuzz_mutated_valid_sentence(noise):
    data = GOOD[:20] + noise + GOOD[20:] + GOOD
    s = NmeaStream()
    s.feed(data)
    s.finish()
    assert s.stats.sentences >= 1  # the trailing good sentence survives any garbage before it
