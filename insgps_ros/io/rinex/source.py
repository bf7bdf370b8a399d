"""Open a RINEX file, plain or compressed, as a stream of text lines (constant memory).

Compression is recognised by content (magic bytes), not by the file name:

- gzip (``.gz``) and bzip2 (``.bz2``): streamed with the standard library.
- zip (``.zip``): the archive's single member is streamed; an archive holding several files is
  refused (which one would the user mean?).
- Unix compress (``.Z``): decompressed in memory with ``ncompress`` (a georinex/hatanaka
  dependency); it has no streaming decoder. ``.Z`` files are daily RINEX of a few MB at most.
- Hatanaka compact RINEX (``.crx``/``.##d``, first line "CRINEX VERS   / TYPE"): piped through the
  ``crx2rnx`` program that the ``hatanaka`` package ships, reading its output as it comes, so a
  large file is never held whole. An outer gzip/zip/... layer is first spooled to a temporary file.

Line numbers given in errors refer to the decompressed RINEX text (for Hatanaka input: the text
``crx2rnx`` writes, whose header and epoch lines match the original RINEX).
Lines are decoded as Latin-1 (never fails; RINEX is ASCII) with universal newlines.
"""

from __future__ import annotations

import bz2
import gzip
import io
import shutil
import subprocess
import tempfile
import zipfile
from collections.abc import Generator, Iterator
from contextlib import ExitStack, contextmanager
from importlib import resources
from pathlib import Path
from typing import IO, cast

from insgps_ros.io.errors import DataError

_GZIP = b"\x1f\x8b"
_LZW = b"\x1f\x9d"
_BZIP2 = b"BZh"
_ZIP = b"PK\x03\x04"
_CRINEX_LABEL = "CRINEX VERS   / TYPE"


def _outer_stream(path: Path, stack: ExitStack) -> IO[bytes]:
    """The file's bytes with any general-purpose compression removed."""
    raw = stack.enter_context(path.open("rb"))
    magic = raw.read(4)
    raw.seek(0)
    if magic.startswith(_GZIP):
        return _closing(gzip.GzipFile(fileobj=raw, mode="rb"), stack)
    if magic.startswith(_BZIP2):
        return _closing(bz2.BZ2File(raw, "rb"), stack)
    if magic.startswith(_ZIP):
        archive = stack.enter_context(zipfile.ZipFile(raw))
        names = [n for n in archive.namelist() if not n.endswith("/")]
        if len(names) != 1:
            raise DataError(f"{path}: zip archive holds {len(names)} files {names[:5]}; "
                            "expected exactly one RINEX file")
        return stack.enter_context(archive.open(names[0]))
    if magic.startswith(_LZW):
        import ncompress  # type: ignore[import-untyped]  # lazily: only .Z files need it

        try:
            return io.BytesIO(ncompress.decompress(raw))
        except Exception as err:   # ncompress raises bare ValueError/RuntimeError variants
            raise DataError(f"{path}: bad Unix-compress (.Z) data: {err}") from err
    return raw


def _closing(stream: gzip.GzipFile | bz2.BZ2File, stack: ExitStack) -> IO[bytes]:
    stack.callback(stream.close)
    return cast(IO[bytes], stream)


def _crx2rnx_executable() -> str:
    try:
        exe = resources.files("hatanaka.bin").joinpath("crx2rnx")
    except ModuleNotFoundError as err:
        raise DataError("Hatanaka-compressed RINEX needs the 'hatanaka' package") from err
    return str(exe)


@contextmanager
def open_rinex_text(path: str | Path) -> Iterator[Iterator[str]]:
    """Context manager giving the lines of a RINEX file without line endings.

    Raises DataError (naming the file) when it cannot be opened or decompressed.
    """
    path = Path(path)
    with ExitStack() as stack:
        try:
            outer = _outer_stream(path, stack)
            peek = outer.read(1024)
        except (OSError, zipfile.BadZipFile, EOFError) as err:
            raise DataError(f"{path}: cannot read: {err}") from err
        first_line = peek.split(b"\n", 1)[0].decode("latin-1")
        if first_line[60:80].rstrip() == _CRINEX_LABEL.rstrip():
            lines = _hatanaka_lines(path, outer, peek)
            stack.callback(lines.close)   # kills crx2rnx when the reader stops early
            yield lines
            return
        body = io.BufferedReader(_Prefixed(peek, outer))
        text = io.TextIOWrapper(body, encoding="latin-1", newline=None)
        yield _lines(text, path)


def _lines(text: IO[str], path: Path) -> Iterator[str]:
    try:
        for line in text:
            yield line.rstrip("\n")
    except (OSError, EOFError, zipfile.BadZipFile) as err:
        raise DataError(f"{path}: cannot read (truncated or corrupt compressed data?): {err}") from err


def _hatanaka_lines(path: Path, outer: IO[bytes], peek: bytes) -> Generator[str, None, None]:
    """Stream crx2rnx's output. The child reads a real file, so the input is spooled first."""
    with tempfile.TemporaryFile() as spool, tempfile.TemporaryFile() as err_file:
        spool.write(peek)
        shutil.copyfileobj(outer, spool)
        spool.seek(0)
        proc = subprocess.Popen([_crx2rnx_executable(), "-"], stdin=spool,
                                stdout=subprocess.PIPE, stderr=err_file)
        try:
            assert proc.stdout is not None
            text = io.TextIOWrapper(proc.stdout, encoding="latin-1", newline=None)
            yield from _lines(text, path)
            code = proc.wait()
            if code not in (0, 2):   # crx2rnx: 2 = warnings only
                err_file.seek(0)
                message = err_file.read().decode("latin-1").strip()
                raise DataError(f"{path}: Hatanaka decompression failed (crx2rnx exit {code}): "
                                f"{message}")
        finally:
            if proc.poll() is None:
                proc.kill()
            proc.wait()
            if proc.stdout is not None:
                proc.stdout.close()


class _Prefixed(io.RawIOBase):
    """A byte stream with already-read bytes put back in front."""

    def __init__(self, prefix: bytes, rest: IO[bytes]) -> None:
        self._prefix = prefix
        self._rest = rest

    def readable(self) -> bool:
        return True

    def readinto(self, buffer: bytearray | memoryview) -> int:  # type: ignore[override]
        view = memoryview(buffer)
        if self._prefix:
            n = min(len(view), len(self._prefix))
            view[:n] = self._prefix[:n]
            self._prefix = self._prefix[n:]
            return n
        data = self._rest.read(len(view))
        view[:len(data)] = data
        return len(data)
