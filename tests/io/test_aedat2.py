"""AEDAT 2.0 (jAER, DVS128) reader: the real recording, chunked streaming, malformed files."""

from __future__ import annotations

import struct

import numpy as np
import pytest

from evservo.events import DVS128, EVENT_DTYPE, validate_events
from evservo.io import iter_aedat2, read_aedat2, read_aedat2_header

DVS128_CHIP = "ch.unizh.ini.jaer.chip.retina.DVS128"


def encode_aedat2(path, events, chip=DVS128_CHIP, magic="#!AER-DAT2.0", extra=b""):
    """Independent test encoder: (t_raw_uint32, x, y, p) tuples → a jAER-style file.

    Packs each record by hand with ``struct`` (big-endian), mirroring the column as jAER
    does and encoding p = 1 (ON) as polarity bit 0.
    """
    header = [magic, "# This is a raw AE data file - do not edit"]
    if chip is not None:
        header.append(f"# AEChip: {chip}")
    body = bytearray("".join(line + "\r\n" for line in header).encode())
    for t, x, y, p in events:
        address = (y << 8) | ((127 - x) << 1) | (0 if p == 1 else 1)
        body += struct.pack(">II", address, t)
    path.write_bytes(bytes(body) + extra)
    return path


def test_real_recording_matches_readme(short_recording):
    ev = read_aedat2(short_recording)
    assert ev.dtype == EVENT_DTYPE
    validate_events(ev, DVS128)
    assert ev.size == 130_114
    assert round((int(ev["t"][-1]) - int(ev["t"][0])) * 1e-6, 2) == 6.18
    assert ev["x"].min() == 0 and ev["x"].max() == 127
    assert ev["y"].min() == 0 and ev["y"].max() == 127
    assert np.all(np.diff(ev["t"]) >= 0)
    assert round(float(ev["p"].mean()), 3) == 0.576
    header = read_aedat2_header(short_recording)
    assert header.header_bytes == 3383
    assert header.chip == DVS128_CHIP
    assert header.n_events == 130_114


def test_real_recording_agrees_with_tonic_record_parser(short_recording):
    """tonic parses the header and the big-endian records independently; decode its addresses per the README."""
    tonic_io = pytest.importorskip("tonic.io")
    version, data_start, _ = tonic_io.read_aedat_header_from_file(str(short_recording))
    records = tonic_io.get_aer_events_from_file(str(short_recording), version, data_start)
    ev = read_aedat2(short_recording)
    assert data_start == read_aedat2_header(short_recording).header_bytes
    address = records["address"].astype(np.int64)
    np.testing.assert_array_equal(ev["t"], records["timeStamp"].astype(np.int64))
    np.testing.assert_array_equal(ev["x"], 127 - ((address >> 1) & 127))
    np.testing.assert_array_equal(ev["y"], (address >> 8) & 127)
    np.testing.assert_array_equal(ev["p"], 1 - (address & 1))


@pytest.mark.parametrize("chunk", [1, 7, 4096, 65_537, 130_114, 10**7])
def test_chunked_read_equals_whole_read(short_recording, chunk):
    whole = read_aedat2(short_recording)
    if chunk == 1:  # one event per chunk over the whole file is slow; check the head of the file only
        head = []
        for i, c in enumerate(iter_aedat2(short_recording, chunk_events=1)):
            assert c.size == 1
            head.append(c)
            if i == 999:
                break
        np.testing.assert_array_equal(np.concatenate(head), whole[:1000])
        return
    chunks = list(iter_aedat2(short_recording, chunk_events=chunk))
    assert all(c.size <= chunk for c in chunks)
    np.testing.assert_array_equal(np.concatenate(chunks), whole)


