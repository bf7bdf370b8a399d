"""Outputs that are complete or absent: write to a temporary file, rename when the work succeeded.

:func:`atomic_output` is what every command writes its results through (trajectory CSVs, RINEX,
calibration YAML, IMU CSV): a run that fails, is interrupted (Ctrl-C) or finds nothing to write
leaves no file that looks like a result, and an existing file of that name is kept untouched
until the new one is complete. The temporary file sits next to the target (same file system, so
the rename is atomic) as ``.<name>.partial``.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from pathlib import Path
from typing import IO, BinaryIO, TextIO

from insgps_ros.io.errors import DataError


def check_output_path(path: Path) -> Path:
    """Refuse, before any work, an output that cannot be written: a folder, or a missing folder."""
    path = Path(path)
    if path.is_dir():
        raise DataError(f"{path}: is a folder; give a file name")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise DataError(f"{path}: folder {parent} does not exist")
    if not os.access(parent, os.W_OK):
        raise DataError(f"{path}: folder {parent} is not writable")
    return path


def partial_path(path: Path) -> Path:
    return path.with_name(f".{path.name}.partial")


@contextlib.contextmanager
def atomic_output(path: Path) -> Iterator[TextIO]:
    """``with atomic_output(path) as fh: ...``: ``path`` appears only if the block completes."""
    path = check_output_path(Path(path))
    tmp = partial_path(path)
    try:
        fh = open(tmp, "w", encoding="utf-8", newline="")  # noqa: SIM115 -- closed below
    except OSError as err:
        raise DataError(f"{path}: cannot write: {err.strerror or err}") from err
    with _replace_on_success(tmp, path, fh):
        yield fh


@contextlib.contextmanager
def atomic_binary_output(path: Path) -> Iterator[BinaryIO]:
    """:func:`atomic_output` for bytes."""
    path = check_output_path(Path(path))
    tmp = partial_path(path)
    try:
        fh = open(tmp, "wb")  # noqa: SIM115 -- closed below
    except OSError as err:
        raise DataError(f"{path}: cannot write: {err.strerror or err}") from err
    with _replace_on_success(tmp, path, fh):
        yield fh


@contextlib.contextmanager
def _replace_on_success(tmp: Path, path: Path, fh: IO[str] | IO[bytes]) -> Iterator[None]:
    try:
        with fh:
            yield
        os.replace(tmp, path)
    except OSError as err:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise DataError(f"{path}: cannot write: {err.strerror or err}") from err
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise
