"""The corpus of clumsy and hostile inputs (run by tests/bad_inputs.py): command lines, files, GUI values.

Each case is ``(name, kind, what, ok)``: ``kind`` ``"cli"`` runs ``evservo`` with the argv ``what``
(``{d}`` is the case's own folder, where :func:`make_files` has put the files below); ``"call"``
calls ``what(d)``. ``ok`` is the right outcome: ``"error"`` (a clear refusal) or ``"accepted"``
(valid after all, e.g. a recording with an hour-long gap: it must finish, not hang).
"""

from __future__ import annotations

import io
import struct
import zipfile
from pathlib import Path

import numpy as np

HEAD2 = b"#!AER-DAT2.0\r\n# AEChip: ch.unizh.ini.jaer.chip.retina.DVS128\r\n"


def aedat2(records) -> bytes:
    return HEAD2 + b"".join(struct.pack(">II", a, t) for a, t in records)


def events(times, xs=None) -> np.ndarray:
    from evservo.events import EVENT_DTYPE

    ev = np.zeros(len(times), EVENT_DTYPE)
    ev["t"] = times
    ev["x"] = np.arange(len(times)) % 128 if xs is None else xs
    return ev


def npz(members: dict) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as z:
        for name, value in members.items():
            with z.open(name + ".npy", "w") as f:
                if isinstance(value, bytes):
                    f.write(value)
                else:
                    np.lib.format.write_array(f, value, allow_pickle=True)
    return buf.getvalue()


def ours(ev, size=(128, 128), **changes) -> bytes:
    members = {
        "events": ev,
        "sensor_size": np.array(size),
        "format": np.array("evservo-events"),
        "version": np.array(1),
    }
    members.update(changes)
    return npz({k: v for k, v in members.items() if v is not None})


def lying_npy() -> bytes:
    from evservo.events import EVENT_DTYPE

    f = io.BytesIO()
    np.lib.format.write_array_header_1_0(f, {"descr": EVENT_DTYPE.descr, "fortran_order": False, "shape": (2**40,)})
    return f.getvalue() + bytes(13)


