"""Open a RINEX file or byte stream, plain or compressed, as a stream of text lines.

The source is a path or any binary stream with ``read(n)`` (a pipe, a socket file, ``BytesIO``);
a stream is read forward only and is not closed here. Memory stays constant in the file length.
Compression is recognised by content (magic bytes), not by the file name:

- gzip (``.gz``) and bzip2 (``.bz2``): streamed with the standard library.
- zip (``.zip``): the archive's single member is streamed (an archive with several files is
  refused: which one would the user mean?). A zip arriving on a non-seekable stream is first
  spooled to a temporary file (the zip directory is at its end).
- Unix compress (``.Z``): decompressed in memory with ``ncompress`` (a hatanaka dependency); it has
  no streaming decoder. ``.Z`` files are daily RINEX files of a few MB at most.
- Hatanaka compact RINEX (``.crx``/``.##d``, first line "CRINEX VERS   / TYPE"): piped through the
  ``crx2rnx`` program that the ``hatanaka`` package ships, reading its output as it comes, so a
  large file is never held whole. The child reads a real file: a plain file is given to it
  directly; anything else (a stream, an outer gzip layer) is spooled to a temporary file first.

Line numbers in errors refer to the decompressed RINEX text (for Hatanaka input: the text
``crx2rnx`` writes). Lines are decoded as Latin-1 (never fails; RINEX is ASCII) with universal
newlines.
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

Source = str | Path | IO[bytes]


def source_name(source: Source) -> str:
    """What error messages call the source: its path, or the stream's name."""
    if isinstance(source, (str, Path)):
        return str(source)
    name = getattr(source, "name", None)
    return str(name) if isinstance(name, (str, Path)) else f"<{type(source).__name__} stream>"


def _prefixed(prefix: bytes, rest: IO[bytes]) -> IO[bytes]:
    return cast(IO[bytes], io.BufferedReader(_Prefixed(prefix, rest)))


def _outer_stream(source: Source, name: str, stack: ExitStack) -> tuple[IO[bytes], bool]:
    """The source's bytes with any general-purpose compression removed, and whether that is the
    plain, seekable file itself (usable as a child's stdin)."""
    if isinstance(source, (str, Path)):
        path = Path(source)
        raw: IO[bytes] = stack.enter_context(path.open("rb"))
    else:
        raw = source
    magic = raw.read(4)
    plain_file = isinstance(source, (str, Path))
    if plain_file:
        raw.seek(0)
    else:
        raw = _prefixed(magic, raw)
    if magic.startswith(_GZIP):
        return _closing(gzip.GzipFile(fileobj=raw, mode="rb"), stack), False
    if magic.startswith(_BZIP2):
        return _closing(bz2.BZ2File(raw, "rb"), stack), False
    if magic.startswith(_ZIP):
        if not plain_file:
            spool = stack.enter_context(tempfile.TemporaryFile())  # noqa: SIM115 (closed by stack)
            shutil.copyfileobj(raw, spool)
            spool.seek(0)
            raw = cast(IO[bytes], spool)
        archive = stack.enter_context(zipfile.ZipFile(raw))
        names = [n for n in archive.namelist() if not n.endswith("/")]
        if len(names) != 1:
            raise DataError(f"{name}: zip archive holds {len(names)} files {names[:5]}; "
                            "expected exactly one RINEX file")
        return stack.enter_context(archive.open(names[0])), False
    if magic.startswith(_LZW):
        import ncompress  # type: ignore[import-untyped]  # lazily: only .Z files need it

        try:
            return io.BytesIO(ncompress.decompress(raw.read())), False
        except Exception as err:   # ncompress raises bare ValueError/RuntimeError variants
            raise DataError(f"{name}: bad Unix-compress (.Z) data: {err}") from err
    return raw, plain_file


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
def open_rinex_text(source: Source) -> Iterator[Iterator[str]]:
    """Context manager giving the lines of a RINEX source without line endings.

    Raises DataError (naming the source) when it cannot be opened or decompressed.
    """
    name = source_name(source)
    with ExitStack() as stack:
        try:
            outer, plain_file = _outer_stream(source, name, stack)
            peek = outer.read(1024)
        except (OSError, zipfile.BadZipFile, EOFError) as err:
            raise DataError(f"{name}: cannot read: {err}") from err
        first_line = peek.split(b"\n", 1)[0].decode("latin-1")
        if first_line[60:80].rstrip() == _CRINEX_LABEL.rstrip():
            if plain_file:   # the child reads the file itself, through its own descriptor
                lines = _hatanaka_lines(name, Path(cast(str | Path, source)), b"")
            else:
                lines = _hatanaka_lines(name, outer, peek)
            stack.callback(lines.close)   # ends crx2rnx when the reader stops early
            yield lines
            return
        text = io.TextIOWrapper(_prefixed(peek, outer), encoding="latin-1", newline=None)
        yield _lines(text, name)


def _lines(text: IO[str], name: str) -> Iterator[str]:
    try:
        for line in text:
            yield line.rstrip("\n")
    except (OSError, EOFError, zipfile.BadZipFile) as err:
        raise DataError(f"{name}: cannot read (truncated or corrupt compressed data?): {err}") from err


def _hatanaka_lines(name: str, outer: IO[bytes] | Path, peek: bytes) -> Generator[str, None, None]:
    """Stream crx2rnx's output; its stdin must be a real file: a path, or a spooled copy of
    ``peek`` + the rest of ``outer``."""
    with ExitStack() as stack:
        if isinstance(outer, Path):
            stdin: IO[bytes] = stack.enter_context(outer.open("rb"))
        else:
            stdin = stack.enter_context(tempfile.TemporaryFile())
            stdin.write(peek)
            shutil.copyfileobj(outer, stdin)
            stdin.seek(0)
        err_file = stack.enter_context(tempfile.TemporaryFile())
        proc = subprocess.Popen([_crx2rnx_executable(), "-"], stdin=stdin,
                                stdout=subprocess.PIPE, stderr=err_file)
        try:
            assert proc.stdout is not None
            text = io.TextIOWrapper(proc.stdout, encoding="latin-1", newline=None)
            yield from _lines(text, name)
            code = proc.wait()
            if code not in (0, 2):   # crx2rnx: 2 = warnings only
                err_file.seek(0)
                message = err_file.read().decode("latin-1").strip()
                raise DataError(f"{name}: Hatanaka decompression failed (crx2rnx exit {code}): "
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
