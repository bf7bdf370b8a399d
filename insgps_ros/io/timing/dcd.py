"""PPS on the DCD line of a serial port (the classic GPS-on-RS-232 wiring), read with pyserial.

A thread-free design: :meth:`DcdPps.wait_edge` blocks in ``TIOCMIWAIT`` (Linux: sleep until a modem
line changes; the timestamp is taken when the kernel wakes the caller, tens of µs after the edge)
and falls back to polling ``Serial.cd`` every ``poll_interval_s`` where the driver lacks it (USB
adapters without modem-status interrupts; the jitter is then the poll interval). The rising edge
(DCD asserted) is the pulse unless ``invert`` is set.

The same port usually carries the receiver's NMEA (ZDA/RMC) or UBX: :meth:`read` gives its bytes to
a :class:`~insgps_ros.io.timing.time_messages.TimeMessageReader`, one ``Serial`` object for both.
"""

from __future__ import annotations

import fcntl
import struct
import termios
import threading
import time
from typing import Any

from insgps_ros.io.timing.errors import TimingError
from insgps_ros.io.timing.pps import PpsEdge

TIOCMIWAIT = getattr(termios, "TIOCMIWAIT", 0x545C)
TIOCM_CD = getattr(termios, "TIOCM_CD", getattr(termios, "TIOCM_CAR", 0x040))


class DcdPps:
    """Edges of the DCD line of ``port`` (a ``serial.Serial``, or anything with ``cd`` and ``fileno``)."""

    def __init__(self, port: Any, *, invert: bool = False, poll_interval_s: float = 0.001,
                 use_tiocmiwait: bool = True) -> None:
        self.port = port
        self.name = f"dcd:{getattr(port, 'port', None) or getattr(port, 'name', 'serial')}"
        self.lost = 0
        self.invert = invert
        self.poll_interval_s = poll_interval_s
        self._sequence = 0
        self._read_lock = threading.Lock()
        self._wait = use_tiocmiwait and hasattr(port, "fileno")
        try:
            self._level = self._dcd()
        except (OSError, ValueError) as err:
            raise TimingError(f"{self.name}: cannot read the DCD line: {err}") from err

    @classmethod
    def open(cls, device: str, baud: int = 9600, *, invert: bool = False) -> DcdPps:
        import serial

        try:
            port = serial.Serial(device, baudrate=baud, timeout=0.05)
        except (serial.SerialException, OSError) as err:
            raise TimingError(f"dcd:{device}: cannot open serial port: {err}") from err
        return cls(port, invert=invert)

    def _dcd(self) -> bool:
        return bool(self.port.cd) != self.invert

    def _asserted_edge(self, level: bool) -> PpsEdge | None:
        stamp = time.monotonic_ns()
        rising = level and not self._level
        self._level = level
        if not rising:
            return None
        self._sequence += 1
        return PpsEdge(stamp, self._sequence, self.name)

    def wait_edge(self, timeout_s: float) -> PpsEdge | None:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self._wait:
                if not self._block_for_change():
                    self._wait = False          # the driver has no TIOCMIWAIT: poll from now on
                    continue
            else:
                time.sleep(self.poll_interval_s)
            try:
                level = self._dcd()
            except (OSError, ValueError) as err:
                raise TimingError(f"{self.name}: DCD read failed: {err}") from err
            edge = self._asserted_edge(level)
            if edge is not None:
                return edge
        return None

    def _block_for_change(self) -> bool:
        """TIOCMIWAIT. It has no timeout: when the pulses stop it blocks until they return, so the node
        calls it from a daemon thread and runs holdover from its own timer, never from this call."""
        try:
            fcntl.ioctl(self.port.fileno(), TIOCMIWAIT, struct.pack("I", TIOCM_CD))
        except OSError:
            return False
        return True

    def read(self, n: int) -> bytes:
        with self._read_lock:
            return bytes(self.port.read(n))

    def close(self) -> None:
        self.port.close()
