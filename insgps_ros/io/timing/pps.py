"""PPS sources: one protocol, three kinds, chosen by a spec string in config (``timebase.pps_source``).

    simulated            edges of the simulated oscillator (:mod:`.simulated`), paced by the shared world
    kernel:/dev/pps0     the Linux kernel PPS API (:mod:`.linux_pps`): timestamps taken in the interrupt
    dcd:/dev/ttyS0       the DCD line of a serial port via pyserial (:mod:`.dcd`): timestamps taken by
                         a thread woken on the modem-status change (tens of µs of jitter)

:meth:`PpsSource.wait_edge` blocks up to ``timeout_s`` and returns the next edge or None; the node
runs it in a thread. ``lost`` counts edges the source itself knows were lost (the kernel's sequence
numbers jump); the timebase counts missing seconds independently.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

from insgps_ros.io.timing.errors import TimingError

if TYPE_CHECKING:
    from insgps_ros.io.timing.clocks import SimulatedLocalClock, SimWorld
    from insgps_ros.nav.timing.oscillator import PpsFaults


@dataclass(frozen=True, slots=True)
class PpsEdge:
    local_ns: int                 # CLOCK_MONOTONIC (or the simulated oscillator) at the edge
    sequence: int                 # the source's own edge counter
    source: str


class PpsSource(Protocol):
    name: str
    lost: int

    def wait_edge(self, timeout_s: float) -> PpsEdge | None: ...

    def close(self) -> None: ...


PPS_KINDS = ("simulated", "kernel", "dcd")


def parse_pps_spec(spec: str) -> tuple[str, str]:
    """``(kind, device)``; TimingError naming the spec when it is not understood."""
    kind, _, device = spec.partition(":")
    if kind == "simulated" and not device:
        return kind, ""
    if kind in ("kernel", "dcd") and device:
        return kind, device
    raise TimingError(f"PPS source {spec!r} not understood; expected simulated, kernel:/dev/ppsN or "
                      "dcd:/dev/ttyXX")


def open_pps_source(spec: str, *, world: SimWorld | None = None, clock: SimulatedLocalClock | None = None,
                    faults: PpsFaults | None = None, dcd_baud: int = 9600, dcd_invert: bool = False,
                    capture_clear: bool = False) -> PpsSource:
    """Open the source a spec names; ``world`` (and the process's simulated clock) for ``simulated``."""
    kind, device = parse_pps_spec(spec)
    if kind == "simulated":
        from insgps_ros.io.timing.simulated import SimulatedPps

        if world is None:
            raise TimingError("PPS source 'simulated' needs the simulated world (run with --simulate)")
        return SimulatedPps(world, faults, clock)
    if kind == "kernel":
        from insgps_ros.io.timing.linux_pps import LinuxPps

        return LinuxPps(device, capture_clear=capture_clear)
    from insgps_ros.io.timing.dcd import DcdPps

    return DcdPps.open(device, dcd_baud, invert=dcd_invert)
