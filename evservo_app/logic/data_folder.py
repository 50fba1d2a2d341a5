"""The one folder whose recordings a browser user may replay from the server, and what they may learn.

Anyone who can open the page can type into "File on the server". Without a limit that field is a
file oracle: whether any path exists, its size, its first bytes. So the app replays server files
only from its data folder (``evservo app --data-dir DIR``; by default the project's shared
recordings, ``../shared/data/dvs128`` beside the checkout, when present; else the field is off):

- :meth:`DataFolder.resolve` takes a name relative to the folder (or an absolute path), resolves
  it — symlinks, ``..`` — and refuses anything that is not a regular file inside the folder. ``~`` is
  not expanded. Every refusal is the same sentence, whatever the reason (missing, outside, a
  folder, a device, an illegal name), so it tells nothing about the server's files.
- :func:`scrub` cleans the message of a recording that failed to load before a browser sees it:
  server paths become the name the user gave, and file content (byte strings) and byte sizes are
  dropped. The full message goes to the server log.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path

PROJECT_DATA_DIR = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "dvs128"
"""The project's shared DVS128 recordings (``../shared/data/dvs128`` beside the checkout)."""
SHOWN_NAMES = 8
"""Recordings named in the hint and in a refusal (the rest are counted)."""
MAX_NAME_CHARS = 200
"""Longest name quoted back in a refusal (characters; longer ones are cut)."""

_BYTES_REPR = re.compile(r"""b'(?:[^'\\]|\\.)*'|b"(?:[^"\\]|\\.)*\"""")
_SIZE = re.compile(r"\b\d[\d,]*(?=(?:-| [a-z]+)? ?bytes?\b|-byte\b)")
_ABS_PATH = re.compile(r"(?<![\w.])/(?:[^\s/:;,'\"()]+/)+[^\s/:;,'\"()]*")


def default_data_dir() -> Path | None:
    """:data:`PROJECT_DATA_DIR` when it exists, else None (server-path replay off)."""
    return PROJECT_DATA_DIR if PROJECT_DATA_DIR.is_dir() else None


@dataclass(frozen=True)
class DataFolder:
    """Where server-path replay may read (``root``, resolved), or nowhere (``root=None``)."""

    root: Path | None = None

    @classmethod
    def at(cls, directory: str | os.PathLike | None) -> DataFolder:
        """The folder ``directory`` (``None``: off); ``ValueError`` when it is not an existing folder."""
        if directory is None:
            return cls(None)
        path = Path(directory).expanduser()  # the operator's own command line: ~ is theirs
        if not path.is_dir():
            raise ValueError(f"--data-dir {directory} is not an existing folder; give the folder of the recordings")
        return cls(path.resolve())

    @property
    def enabled(self) -> bool:
        return self.root is not None

    def names(self) -> list[str]:
        """The regular files directly in the folder that :meth:`resolve` accepts, sorted (what a user may type)."""
        if self.root is None:
            return []
        try:
            entries = [e.name for e in os.scandir(self.root) if not e.name.startswith(".")]
        except OSError:
            return []
        return sorted(n for n in entries if self._inside(self.root / n))

    def _inside(self, candidate: Path) -> Path | None:
        """``candidate`` resolved, when it is a regular file inside the folder; else None."""
        try:
            real = candidate.resolve(strict=True)
            return real if real.is_relative_to(self.root) and real.is_file() else None
        except (OSError, RuntimeError, ValueError):  # missing, a symlink loop, a NUL byte, a name too long
            return None

    def describe(self) -> str:
        """``'a.aedat', 'b.aedat' and 3 more`` — the folder's recordings, for hints and refusals."""
        names = self.names()
        if not names:
            return "no recordings"
        shown = ", ".join(repr(n) for n in names[:SHOWN_NAMES])
        return shown + (f" and {len(names) - SHOWN_NAMES} more" if len(names) > SHOWN_NAMES else "")

    def refusal(self, name: str) -> ValueError:
        """The one refusal for every name that is not a recording in the folder."""
        if self.root is None:
            return ValueError(
                "replaying files on the server is off (the app was started without --data-dir); "
                "upload the recording instead"
            )
        shown = name if len(name) <= MAX_NAME_CHARS else name[:MAX_NAME_CHARS] + "…"
        return ValueError(
            f"{shown!r} is not a recording in the app's data folder; give one of its names ({self.describe()}) "
            "or upload the file"
        )

    def resolve(self, name: str) -> Path:
        """The real path of recording ``name`` (relative to the folder, or absolute inside it)."""
        text = str(name).strip()
        if self.root is None or not text:
            raise self.refusal(text)
        real = self._inside(Path(text) if os.path.isabs(text) else self.root / text)
        if real is None:
            raise self.refusal(text)
        return real

    def shown_name(self, real: Path) -> str:
        """``real`` as the browser may see it: relative to the folder."""
        try:
            return str(real.relative_to(self.root)) if self.root is not None else real.name
        except ValueError:
            return real.name


NO_DATA_FOLDER = DataFolder()
"""Server-path replay off."""


def scrub(message: str, replacements: dict[str, str]) -> str:
    """``message`` fit for a browser: each server path in ``replacements`` (path → shown name) and any
    other absolute path replaced, byte strings (file content) and byte sizes dropped."""
    for path, shown in sorted(replacements.items(), key=lambda kv: -len(kv[0])):
        if path:
            message = message.replace(path, shown)
    message = _BYTES_REPR.sub("(content not shown)", message)
    message = _SIZE.sub("…", message)
    return _ABS_PATH.sub("(a server path)", message)
