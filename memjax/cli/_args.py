"""Argument types of the command line: each checks its value before anything is computed and
names the allowed range in one line (argparse prints it with the usage and exits with 2)."""

from __future__ import annotations

import argparse
import os
import tempfile
from pathlib import Path


class UsageError(Exception):
    """A user mistake found after parsing: printed as one line, exit code 2."""


def positive_int(text: str) -> int:
    """An integer >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1 (got {text!r})") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1 (got {value})")
    return value


def output_folder(text: str) -> Path:
    """A folder that exists or can be created, and can be written to: created now (with its
    parents), and checked by writing and removing a temporary file in it."""
    path = Path(text).expanduser()
    if path.exists() and not path.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r} exists and is not a folder")
    try:
        path.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(dir=path, prefix=".memjax-write-check.")
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        reason = exc.strerror or str(exc)
        raise argparse.ArgumentTypeError(f"cannot write to folder {text!r} ({reason})") from None
    return path
