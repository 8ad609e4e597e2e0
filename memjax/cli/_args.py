"""Argument types of the command line: each checks its value before anything is computed and
names the allowed range in one line (argparse prints it with the usage and exits with 2).

Output folders are checked at parse time but created only after every argument has been
checked (:func:`planned_folder`, then :func:`make_folder` in the command), so that a mistake
anywhere on the command line leaves nothing behind."""

from __future__ import annotations

import argparse
import os
import tempfile
from pathlib import Path


class UsageError(Exception):
    """A user mistake found after parsing: printed as one line, exit code 2."""


def _nearest_existing(path: Path) -> Path:
    """`path` or its nearest ancestor that exists."""
    path = path.absolute()
    while not path.exists() and path != path.parent:
        path = path.parent
    return path


def planned_folder(text: str) -> Path:
    """A folder that exists or can be created, and can be written to, checked without creating
    anything: the folder itself if it exists, else its nearest existing ancestor, must be a
    folder in which a folder can be made (tried with a temporary one, removed at once). The
    command creates it with :func:`make_folder` once all its arguments are checked."""
    path = Path(text).expanduser()
    if path.exists() and not path.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r} exists and is not a folder")
    base = _nearest_existing(path)
    if not base.is_dir():
        raise argparse.ArgumentTypeError(f"cannot create folder {text!r} ({str(base)!r} is "
                                         "not a folder)")
    try:
        os.rmdir(tempfile.mkdtemp(dir=base, prefix=".memjax-write-check."))
    except OSError as exc:
        reason = exc.strerror or str(exc)
        raise argparse.ArgumentTypeError(f"cannot write to folder {text!r} ({reason})") from None
    return path


def make_folder(path: Path) -> Path:
    """Create a folder checked by :func:`planned_folder` (with its parents)."""
    path.mkdir(parents=True, exist_ok=True)
    return path


def bounded_float(low: float, high: float, unit: str = "", *, low_open: bool = True):
    """An argparse type: a finite number in ``(low, high]`` (``[low, high]`` unless
    `low_open`)."""
    left = "(" if low_open else "["
    allowed = f"a number in {left}{low:g}, {high:g}]" + (f" {unit}" if unit else "")

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be {allowed} (got {text!r})") from None
        inside = (value > low if low_open else value >= low) and value <= high
        if not inside:  # NaN fails too
            raise argparse.ArgumentTypeError(f"must be {allowed} (got {text})")
        return value

    return parse


def bounded_int(low: int, high: int):
    """An argparse type: an integer in ``low..high``."""
    allowed = f"an integer in {low}..{high}"

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be {allowed} (got {text!r})") from None
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"must be {allowed} (got {value})")
        return value

    return parse
