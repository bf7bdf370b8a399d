"""The Linux kernel PPS API (``/dev/ppsN``, RFC 2783 as implemented by ``linux/pps.h``) via ioctl.

Written with ctypes against the structures of ``include/uapi/linux/pps.h`` (PPS_VERSION 5.3.6):

    struct pps_ktime   { __s64 sec; __s32 nsec; __u32 flags; }                         16 bytes
    struct pps_kinfo   { __u32 assert_sequence, clear_sequence; struct pps_ktime assert_tu,
                         clear_tu; int current_mode; }                                  48 bytes (padded)
    struct pps_kparams { int api_version; int mode; struct pps_ktime assert_off_tu,
                         clear_off_tu; }                                                40 bytes
    struct pps_fdata   { struct pps_kinfo info; struct pps_ktime timeout; }             64 bytes

and the ioctls ``PPS_GETPARAMS _IOR('p', 0xa1, struct pps_kparams *)``, ``PPS_SETPARAMS _IOW(.., 0xa2,
..)``, ``PPS_GETCAP _IOR(.., 0xa3, int *)``, ``PPS_FETCH _IOWR(.., 0xa4, struct pps_fdata *)``. Note
the header encodes the size of a *pointer* in these numbers, not of the structure (a known quirk the
kernel keeps for ABI compatibility); :func:`ioc` reproduces ``_IOC``. A test compiles a C program
against the machine's header, when there is one, and compares every size, offset and number.

PPS_FETCH with a timeout waits for the next event (PPS_CANWAIT); its timestamps are CLOCK_REALTIME
and are moved to CLOCK_MONOTONIC at once (:func:`~.clocks.monotonic_from_realtime_ns`), so an NTP
step of the system time cannot step the disciplined clock. The assert sequence number tells lost
edges. Opening needs read access to the device (group ``dialout`` or a udev rule); the source is
bound to the device, e.g. by ``ldattach 18 /dev/ttyS0`` (the PPS line discipline) or a
``pps-gpio`` device-tree overlay. Not tried here on a real device (none on the build machines).
"""

from __future__ import annotations

import ctypes
import errno
import fcntl
import os
from typing import Any

from insgps_ros.io.timing.clocks import monotonic_from_realtime_ns
from insgps_ros.io.timing.errors import TimingError
from insgps_ros.io.timing.pps import PpsEdge

PPS_CAPTUREASSERT = 0x01
PPS_CAPTURECLEAR = 0x02
PPS_OFFSETASSERT = 0x10
PPS_CANWAIT = 0x100
PPS_TSFMT_TSPEC = 0x1000
PPS_TIME_INVALID = 1 << 0
PPS_API_VERS_1 = 1

_IOC_NRBITS, _IOC_TYPEBITS, _IOC_SIZEBITS = 8, 8, 14
_IOC_NRSHIFT = 0
_IOC_TYPESHIFT = _IOC_NRSHIFT + _IOC_NRBITS
_IOC_SIZESHIFT = _IOC_TYPESHIFT + _IOC_TYPEBITS
_IOC_DIRSHIFT = _IOC_SIZESHIFT + _IOC_SIZEBITS
_IOC_WRITE, _IOC_READ = 1, 2


def ioc(direction: int, kind: str, number: int, size: int) -> int:
    """``_IOC(dir, type, nr, size)`` of ``asm-generic/ioctl.h`` (x86, arm, arm64, riscv)."""
    return ((direction << _IOC_DIRSHIFT) | (ord(kind) << _IOC_TYPESHIFT) | (number << _IOC_NRSHIFT)
            | (size << _IOC_SIZESHIFT))


_PTR = ctypes.sizeof(ctypes.c_void_p)
PPS_GETPARAMS = ioc(_IOC_READ, "p", 0xA1, _PTR)
PPS_SETPARAMS = ioc(_IOC_WRITE, "p", 0xA2, _PTR)
PPS_GETCAP = ioc(_IOC_READ, "p", 0xA3, _PTR)
PPS_FETCH = ioc(_IOC_READ | _IOC_WRITE, "p", 0xA4, _PTR)


class PpsKtime(ctypes.Structure):
    _fields_ = (("sec", ctypes.c_int64), ("nsec", ctypes.c_int32), ("flags", ctypes.c_uint32))