def aedat4_bytes(d: Path) -> bytes:
    from evservo.events import DVS128
    from evservo.io import write_events

    n = 20000
    ev = events(np.arange(n) * 50, np.arange(n) % 128)
    ev["y"], ev["p"] = (np.arange(n) // 128) % 128, np.arange(n) % 2
    return write_events(d / "_good.aedat4", ev, DVS128).read_bytes()


def make_files(d: Path) -> None:
    """Every file the cases name, in ``d``."""
    big = 10**400
    toml = {
        "broken.toml": "[scenario\n",
        "unknown.toml": '[scenario]\nextends = "sudden-start"\ndurationn_s = 3\n',
        "negative.toml": '[scenario]\nextends = "sudden-start"\nduration_s = -1\n',
        "forever.toml": '[scenario]\nextends = "sudden-start"\nduration_s = 1e300\n',
        "bigint.toml": f'[scenario]\nextends = "sudden-start"\nduration_s = {big}\n',
        "nan.toml": '[scenario]\nextends = "sudden-start"\nlambda_per_s = nan\n',
        "fastgain.toml": '[scenario]\nextends = "sudden-start"\nlambda_classical_per_s = 90\n',  # > 2 × 30 fps
        "offtable.toml": '[scenario]\nextends = "sudden-start"\n[[scenario.robots]]\nstart_x_m = 50\nstart_y_m = 0\n',
        "deep.toml": "[scenario]\ndescription = " + "[" * 5000 + "]" * 5000 + "\n",
        "types.toml": '[scenario]\nextends = "sudden-start"\nseed = "seven"\n',
        "table.toml": '[scenario]\nextends = "sudden-start"\nrobots = 3\n',
        "empty.toml": "",
    }
    for name, text in toml.items():
        (d / name).write_text(text)
    (d / "latin.toml").write_bytes('[scenario]\nname = "café"\n'.encode("latin-1"))
    (d / "huge.toml").write_text("# " + "x" * (2 << 20))
    (d / "folder.toml").mkdir()
    (d / "a_file").write_text("not a folder")
    (d / "dir.npz").mkdir()
    (d / "empty.aedat").write_bytes(b"")
    (d / "garbage.aedat").write_bytes(b"SECRET server content\n" * 20)
    (d / "v31.aedat").write_bytes(b"#!AER-DAT3.1\r\n" + bytes(40))
    (d / "truncated.aedat").write_bytes(aedat2([(2, 10)]) + b"\x00\x01\x02")
    (d / "header_only.aedat").write_bytes(HEAD2)
    (d / "davis.aedat").write_bytes(b"#!AER-DAT2.0\r\n# AEChip: eu.seebetter.ini.chips.davis.DAVIS240C\r\n" + bytes(8))
    (d / "address.aedat").write_bytes(aedat2([(2, 1), (1 << 15, 2), (0xFFFF0000, 3)]))
    (d / "backwards.aedat").write_bytes(aedat2([(2, 100), (2, 50)]))
    (d / "wraps.aedat").write_bytes(aedat2([(2, 0xFFFF_FFF0 if i % 2 == 0 else 0x10) for i in range(400)]))
    (d / "one_wrap.aedat").write_bytes(aedat2([(2, 0xFFFF_FFF0), (4, 0x10), (6, 0x20)]))
    files = {
        "gap.npz": ours(events([0, 1, 4000 * 10**6, 4000 * 10**6 + 1])),
        "t2_62.npz": ours(events([0, 2**62])),
        "t2_63.npz": ours(events([0, 2**63 - 1])),
        "giant_sensor.npz": ours(events([0, 1], [0, 65534]), size=(65535, 65535)),
        "lying.npz": ours(lying_npy()),
        "pickle.npz": ours(np.array([object()], dtype=object)),
        "float_t.npz": ours(events([0, 1]).astype([("t", "<f8"), ("x", "<u2"), ("y", "<u2"), ("p", "i1")])),
        "unsorted.npz": ours(events([5, 1])),
        "x_out.npz": ours(events([0, 1], [0, 300])),
        "missing_member.npz": ours(events([0, 1]), version=None),
        "version99.npz": ours(events([0, 1]), version=np.array(99)),
        "sensor_zero.npz": ours(events([0, 1]), size=(0, 128)),
        "zip_garbage.npz": b"PK\x03\x04" + bytes(200),
        ".ev.npz.4242.abcd1234.partial.npz": ours(events([0, 1])),
    }
    for name, data in files.items():
        (d / name).write_bytes(data)
    (d / "dangling").symlink_to(d / "no-such-folder")  # --out through links that lead nowhere
    (d / "loop").symlink_to(d / "loop")
    (d / "foreign").mkdir()  # a folder of the user's own, not an earlier run's outputs
    (d / "foreign" / "notes.txt").write_text("mine")
    (d / "grid.toml").write_text('scenario = "sudden-start"\nduration_s = 0.1\n[grid]\nmode = ["auto"]\n')
    (d / "grid_fast.toml").write_text(  # a cell above the DVS model's faithful speed (24 m/s)
        'scenario = "sudden-start"\nduration_s = 0.1\n[grid]\nspeed_m_s = [0.3, 100.0]\n'
    )
    (d / "grid_gain.toml").write_text(  # a cell above the frame camera's gain bound (60 /s at 30 fps)
        'scenario = "sudden-start"\nduration_s = 0.1\n[grid]\nmode = ["classical"]\nlambda_classical_per_s = [30, 90]\n'
    )
    (d / "garbage.json").write_bytes(b"\x00\xff not json")
    (d / "list.json").write_text("[]")
    (d / "no_address.json").write_text('{"type": "Scheduler"}')
    for name, data in aedat4_damaged(aedat4_bytes(d)).items():
        (d / name).write_bytes(data)
    (d / "bad_header.aedat4").write_bytes(b"#!AER-DAT4.0\r\n" + bytes(100))
    (d / "_good.aedat4").unlink()


def aedat4_damaged(good: bytes) -> dict[str, bytes]:
    """Damaged copies of the AEDAT4 file ``good``, each wrong in a field located by walking the file's
    structure (:func:`evservo.io.aedat4.read_aedat4_layout`), never at a fixed byte offset: whatever bytes the
    writer produced, each points past the file or off a packet boundary, so each is refused by construction.

    Dropped: ``hang.aedat4``, one flipped bit at a fixed offset that made dv-processing 2.0.4 spin forever.
    Whether a flipped bit inside compressed data hangs, is refused or goes unnoticed depends on the bytes
    the writer produced and on dv's decoder (with dv-processing 2.1.1 the file read back as valid), so no
    construction gives that outcome on every machine. The timeout that stops a hanging reader is tested with
    a child that hangs by construction (tests/io/test_io.py); ``table_in_packet.aedat4`` made dv-processing
    2.1.1 spin before the layout check, which now refuses it without dv."""
    import struct
    import tempfile

    from evservo.io.aedat4 import HEADER_START, read_aedat4_layout

    with tempfile.TemporaryDirectory() as tmp:
        (Path(tmp) / "good.aedat4").write_bytes(good)
        layout = read_aedat4_layout(Path(tmp) / "good.aedat4")
    assert layout.packets and layout.table_position > 0, "the writer gave a file with packets and a data table"
    last, _, last_bytes = layout.packets[-1]

    def edit(fmt: str, at: int, value: int) -> bytes:
        data = bytearray(good)
        struct.pack_into(fmt, data, at, value)
        return bytes(data)

    return {
        # the file cut inside its last packet: the data table (at the end) and that packet's tail are gone
        "cut.aedat4": good[: last + 8 + last_bytes // 2],
        # the last packet's size field counts the whole file: its end lies past the end of the file
        "packet_past_end.aedat4": edit("<i", last + 4, len(good)),
        # the header's data table position, one byte past the end of the file
        "table_past_end.aedat4": edit("<q", layout.table_position_at, len(good) + 1),
        # the data table position inside the last packet's body, off every packet boundary
        "table_in_packet.aedat4": edit("<q", layout.table_position_at, last + 8),
        # the header's size field counts the whole file: the header would run past its end
        "header_past_end.aedat4": edit("<i", HEADER_START, len(good)),
    }


RUN = ["run", "sudden-start", "--out", "{d}/r"]
REPLAY = ["replay", "{d}/one_wrap.aedat", "--no-progress", "--out", "{d}/r"]
SWEEP = ["sweep", "{d}/grid.toml", "--no-progress", "--out", "{d}/sw"]
SCHEDULER_FILES = ("garbage.json", "list.json", "no_address.json")
CLI_ERRORS = {
    "run: unknown scenario": ["run", "no-such-scenario"],
    "run: missing .toml": ["run", "{d}/absent.toml"],
    "run: folder named .toml": ["run", "{d}/folder.toml"],
    **{
        f"run: {n}": ["run", "{d}/" + n, "--out", "{d}/o"]
        for n in [
            "broken.toml",
            "unknown.toml",
            "negative.toml",
            "forever.toml",
            "bigint.toml",
            "nan.toml",
            "fastgain.toml",
            "offtable.toml",
            "deep.toml",
            "types.toml",
            "table.toml",
            "empty.toml",
            "latin.toml",
            "huge.toml",
        ]
    },
    **{
        f"run: --{f} {v}": [*RUN, f"--{f}", v]
        for f, v in [
            ("duration", "1e300"),
            ("duration", "-1"),
            ("duration", "nan"),
            ("duration", "inf"),
            ("speed", "0"),
            ("speed", "-1"),
            ("speed", "nan"),
            ("speed", "1e9"),  # above what the simulated DVS samples faithfully (24 m/s)
            ("seed", "-1"),
            ("seed", "abc"),
            ("lambda", "-5"),
            ("lambda", "nan"),
            ("lambda", "1e9"),  # above 2 × the 1 kHz packet rate
            ("lambda-classical", "90"),  # above 2 × the 30 fps frame rate
            ("mode", "frames"),
            ("rotation-rule", "sometimes"),  # issue 18: gated, always or never
            ("axis-confidence-min", "1.5"),  # outside [0, 1]
            ("axis-confidence-min", "-0.1"),
            ("limit-scaling", "apart"),
            ("tracker-min-age-taus", "-1"),  # issue 18: a tracked cluster's age, in [0, 100] τ_pos
            ("tracker-min-age-taus", "nan"),
            ("estimator", "particle"),  # none or kalman
            ("estimator-sigma-px", "0"),  # a noise must be > 0
            ("estimator-sigma-px", "-2"),
            ("estimator-accel-psd", "nan"),
            ("estimator-bridge-s", "-0.1"),
            ("stability-segment-s", "100"),  # a window longer than the run
        ]
    },
    "run: --out is a file": ["run", "sudden-start", "--out", "{d}/a_file"],
    "run: --out unwritable": ["run", "sudden-start", "--out", "/proc/evservo-out"],
    "run: --out below a file": ["run", "sudden-start", "--out", "{d}/a_file/below"],
    "run: --out a dangling link": ["run", "sudden-start", "--out", "{d}/dangling"],
    "run: --out a link loop": ["run", "sudden-start", "--out", "{d}/loop"],
    "run: --out below a dangling link": ["run", "sudden-start", "--out", "{d}/dangling/below"],
    "run: --out a folder of other files": ["run", "sudden-start", "--out", "{d}/foreign"],
    "replay: --out a dangling link": [*REPLAY[:-1], "{d}/dangling"],
    "replay: --out a link loop": [*REPLAY[:-1], "{d}/loop"],
    "replay: --out a folder of other files": [*REPLAY[:-1], "{d}/foreign"],
    "sweep: a grid cell faster than the world allows": [
        "sweep",
        "{d}/grid_fast.toml",
        "--no-progress",
        "--out",
        "{d}/sf",
    ],
    "sweep: a grid cell above the gain bound": ["sweep", "{d}/grid_gain.toml", "--no-progress", "--out", "{d}/sg"],
    "sweep: --out a dangling link": ["sweep", "{d}/grid.toml", "--workers", "1", "--out", "{d}/dangling"],
    "sweep: --out a link loop": ["sweep", "{d}/grid.toml", "--workers", "1", "--out", "{d}/loop"],
    **{
        f"sweep: --connect-timeout {t}": [*SWEEP, "--scheduler", "tcp://127.0.0.1:9", "--connect-timeout", t]
        for t in ("inf", "nan", "0", "-1")
    },
    **{f"sweep: --scheduler {n}": [*SWEEP, "--scheduler", "{d}/" + n] for n in SCHEDULER_FILES},
    "sweep: --scheduler not an address": [*SWEEP, "--scheduler", "not an address"],
    "sweep: --dashboard-address nonsense": [*SWEEP, "--workers", "1", "--dashboard-address", "nonsense"],
    "sweep: --dashboard-address port 99999": [*SWEEP, "--workers", "1", "--dashboard-address", "127.0.0.1:99999"],
    "reproduce: --dashboard-address nonsense": ["reproduce", "--out", "{d}/rep", "--dashboard-address", "x"],
    **{
        f"reproduce: --map-seeds {v}": ["reproduce", "--out", "{d}/rep", "--map-seeds", v]
        for v in ("x", "-1", "0,0", ",")
    },
    "compare: --dashboard-address nonsense": ["compare", "sudden-start", "--speeds", "0.3", "--dashboard-address", "x"],
    "run: --record into a missing folder": [*RUN, "--record", "{d}/missing/ev.npz"],
    "run: --record .txt": [*RUN, "--record", "{d}/ev.txt"],
    "run: --record a folder": [*RUN, "--record", "{d}/dir.npz"],
    "run: --record a .partial name": [*RUN, "--record", "{d}/.x.npz.1.abc.partial.npz"],
    "run: --record unwritable": [*RUN, "--record", "/proc/ev.npz"],
    "compare: --speeds abc": ["compare", "sudden-start", "--speeds", "abc"],
    "compare: --speeds 0,-1": ["compare", "sudden-start", "--speeds", "0,-1"],
    "compare: --speeds empty": ["compare", "sudden-start", "--speeds", ""],
    "compare: --modes frames": ["compare", "sudden-start", "--speeds", "0.3", "--modes", "frames"],
    "compare: --jobs 0": ["compare", "sudden-start", "--speeds", "0.3", "--jobs", "0"],
    "compare: --out is a file": ["compare", "sudden-start", "--speeds", "0.3", "--out", "{d}/a_file"],
    "compare: missing .toml": ["compare", "{d}/absent.toml", "--speeds", "0.3", "--out", "{d}/c"],
    **{
        f"replay: {n}": ["replay", "{d}/" + n, "--no-progress", "--out", "{d}/r"]
        for n in [
            "absent.aedat",
            "dir.npz",
            "empty.aedat",
            "garbage.aedat",
            "v31.aedat",
            "truncated.aedat",
            "header_only.aedat",
            "davis.aedat",
            "address.aedat",
            "backwards.aedat",
            "t2_63.npz",
            "giant_sensor.npz",
            "lying.npz",
            "pickle.npz",
            "float_t.npz",
            "unsorted.npz",
            "x_out.npz",
            "missing_member.npz",
            "version99.npz",
            "sensor_zero.npz",
            "zip_garbage.npz",
            ".ev.npz.4242.abcd1234.partial.npz",
            "cut.aedat4",
            "packet_past_end.aedat4",
            "table_past_end.aedat4",
            "table_in_packet.aedat4",
            "header_past_end.aedat4",
            "bad_header.aedat4",
            "huge.toml",
        ]
    },
    **{
        f"replay: {' '.join(a)}": [*REPLAY, *a]
        for a in [
            ("--tau1", "60000", "--tau2", "5000"),
            ("--eps", "-5"),
            ("--r", "0"),
            ("--window-us", "1500"),
            ("--filter", "gaussian"),
            ("--images", "99"),
            ("--packet-us", "0"),
            ("--correlation-us", "-1"),
        ]
    },
    "replay: --out is a file": [*REPLAY[:-1], "{d}/a_file"],
    "app: busy --port": ["app", "--port", "{busy_port}"],
    "app: --port 70000": ["app", "--port", "70000"],
    "app: --port -1": ["app", "--port", "-1"],
    "app: --port abc": ["app", "--port", "abc"],
    "app: --host not on this machine": ["app", "--host", "192.0.2.1", "--port", "0"],
    "app: --host unresolvable": ["app", "--host", "no-such-host.invalid", "--port", "0"],
    "app: --data-dir missing": ["app", "--port", "0", "--data-dir", "{d}/nope"],
    "app: --data-dir a file": ["app", "--port", "0", "--data-dir", "{d}/a_file"],
    "app: --scenario unknown": ["app", "--port", "0", "--data-dir", "off", "--scenario", "nope"],
    "app: --scenario broken.toml": ["app", "--port", "0", "--data-dir", "off", "--scenario", "{d}/broken.toml"],
}
CLI_ACCEPTED = {
    # 1 s: the robot starts at 0.5 s, so the command is scaled for half a second; the whole 3 s run took more
    # than the corpus's hang bound (90 s) on a loaded 2-core machine
    "run: --lambda 2000 (the bound at the 1 kHz packet rate; the joint limits scale the command)": [
        *RUN,
        *("--lambda", "2000", "--lambda-classical", "60", "--duration", "1", "--no-plots"),
    ],
    "replay: 200 fake 32-bit wraps": ["replay", "{d}/wraps.aedat", "--no-progress", "--no-plots", "--out", "{d}/r"],
    "replay: a 4000 s gap": ["replay", "{d}/gap.npz", "--no-progress", "--no-plots", "--out", "{d}/r"],
    "replay: a timestamp of 2^62 µs": ["replay", "{d}/t2_62.npz", "--no-progress", "--no-plots", "--out", "{d}/r"],
}


def _data_folder(d: Path):
    from evservo_app.logic.data_folder import DataFolder

    return DataFolder.at(d)


def _slider(value):
    from evservo.loop import LoopSettings
    from evservo_app.logic import settings_map as sm

    return lambda d: sm.SLIDER_BY_KEY["lambda"].apply(LoopSettings(), value)


CALL_ERRORS = {
    **{
        f"app: server path {name!r}": (lambda d, n=name: _data_folder(d).resolve(n.format(d=d)))
        for name in [
            "/etc/passwd",
            "/etc/no-such-file",
            "../../../etc/passwd",
            "~/.bashrc",
            "{d}/../x",
            "a\x00b",
            "x" * 5000,
            "dir.npz",
            "",
            "/dev/zero",
        ]
    },
    **{f"app: λ box {v!r}": _slider(v) for v in [float("nan"), float("inf"), "abc", -1.0, 1e6]},
}


def _settings_file(name: str):
    """Load the corpus file ``name`` as the app's 'Load settings' does (its reading and checks, no server)."""

    def load(d: Path):
        from evservo_app.logic.settings_file import read_settings_file

        return read_settings_file(name, (d / name).read_bytes())

    return load


CALL_ERRORS.update(
    {
        f"app: load settings {n}": _settings_file(n)
        for n in [
            "broken.toml",
            "unknown.toml",
            "negative.toml",
            "forever.toml",
            "bigint.toml",
            "nan.toml",
            "fastgain.toml",
            "offtable.toml",
            "deep.toml",
            "types.toml",
            "table.toml",
            "empty.toml",
            "latin.toml",
            "huge.toml",
            "grid.toml",  # a sweep's grid, not a scenario
            "garbage.aedat",  # not a .toml
        ]
    }
)
CASES = (
    [(n, "cli", a, "error") for n, a in CLI_ERRORS.items()]
    + [(n, "cli", a, "accepted") for n, a in CLI_ACCEPTED.items()]
    + [(n, "call", f, "error") for n, f in CALL_ERRORS.items()]
)
