"""Event files: atomic writes, evservo .npz, AEDAT4 through dv-processing, detection by content.

Independent references: dv-processing's own reader and writer (for the polarity and
coordinate mapping, which a round trip through our code alone could not catch), plain
``np.load``, an AEDAT 2.0 file encoded here by the bit layout of the data README, and the
real DVS128 recording with the figures its README gives (130,114 events, ON share 0.576).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from evservo.events import DVS128, EVENT_DTYPE, SensorSize, make_events
from evservo.io import (
    FORMATS,
    atomic_write,
    detect_format,
    iter_aedat4,
    open_events,
    read_aedat4,
    read_npz,
    write_aedat4,
    write_events,
    write_npz,
)
from evservo.io import aedat4 as aedat4_module
from evservo.io import npz as npz_module

DAVIS240 = SensorSize(240, 180)


def synthetic_events(seed: int, n: int, size: SensorSize) -> np.ndarray:
    """Both polarities, many duplicate timestamps, all four corner pixels, times past 2**32 µs."""
    rng = np.random.default_rng(seed)
    t = np.sort(rng.integers(0, max(n // 3, 1), n)) + (1 << 33)
    x = rng.integers(0, size.width, n)
    y = rng.integers(0, size.height, n)
    corners = [(0, 0), (size.width - 1, size.height - 1), (0, size.height - 1), (size.width - 1, 0)]
    for i, (cx, cy) in enumerate(corners[:n]):
        x[i * (n // 4)], y[i * (n // 4)] = cx, cy
    p = rng.integers(0, 2, n)
    return make_events(t, x, y, p, size)


def _has_dv() -> bool:
    try:
        aedat4_module.import_dv()
    except ImportError:
        return False
    return True


def leftovers(directory: Path) -> list[str]:
    return sorted(name for name in os.listdir(directory) if ".partial" in name)


# ---------------------------------------------------------------- atomic writes


def test_atomic_write_leaves_nothing_when_the_writer_raises(tmp_path):
    target = tmp_path / "out.bin"
    with pytest.raises(RuntimeError, match="midway"):
        with atomic_write(target) as tmp:
            tmp.write_bytes(b"half a file")
            raise RuntimeError("midway")
    assert not target.exists()
    assert os.listdir(tmp_path) == []


def test_atomic_write_keeps_the_old_file_when_a_rewrite_fails(tmp_path):
    target = tmp_path / "out.bin"
    target.write_bytes(b"old complete file")
    with pytest.raises(KeyboardInterrupt):
        with atomic_write(target) as tmp:
            tmp.write_bytes(b"new but partial")
            raise KeyboardInterrupt
    assert target.read_bytes() == b"old complete file"
    assert leftovers(tmp_path) == []


def test_atomic_write_publishes_with_the_permissions_open_would_give(tmp_path):
    target = tmp_path / "out.bin"
    with atomic_write(target, suffix=".aedat4") as tmp:
        assert tmp.parent == tmp_path and tmp.name.endswith(".aedat4") and not target.exists()
        tmp.write_bytes(b"complete")
    assert target.read_bytes() == b"complete"
    reference = tmp_path / "plain.bin"
    reference.write_bytes(b"")
    assert oct(target.stat().st_mode) == oct(reference.stat().st_mode)
    assert leftovers(tmp_path) == []


def test_atomic_write_refuses_a_missing_directory(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        with atomic_write(tmp_path / "nope" / "out.bin"):
            pass


def test_aedat4_writer_failing_midway_leaves_no_file(tmp_path, monkeypatch):
    pytest.importorskip("dv_processing")
    events = synthetic_events(1, 1000, DVS128)
    real = aedat4_module.to_event_store
    calls = []

    def fail_on_second_chunk(chunk):
        calls.append(chunk.size)
        if len(calls) == 2:
            raise RuntimeError("disk full, say")
        return real(chunk)

    monkeypatch.setattr(aedat4_module, "WRITE_CHUNK_EVENTS", 300)
    monkeypatch.setattr(aedat4_module, "to_event_store", fail_on_second_chunk)
    with pytest.raises(RuntimeError, match="disk full"):
        write_aedat4(tmp_path / "r.aedat4", events, DVS128)
    assert calls == [300, 300]
    assert os.listdir(tmp_path) == []


def test_npz_writer_failing_midway_leaves_no_file(tmp_path, monkeypatch):
    def fail(*args, **kwargs):
        raise OSError("disk full, say")

    monkeypatch.setattr(npz_module.np, "savez_compressed", fail)
    with pytest.raises(OSError, match="disk full"):
        write_npz(tmp_path / "r.npz", synthetic_events(2, 100, DVS128), DVS128)
    assert os.listdir(tmp_path) == []


# ---------------------------------------------------------------- round trips


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(0, 400), width=st.integers(1, 700), height=st.integers(1, 700))
def test_npz_round_trip_is_identical(tmp_path_factory, seed, n, width, height):
    size = SensorSize(width, height)
    events = synthetic_events(seed, n, size)
    path = write_npz(tmp_path_factory.mktemp("npz") / "e.npz", events, size)
    back, back_size = read_npz(path)
    assert back_size == size
    assert back.dtype == EVENT_DTYPE and np.array_equal(back, events)
    with np.load(path, allow_pickle=False) as plain:  # readable by numpy alone, no pickles
        assert np.array_equal(plain["events"], events)
        assert plain["sensor_size"].tolist() == [width, height]


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(0, 400), width=st.integers(1, 700), height=st.integers(1, 700))
def test_aedat4_round_trip_is_identical(tmp_path_factory, seed, n, width, height):
    pytest.importorskip("dv_processing")
    size = SensorSize(width, height)
    events = synthetic_events(seed, n, size)
    path = write_aedat4(tmp_path_factory.mktemp("a4") / "e.aedat4", events, size)
    back, back_size = read_aedat4(path)
    assert back_size == size
    assert back.dtype == EVENT_DTYPE and np.array_equal(back, events)


def test_aedat4_we_write_reads_the_same_in_dv_processing(tmp_path):
    dv = pytest.importorskip("dv_processing")
    events = synthetic_events(3, 5000, DAVIS240)
    path = write_aedat4(tmp_path / "e.aedat4", events, DAVIS240)
    recording = dv.io.MonoCameraRecording(str(path))
    assert tuple(recording.getEventResolution()) == (240, 180)
    batches = []
    while (batch := recording.getNextEventBatch()) is not None:
        batches.append(batch.numpy())
    theirs = np.concatenate(batches)
    assert np.array_equal(theirs["timestamp"], events["t"])
    assert np.array_equal(theirs["x"], events["x"]) and np.array_equal(theirs["y"], events["y"])
    assert np.array_equal(theirs["polarity"] == 1, events["p"] == 1)  # dv True = ON = our 1


def test_aedat4_written_by_dv_processing_reads_back_with_on_as_1(tmp_path):
    dv = pytest.importorskip("dv_processing")
    rows = [(10, 0, 0, True), (10, 239, 179, False), (25, 5, 170, True), (1 << 34, 200, 3, False)]
    store = dv.EventStore()
    for row in rows:
        store.push_back(*row)
    path = tmp_path / "dv.aedat4"
    writer = dv.io.MonoCameraWriter(str(path), dv.io.MonoCameraWriter.EventOnlyConfig("cam", (240, 180)))
    writer.writeEvents(store)
    del writer
    events, size = read_aedat4(path)
    assert size == DAVIS240
    assert events.tolist() == [(t, x, y, 1 if on else 0) for t, x, y, on in rows]


@settings(max_examples=15, deadline=None)
@given(chunk=st.integers(1, 700))
def test_iter_aedat4_chunks_join_to_the_whole(tmp_path_factory, chunk):
    pytest.importorskip("dv_processing")
    events = synthetic_events(4, 2500, DVS128)
    path = write_aedat4(tmp_path_factory.mktemp("a4") / "e.aedat4", events, DVS128)
    parts = list(iter_aedat4(path, chunk_events=chunk))
    assert all(p.size == chunk for p in parts[:-1]) and 0 < parts[-1].size <= chunk
    assert np.array_equal(np.concatenate(parts), events)


# ---------------------------------------------------------------- detection by content


def encode_aedat2(events: np.ndarray, chip: str = "ch.unizh.ini.jaer.chip.retina.DVS128") -> bytes:
    """AEDAT 2.0 as the data README describes it: big-endian address, timestamp; x mirrored, bit 0 = OFF."""
    header = f"#!AER-DAT2.0\r\n# made by test_io\r\n# AEChip: {chip}\r\n".encode()
    address = (
        (events["y"].astype(np.uint32) << 8)
        | ((127 - events["x"].astype(np.uint32)) << 1)
        | (1 - events["p"]).astype(np.uint32)
    )
    records = np.empty(events.size, dtype=[("a", ">u4"), ("t", ">u4")])
    records["a"], records["t"] = address, events["t"]
    return header + records.tobytes()


@pytest.fixture
def files_of_each_format(tmp_path):
    events = synthetic_events(5, 3000, DVS128)
    events["t"] -= events["t"][0]  # AEDAT 2.0 holds 32-bit timestamps
    paths = {"npz": write_npz(tmp_path / "e.npz", events, DVS128)}
    (tmp_path / "e.aedat").write_bytes(encode_aedat2(events))
    paths["aedat2"] = tmp_path / "e.aedat"
    if _has_dv():
        paths["aedat4"] = write_aedat4(tmp_path / "e.aedat4", events, DVS128)
    return events, paths


@pytest.mark.parametrize("misleading_suffix", [".npz", ".aedat4", ".aedat", ".txt", ""])
def test_open_events_detects_the_format_by_content(tmp_path, files_of_each_format, misleading_suffix):
    events, paths = files_of_each_format
    for fmt, path in paths.items():
        renamed = tmp_path / f"renamed_{fmt}{misleading_suffix}"
        shutil.copyfile(path, renamed)
        assert detect_format(renamed) == fmt
        source = open_events(renamed, chunk_events=1000, expected_sensor_size=DVS128)
        assert (source.format, source.sensor_size) == (fmt, DVS128)
        assert source.n_events in (None, events.size)
        assert [c.size for c in source] == [1000, 1000, 1000]
        assert np.array_equal(source.read(), events)


def test_write_events_picks_the_writer_by_suffix(tmp_path):
    events = synthetic_events(6, 200, DAVIS240)
    assert detect_format(write_events(tmp_path / "a.npz", events, DAVIS240)) == "npz"
    if _has_dv():
        assert detect_format(write_events(tmp_path / "a.AEDAT4", events, DAVIS240)) == "aedat4"
    for bad in ("a.aedat", "a.h5", "a"):
        with pytest.raises(ValueError, match=r"\.aedat4.*\.npz"):
            write_events(tmp_path / bad, events, DAVIS240)
    with pytest.raises(ValueError, match="read-only"):
        write_events(tmp_path / "a.aedat", events, DAVIS240)


# ---------------------------------------------------------------- the real recording


def test_real_recording_through_open_events_and_every_writer(short_recording, tmp_path):
    source = open_events(short_recording, chunk_events=50_000, expected_sensor_size=DVS128)
    assert (source.format, source.sensor_size, source.n_events) == ("aedat2", DVS128, 130_114)
    events = source.read()
    assert events.size == 130_114
    assert round(float(np.mean(events["p"] == 1)), 3) == 0.576  # README: ON share 0.576
    assert round((int(events["t"][-1]) - int(events["t"][0])) / 1e6, 2) == 6.18  # README: 6.18 s
    suffixes = [".npz"] + ([".aedat4"] if _has_dv() else [])
    for suffix in suffixes:
        copy = write_events(tmp_path / f"real{suffix}", events, DVS128)
        again = open_events(copy, expected_sensor_size=DVS128)
        assert np.array_equal(again.read(), events), suffix


# ---------------------------------------------------------------- malformed inputs


@pytest.mark.parametrize("name", ["empty.aedat", "empty.aedat4", "empty.npz", "empty"])
def test_an_empty_file_is_refused_by_name(tmp_path, name):
    path = tmp_path / name
    path.write_bytes(b"")
    with pytest.raises(ValueError, match=rf"{name}.*empty"):
        open_events(path)


def test_unknown_content_names_the_file_and_the_known_formats(tmp_path):
    path = tmp_path / "notes.aedat4"
    path.write_bytes(b"t,x,y,p\n1,2,3,1\n")
    with pytest.raises(ValueError, match="notes.aedat4.*no known event format") as err:
        open_events(path)
    for description in FORMATS.values():
        assert description in str(err.value)
    (tmp_path / "v3.aedat").write_bytes(b"#!AER-DAT3.1\r\n#Format: RAW\r\n#!END-HEADER\r\n")
    with pytest.raises(ValueError, match="v3.aedat.*'3.1'.*not supported"):
        open_events(tmp_path / "v3.aedat")
    with pytest.raises(ValueError, match="does not exist"):
        open_events(tmp_path / "missing.npz")


def test_a_truncated_aedat4_is_refused_by_name(tmp_path):
    pytest.importorskip("dv_processing")
    events = synthetic_events(7, 30_000, DVS128)
    whole = write_aedat4(tmp_path / "whole.aedat4", events, DVS128).read_bytes()
    for cut in (13, 20, 500, len(whole) // 2, len(whole) - 5):
        path = tmp_path / f"cut{cut}.aedat4"
        path.write_bytes(whole[:cut])
        with pytest.raises(ValueError, match=rf"cut{cut}\.aedat4 is not a readable AEDAT4 file"):
            open_events(path).read()
    for cut in range(len(whole) - 40, len(whole)):  # never wrong events: an error, or all of them
        path = tmp_path / f"tail{cut}.aedat4"
        path.write_bytes(whole[:cut])
        try:
            back = open_events(path).read()
        except ValueError as err:
            assert path.name in str(err)
        else:
            assert np.array_equal(back, events)


def test_a_wrong_aedat4_header_is_refused(tmp_path):
    pytest.importorskip("dv_processing")
    path = tmp_path / "bad.aedat4"
    path.write_bytes(b"#!AER-DAT4.0\r\n" + bytes(range(256)) * 4)
    with pytest.raises(ValueError, match="bad.aedat4.*not a readable AEDAT4"):
        open_events(path)


@pytest.mark.parametrize("compression", ["NONE", "LZ4", "LZ4_HIGH", "ZSTD", "ZSTD_HIGH"])
def test_the_aedat4_layout_walk_accepts_what_dv_writes_with_every_compression(tmp_path, compression):
    dv = pytest.importorskip("dv_processing")
    events = synthetic_events(9, 40_000, DVS128)
    config = dv.io.MonoCameraWriter.EventOnlyConfig("x", (128, 128))
    config.compression = getattr(dv.CompressionType, compression)
    path = tmp_path / "dv.aedat4"
    writer = dv.io.MonoCameraWriter(str(path), config)
    writer.writeEvents(aedat4_module.to_event_store(events))
    del writer
    layout = aedat4_module.read_aedat4_layout(path)
    assert layout.compression == config.compression.value and len(layout.packets) >= 4
    ends = [offset + 8 + size for offset, _, size in layout.packets]
    assert [offset for offset, _, _ in layout.packets] == [layout.data_start, *ends[:-1]]  # back to back
    assert ends[-1] == layout.table_position < layout.file_bytes
    assert np.array_equal(read_aedat4(path)[0], events)


@pytest.mark.parametrize(
    "name, field",
    [
        ("cut.aedat4", "data table position"),
        ("packet_past_end.aedat4", "declares stream 0 and"),
        ("table_past_end.aedat4", "data table position"),
        ("table_in_packet.aedat4", "do not fit before its data table"),
        ("header_past_end.aedat4", "header size"),
    ],
)
def test_an_aedat4_size_or_offset_off_the_file_is_refused_before_dv_reads_it(tmp_path, monkeypatch, name, field):
    """dv-processing 2.1.1 reads through the data table: it accepted packet_past_end.aedat4 and spun forever
    on table_in_packet.aedat4. The layout walk refuses each, naming the field, without calling dv."""
    pytest.importorskip("dv_processing")
    from bad_input_cases import aedat4_damaged

    good = write_aedat4(tmp_path / "good.aedat4", synthetic_events(3, 30_000, DVS128), DVS128).read_bytes()
    path = tmp_path / name
    path.write_bytes(aedat4_damaged(good)[name])

    def no_dv():
        raise AssertionError("dv-processing was reached")

    monkeypatch.setattr(aedat4_module, "import_dv", no_dv)
    with pytest.raises(ValueError, match=rf"{name} is not a readable AEDAT4 file .*{field}"):
        read_aedat4(path)


def test_an_aedat4_reader_that_hangs_is_killed_at_its_timeout():
    """The isolated reader's timeout, with a child that hangs by construction (it sleeps) rather than a
    file that happens to make one version of dv-processing spin."""
    import multiprocessing
    import time

    from evservo.io.isolated import call_in_child

    start = time.monotonic()
    with pytest.raises(ValueError, match=r"hang\.aedat4: reading the AEDAT4 file took more than 1 s and was stopped"):
        call_in_child(time.sleep, (600,), "hang.aedat4", timeout_s=1.0)
    assert time.monotonic() - start < 60  # killed, not waited for (600 s)
    assert not multiprocessing.active_children()


def test_an_aedat4_reader_that_fails_in_its_child_says_why():
    from evservo.io.isolated import call_in_child

    with pytest.raises(ValueError, match="not a number"):
        call_in_child(float, ("not a number",), "x.aedat4", timeout_s=60.0)
    with pytest.raises(ValueError, match="timeout_s must be a number of seconds > 0, got inf"):
        call_in_child(float, ("1",), "x.aedat4", timeout_s=float("inf"))


def test_a_truncated_npz_is_refused_by_name(tmp_path):
    whole = write_npz(tmp_path / "whole.npz", synthetic_events(8, 5000, DVS128), DVS128).read_bytes()
    for cut in (4, 100, len(whole) // 2, len(whole) - 10):
        path = tmp_path / f"cut{cut}.npz"
        path.write_bytes(whole[:cut])
        with pytest.raises(ValueError, match=rf"cut{cut}\.npz"):
            open_events(path).read()


def test_a_truncated_aedat2_is_refused_by_name(tmp_path):
    data = encode_aedat2(_aedat2_events())
    path = tmp_path / "cut.aedat"
    path.write_bytes(data[:-3])
    with pytest.raises(ValueError, match=r"cut\.aedat.*truncated"):
        open_events(path)


def _aedat2_events() -> np.ndarray:
    events = synthetic_events(9, 100, DVS128)
    events["t"] -= events["t"][0]
    return events


def test_an_npz_that_is_not_ours_is_refused(tmp_path):
    events = synthetic_events(10, 50, DVS128)
    foreign = tmp_path / "tonic_style.npz"
    np.savez(foreign, t=events["t"], x=events["x"], y=events["y"], p=events["p"])
    with pytest.raises(ValueError, match=r"tonic_style.npz is not an evservo events .npz.*missing"):
        open_events(foreign)

    def ours_but(name: str, **override) -> Path:
        members = dict(
            events=events, sensor_size=np.array([128, 128]), format=np.array("evservo-events"), version=np.array(1)
        )
        members.update(override)
        path = tmp_path / f"{name}.npz"
        np.savez(path, **members)
        return path

    wrong_dtype = np.zeros(5, dtype=[("t", "<f8"), ("x", "<u2"), ("y", "<u2"), ("p", "i1")])
    with pytest.raises(ValueError, match="wrong_dtype.npz: 'events' has dtype"):
        open_events(ours_but("wrong_dtype", events=wrong_dtype))
    with pytest.raises(ValueError, match="wrong_dtype.npz: 'events' has dtype"):
        read_npz(tmp_path / "wrong_dtype.npz")
    with pytest.raises(ValueError, match="wrong_tag.npz is not an evservo events .npz.*format tag"):
        open_events(ours_but("wrong_tag", format=np.array("someone-else")))
    with pytest.raises(ValueError, match="newer.npz is evservo events version 2"):
        open_events(ours_but("newer", version=np.array(2)))
    with pytest.raises(ValueError, match=r"outside.npz: event column 'x' must be in 0\.\.63"):
        open_events(ours_but("outside", sensor_size=np.array([64, 128]))).read()


def test_a_file_of_another_sensor_size_is_refused_when_dvs128_is_asked(tmp_path):
    events = synthetic_events(11, 300, DAVIS240)
    paths = [write_npz(tmp_path / "davis.npz", events, DAVIS240)]
    if _has_dv():
        paths.append(write_aedat4(tmp_path / "davis.aedat4", events, DAVIS240))
    for path in paths:
        assert open_events(path).sensor_size == DAVIS240
        with pytest.raises(ValueError, match=rf"{path.name} holds events of a 240×180 sensor, but a 128×128"):
            open_events(path, expected_sensor_size=DVS128)
    (tmp_path / "davis.aedat").write_bytes(
        encode_aedat2(_aedat2_events(), chip="eu.seebetter.ini.chips.davis.DAVIS240C")
    )
    with pytest.raises(ValueError, match="davis.aedat.*not a DVS128"):
        open_events(tmp_path / "davis.aedat")


def test_a_file_over_max_bytes_is_refused(tmp_path, files_of_each_format):
    _, paths = files_of_each_format
    for path in paths.values():
        size = path.stat().st_size
        assert open_events(path, max_bytes=size).read().size == 3000
        with pytest.raises(
            ValueError, match=rf"{path.name} is {size:,} bytes, more than the limit max_bytes={size - 1:,}"
        ):
            open_events(path, max_bytes=size - 1)


def test_an_npz_that_unpacks_past_max_bytes_is_refused(tmp_path):
    events = np.zeros(200_000, dtype=EVENT_DTYPE)  # all alike: deflates several hundred times
    path = write_npz(tmp_path / "bomb.npz", events, DVS128)
    unpacked = sum(i.file_size for i in zipfile.ZipFile(path).infolist())
    size = path.stat().st_size
    assert size * npz_module.MAX_UNPACK_RATIO < unpacked
    with pytest.raises(ValueError, match=r"bomb.npz unpacks to .* bytes, more than 8 × max_bytes"):
        open_events(path, max_bytes=size)
    limit = -(-unpacked // npz_module.MAX_UNPACK_RATIO)  # smallest limit that admits it
    assert open_events(path, max_bytes=limit).n_events == 200_000
    with pytest.raises(ValueError, match="unpacks to"):
        open_events(path, max_bytes=limit - 1)


def test_aedat4_limits_of_dv_processing_are_clear_errors(tmp_path):
    pytest.importorskip("dv_processing")
    with pytest.raises(ValueError, match="timestamps >= 0"):
        write_aedat4(tmp_path / "neg.aedat4", make_events([-5, 3], [0, 1], [0, 1], [1, 0], DVS128), DVS128)
    huge = SensorSize(40_000, 10)  # past dv's int16 coordinates, and past any event camera
    with pytest.raises(ValueError, match="larger than any event camera"):
        write_aedat4(tmp_path / "huge.aedat4", make_events([0], [39_999], [0], [1], huge), huge)
    assert os.listdir(tmp_path) == []


@pytest.mark.parametrize("width, height", [(65535, 65535), (2049, 10), (10, 4000)])
def test_an_npz_declaring_a_sensor_larger_than_any_camera_is_refused_before_any_allocation(tmp_path, width, height):
    path = tmp_path / "huge.npz"
    events = make_events([0, 5], [0, width - 1], [0, height - 1], [1, 0], SensorSize(width, height))
    np.savez_compressed(
        path, events=events, sensor_size=np.array([width, height]), format=np.array("evservo-events"), version=1
    )
    with pytest.raises(ValueError, match=rf"{path}.*declares a {width}×{height} sensor, larger than any event camera"):
        open_events(path)
    with pytest.raises(ValueError, match="larger than any event camera"):
        write_npz(tmp_path / "again.npz", events, SensorSize(width, height))


def test_missing_dv_processing_says_how_to_install_it(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "dv_processing", None)  # makes `import dv_processing` fail
    with pytest.raises(ImportError, match="pip install dv-processing"):
        write_aedat4(tmp_path / "e.aedat4", synthetic_events(12, 10, DVS128), DVS128)
    assert os.listdir(tmp_path) == []


def test_importing_evservo_io_does_not_import_dv_processing():
    code = "import sys, evservo.io; print('dv_processing' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
