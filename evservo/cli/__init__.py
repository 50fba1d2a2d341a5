"""The ``evservo`` command line (``python -m evservo.cli``); the installed command adds ``evservo app``."""

from .main import build_parser, main

__all__ = ["build_parser", "main"]
