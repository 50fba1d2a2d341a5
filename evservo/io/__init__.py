"""Readers of event files. Each reader returns validated :data:`evservo.events.EVENT_DTYPE` arrays."""

from .aedat2 import Aedat2Header, iter_aedat2, read_aedat2, read_aedat2_header
from .aedat4 import iter_aedat4, read_aedat4, write_aedat4
from .atomic import atomic_write
from .npz import read_npz, write_npz
from .open import FORMATS, EventSource, detect_format, open_events, write_events

__all__ = ["Aedat2Header", "iter_aedat2", "read_aedat2", "read_aedat2_header"]
__all__ += [
    "EventSource",
    "FORMATS",
    "atomic_write",
    "detect_format",
    "iter_aedat4",
    "open_events",
    "read_aedat4",
    "read_npz",
    "write_aedat4",
    "write_events",
    "write_npz",
]