class PpsKinfo(ctypes.Structure):
    _fields_ = (("assert_sequence", ctypes.c_uint32), ("clear_sequence", ctypes.c_uint32),
                ("assert_tu", PpsKtime), ("clear_tu", PpsKtime), ("current_mode", ctypes.c_int))


class PpsKparams(ctypes.Structure):
    _fields_ = (("api_version", ctypes.c_int), ("mode", ctypes.c_int), ("assert_off_tu", PpsKtime),
                ("clear_off_tu", PpsKtime))


class PpsFdata(ctypes.Structure):
    _fields_ = (("info", PpsKinfo), ("timeout", PpsKtime))


def _ioctl(fd: int, request: int, buf: Any, device: str, what: str) -> None:
    try:
        fcntl.ioctl(fd, request, buf, True)
    except OSError as err:
        if err.errno == errno.ENOTTY:
            raise TimingError(f"{device}: not a PPS device ({what}: {err.strerror})") from err
        raise TimingError(f"{device}: {what} failed: {err.strerror}") from err


class LinuxPps:
    """Assert edges of one ``/dev/ppsN``; :meth:`wait_edge` returns each new one once."""

    def __init__(self, device: str, *, capture_clear: bool = False) -> None:
        self.name = f"kernel:{device}"
        self.device = device
        self.lost = 0
        try:
            self._fd = os.open(device, os.O_RDWR)
        except OSError as err:
            raise TimingError(f"{device}: cannot open PPS device: {err.strerror}") from err
        try:
            caps = ctypes.c_int(0)
            _ioctl(self._fd, PPS_GETCAP, caps, device, "PPS_GETCAP")
            self.capabilities = caps.value
            wanted = PPS_CAPTURECLEAR if capture_clear else PPS_CAPTUREASSERT
            if not self.capabilities & wanted:
                raise TimingError(f"{device}: cannot capture {'clear' if capture_clear else 'assert'} "
                                  f"edges (capabilities 0x{self.capabilities:x})")
            if not self.capabilities & PPS_CANWAIT:
                raise TimingError(f"{device}: the driver cannot wait for events (no PPS_CANWAIT)")
            params = PpsKparams()
            _ioctl(self._fd, PPS_GETPARAMS, params, device, "PPS_GETPARAMS")
            params.api_version = PPS_API_VERS_1
            params.mode = (params.mode & ~(PPS_CAPTUREASSERT | PPS_CAPTURECLEAR)) | wanted | PPS_TSFMT_TSPEC
            _ioctl(self._fd, PPS_SETPARAMS, params, device, "PPS_SETPARAMS")
        except TimingError:
            os.close(self._fd)
            raise
        self._clear = capture_clear
        self._last_sequence: int | None = None

    def fetch(self, timeout_s: float) -> PpsKinfo | None:
        """One PPS_FETCH: the latest event data after waiting up to ``timeout_s``; None on timeout."""
        data = PpsFdata()
        data.timeout.sec = int(timeout_s)
        data.timeout.nsec = int((timeout_s - int(timeout_s)) * 1e9)
        data.timeout.flags = 0
        try:
            fcntl.ioctl(self._fd, PPS_FETCH, data, True)
        except OSError as err:
            if err.errno in (errno.ETIMEDOUT, errno.EINTR):
                return None
            raise TimingError(f"{self.device}: PPS_FETCH failed: {err.strerror}") from err
        info: PpsKinfo = data.info
        return info

    def wait_edge(self, timeout_s: float) -> PpsEdge | None:
        info = self.fetch(timeout_s)
        if info is None:
            return None
        sequence = int(info.clear_sequence if self._clear else info.assert_sequence)
        stamp = info.clear_tu if self._clear else info.assert_tu
        if sequence == self._last_sequence or (stamp.sec == 0 and stamp.nsec == 0):
            return None                               # no new event (woken for another reason)
        if self._last_sequence is not None:
            self.lost += max(0, (sequence - self._last_sequence) % 2**32 - 1)
        self._last_sequence = sequence
        realtime_ns = int(stamp.sec) * 1_000_000_000 + int(stamp.nsec)
        return PpsEdge(monotonic_from_realtime_ns(realtime_ns), sequence, self.name)

    def close(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1
