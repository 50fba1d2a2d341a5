"""Server-path replay reads only the data folder, and a refusal tells nothing about the server's files:
the same sentence whether a path exists or not, never content, a size or a server path."""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

from evservo_app.logic.data_folder import DataFolder, scrub


@pytest.fixture
def folder(tmp_path):
    data = tmp_path / "data"
    data.mkdir()
    (data / "rec.aedat").write_bytes(b"#!AER-DAT2.0\r\n")
    (data / "sub").mkdir()
    (data / "sub" / "deep.npz").write_bytes(b"PK\x03\x04")
    (tmp_path / "secret.txt").write_text("the server's own file")
    (data / "link_out").symlink_to(tmp_path / "secret.txt")
    return DataFolder.at(data)


def test_names_inside_the_folder_resolve(folder):
    assert folder.resolve("rec.aedat") == folder.root / "rec.aedat"
    assert folder.resolve(str(folder.root / "rec.aedat")) == folder.root / "rec.aedat"
    assert folder.resolve("sub/deep.npz") == folder.root / "sub" / "deep.npz"
    assert folder.resolve("sub/../rec.aedat") == folder.root / "rec.aedat"
    assert folder.names() == ["rec.aedat"]  # not the symlink that leads out


REFUSED = [
    "{tmp}/secret.txt",  # exists, outside
    "{tmp}/nothing.txt",  # does not exist, outside
    "../secret.txt",
    "../nothing.txt",
    "link_out",  # a symlink inside that points outside
    "sub",  # a folder inside
    "missing.aedat",
    "~/.bashrc",  # not expanded: a name in the folder, which does not exist
    "/etc/passwd",
    "/dev/null",
    "/proc/self/environ",
    "rec.aedat\x00.txt",
    "x" * 5000,
    "",
]


def test_every_refusal_is_the_same_sentence_whatever_the_path(folder, tmp_path):
    messages = set()
    for raw in REFUSED:
        name = raw.format(tmp=tmp_path)
        with pytest.raises(ValueError) as info:
            folder.resolve(name)
        text = str(info.value)
        shown = name.strip() if len(name.strip()) <= 200 else name.strip()[:200] + "…"
        messages.add(text.replace(repr(shown), "NAME"))
        assert "the server's own file" not in text and "bytes" not in text
    assert len(messages) == 1, messages
    (only,) = messages
    assert (
        only
        == "NAME is not a recording in the app's data folder; give one of its names ('rec.aedat') or upload the file"
    )


def test_without_a_data_folder_nothing_is_read_from_the_server(tmp_path):
    off = DataFolder()
    with pytest.raises(ValueError, match="replaying files on the server is off .* upload the recording instead"):
        off.resolve(str(tmp_path))


def test_a_data_dir_that_is_not_a_folder_is_a_clear_error(tmp_path):
    with pytest.raises(ValueError, match=r"--data-dir .*nope is not an existing folder"):
        DataFolder.at(tmp_path / "nope")


def test_scrub_drops_paths_content_and_sizes():
    msg = (
        "/srv/data/x.aedat is truncated: 805 bytes of event data after the 3383-byte header is not a multiple of 8 "
        "(5 trailing bytes); /tmp/evservo-aedat4-abc/recording.aedat4 starts with b'#!AER-DAT9\\r\\n\\x00'"
    )
    out = scrub(msg, {"/srv/data/x.aedat": "x.aedat"})
    assert out.startswith("x.aedat is truncated: … bytes of event data after the …-byte header")
    assert "(… trailing bytes)" in out and "(a server path)" in out and "(content not shown)" in out
    assert not re.search(r"\d{2,}|/srv|/tmp|AER-DAT9", out), out


def test_a_bad_recording_in_the_folder_is_refused_without_server_paths_or_content(tmp_path):
    from evservo.events import DVS128
    from evservo_app.logic.replay_source import load_recording

    data = tmp_path / "data"
    data.mkdir()
    garbage = data / "garbage.aedat"
    garbage.write_bytes(b"SECRET-HEADER-BYTES and more\n" * 10)
    folder = DataFolder.at(data)
    with pytest.raises(ValueError) as info:
        load_recording(folder.resolve("garbage.aedat"), DVS128, name="garbage.aedat")
    shown = scrub(str(info.value), {str(garbage): "garbage.aedat"})
    assert "no known event format" in shown and "garbage.aedat" in shown
    assert "SECRET" not in shown and str(tmp_path) not in shown and os.sep + "tmp" not in shown


def test_the_shared_recordings_are_the_default_when_present():
    from evservo_app.logic.data_folder import PROJECT_DATA_DIR, default_data_dir

    assert PROJECT_DATA_DIR == Path(__file__).resolve().parents[3] / "shared" / "data" / "dvs128"
    assert default_data_dir() == (PROJECT_DATA_DIR if PROJECT_DATA_DIR.is_dir() else None)

@pytest.mark.parametrize("name", ["x" * 300 + ".aedat", "é" * 200 + ".aedat", "<b>" * 90])
def test_an_upload_whose_name_is_too_long_for_a_file_is_kept_and_replays_under_that_name(tmp_path, name):
    """Linux allows 255 bytes a file name: the upload is stored under a shorter one, and the recording
    still carries the name the user gave (what the status shows)."""
    from conftest import SHORT_RECORDING

    from evservo.events import DVS128
    from evservo_app.logic.replay_source import load_recording, save_upload

    if not SHORT_RECORDING.is_file():
        pytest.skip("the real recording is absent")
    path = save_upload(name, SHORT_RECORDING.read_bytes(), tmp_path)
    assert path.parent == tmp_path and len(path.name.encode()) <= 255
    assert sorted(p.name for p in tmp_path.iterdir()) == [path.name]  # the one file, no partial left
    recording = load_recording(path, DVS128, name=name)
    assert recording.name == name and len(recording.events) > 0