def test_synthetic_roundtrip_with_wraparound(tmp_path):
    """Raw 32-bit times that wrap twice; the reader must add 2**32 at each wrap."""
    wrap = 1 << 32
    raw = [wrap - 30, wrap - 10, wrap - 10, 5, 40, wrap - 1, 0, 2]
    true_t = [wrap - 30, wrap - 10, wrap - 10, wrap + 5, wrap + 40, 2 * wrap - 1, 2 * wrap, 2 * wrap + 2]
    xs = [0, 127, 5, 64, 1, 2, 3, 126]
    ys = [0, 127, 9, 64, 100, 2, 3, 1]
    ps = [1, 0, 1, 0, 0, 1, 1, 0]
    path = encode_aedat2(tmp_path / "wrap.aedat", zip(raw, xs, ys, ps))
    for chunk in (1, 2, 3, 100):
        ev = np.concatenate(list(iter_aedat2(path, chunk_events=chunk)))
        assert ev["t"].tolist() == true_t
        assert ev["x"].tolist() == xs and ev["y"].tolist() == ys and ev["p"].tolist() == ps


def test_header_only_file_gives_no_events(tmp_path):
    path = encode_aedat2(tmp_path / "none.aedat", [])
    assert read_aedat2(path).size == 0
    assert read_aedat2(path).dtype == EVENT_DTYPE


def test_missing_chip_line_is_read_as_dvs128(tmp_path):
    path = encode_aedat2(tmp_path / "nochip.aedat", [(10, 3, 4, 1)], chip=None)
    assert read_aedat2_header(path).chip is None
    assert read_aedat2(path)[["x", "y", "p"]].tolist() == [(3, 4, 1)]


@pytest.mark.parametrize(
    "kwargs, words",
    [
        (dict(extra=b"\x00\x01\x02"), r"truncated.*3 trailing bytes"),
        (dict(magic="#!AER-DAT3.1"), r"first line must be '#!AER-DAT2\.0', found b'#!AER-DAT3\.1"),
        (
            dict(chip="eu.seebetter.ini.chips.davis.DAVIS240C"),
            r"chip 'eu\.seebetter\.ini\.chips\.davis\.DAVIS240C', not a DVS128",
        ),
    ],
)
def test_malformed_headers_and_lengths(tmp_path, kwargs, words):
    path = encode_aedat2(tmp_path / "bad.aedat", [(1, 2, 3, 1), (2, 3, 4, 0)], **kwargs)
    with pytest.raises(ValueError, match=words) as info:
        read_aedat2(path)
    assert str(path) in str(info.value)


def test_not_aedat_at_all(tmp_path):
    path = tmp_path / "events.npz"
    path.write_bytes(b"PK\x03\x04 not an aedat file")
    with pytest.raises(ValueError, match=r"first line must be.*found b'PK"):
        read_aedat2(path)


def test_empty_file(tmp_path):
    path = tmp_path / "empty.aedat"
    path.write_bytes(b"")
    with pytest.raises(ValueError, match=r"empty \(0 bytes\)") as info:
        read_aedat2(path)
    assert str(path) in str(info.value)


def test_address_bits_above_14(tmp_path):
    path = encode_aedat2(tmp_path / "special.aedat", [(1, 2, 3, 1)], extra=struct.pack(">II", 1 << 15, 5))
    with pytest.raises(ValueError, match=r"event 1 \(counting from 0 after the header\) has address 0x00008000"):
        read_aedat2(path)


@pytest.mark.parametrize("chunk", [1, 2, 1000])
def test_the_bad_address_message_names_the_first_bad_event_not_the_largest_address(tmp_path, chunk):
    extra = struct.pack(">IIII", 1 << 15, 5, 0xFFFF0000, 6)  # event 1 is the first bad one, event 2 the largest
    path = encode_aedat2(tmp_path / "special.aedat", [(1, 2, 3, 1)], extra=extra)
    with pytest.raises(ValueError, match=r"event 1 \(counting.*0x00008000.*Export DVS128 polarity events only"):
        list(iter_aedat2(path, chunk_events=chunk))


def test_timestamp_going_back_is_refused(tmp_path):
    path = encode_aedat2(tmp_path / "back.aedat", [(100, 1, 1, 1), (50, 1, 1, 1)])
    with pytest.raises(ValueError, match=r"go back by 50 µs at event 1"):
        read_aedat2(path)


def test_bad_chunk_size(short_recording):
    with pytest.raises(ValueError, match="chunk_events must be an integer >= 1"):
        next(iter_aedat2(short_recording, chunk_events=0))
