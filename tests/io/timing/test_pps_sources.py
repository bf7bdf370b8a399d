"""PPS sources (kernel PPS API layout and decoding, DCD line, simulated) and time-message labels."""

from __future__ import annotations

import ctypes
import datetime as dt
import errno
import fcntl
import os
import shutil
import subprocess
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from pynmeagps import NMEAMessage

from insgps_ros.io.receivers import ubx_encode
from insgps_ros.io.timing import TimingError
from insgps_ros.io.timing import linux_pps as lp
from insgps_ros.io.timing.clocks import MonotonicClock, SimulatedLocalClock, SimWorld
from insgps_ros.io.timing.dcd import DcdPps
from insgps_ros.io.timing.pps import PpsEdge, open_pps_source, parse_pps_spec
from insgps_ros.io.timing.simulated import SimulatedPps
from insgps_ros.io.timing.time_messages import TimeMessageReader
from insgps_ros.nav.gpstime import NS_PER_S, from_unix_ns
from insgps_ros.nav.timing import ClockStatus, DisciplineSettings, Timebase, TimebaseSettings
from insgps_ros.nav.timing.oscillator import OscillatorSettings, PpsFaults

C_LAYOUT = r"""
#include <stdio.h>
#include <stddef.h>
#include <linux/pps.h>
int main(void) {
  printf("ktime %zu %zu %zu\n", sizeof(struct pps_ktime), offsetof(struct pps_ktime, nsec),
         offsetof(struct pps_ktime, flags));
  printf("kinfo %zu %zu %zu %zu\n", sizeof(struct pps_kinfo), offsetof(struct pps_kinfo, assert_tu),
         offsetof(struct pps_kinfo, clear_tu), offsetof(struct pps_kinfo, current_mode));
  printf("kparams %zu %zu %zu\n", sizeof(struct pps_kparams), offsetof(struct pps_kparams, assert_off_tu),
         offsetof(struct pps_kparams, clear_off_tu));
  printf("fdata %zu %zu\n", sizeof(struct pps_fdata), offsetof(struct pps_fdata, timeout));
  printf("ioctl %lu %lu %lu %lu\n", (unsigned long)PPS_GETPARAMS, (unsigned long)PPS_SETPARAMS,
         (unsigned long)PPS_GETCAP, (unsigned long)PPS_FETCH);
  printf("flags %d %d %d %d\n", PPS_CAPTUREASSERT, PPS_CANWAIT, PPS_TSFMT_TSPEC, PPS_TIME_INVALID);
  return 0;
}
"""


def test_kernel_pps_layout_matches_the_system_header(tmp_path: Path) -> None:
    """The ctypes structures and ioctl numbers against linux/pps.h compiled by the machine's gcc."""
    gcc = shutil.which("gcc")
    if gcc is None or not Path("/usr/include/linux/pps.h").is_file():
        pytest.skip("no gcc or no /usr/include/linux/pps.h to compare the layout with")
    src = tmp_path / "layout.c"
    src.write_text(C_LAYOUT)
    subprocess.run([gcc, str(src), "-o", str(tmp_path / "layout")], check=True)
    out = dict(line.split(" ", 1) for line in
               subprocess.run([str(tmp_path / "layout")], capture_output=True, text=True,
                              check=True).stdout.splitlines())
    ours = {
        "ktime": [ctypes.sizeof(lp.PpsKtime), lp.PpsKtime.nsec.offset, lp.PpsKtime.flags.offset],
        "kinfo": [ctypes.sizeof(lp.PpsKinfo), lp.PpsKinfo.assert_tu.offset, lp.PpsKinfo.clear_tu.offset,
                  lp.PpsKinfo.current_mode.offset],
        "kparams": [ctypes.sizeof(lp.PpsKparams), lp.PpsKparams.assert_off_tu.offset,
                    lp.PpsKparams.clear_off_tu.offset],
        "fdata": [ctypes.sizeof(lp.PpsFdata), lp.PpsFdata.timeout.offset],
        "ioctl": [lp.PPS_GETPARAMS, lp.PPS_SETPARAMS, lp.PPS_GETCAP, lp.PPS_FETCH],
        "flags": [lp.PPS_CAPTUREASSERT, lp.PPS_CANWAIT, lp.PPS_TSFMT_TSPEC, lp.PPS_TIME_INVALID],
    }
    for key, values in ours.items():
        assert [int(v) for v in out[key].split()] == values, key


def test_kernel_pps_refuses_what_is_not_a_pps_device(tmp_path: Path) -> None:
    with pytest.raises(TimingError, match="/dev/null: not a PPS device"):
        lp.LinuxPps("/dev/null")
    missing = tmp_path / "pps9"
    with pytest.raises(TimingError, match=f"{missing}: cannot open PPS device"):
        lp.LinuxPps(str(missing))


class _FakePpsDevice:
    """Stands in for the kernel below fcntl.ioctl: answers GETCAP/GETPARAMS/SETPARAMS/FETCH."""

    def __init__(self, caps: int) -> None:
        self.caps = caps
        self.mode = 0
        self.events: list[tuple[int, int]] = []        # (sequence, realtime ns) returned per FETCH

    def ioctl(self, fd: int, request: int, buf: Any, mutate: bool = True) -> int:
        if request == lp.PPS_GETCAP:
            buf.value = self.caps
        elif request == lp.PPS_GETPARAMS:
            buf.mode = self.mode
        elif request == lp.PPS_SETPARAMS:
            assert buf.api_version == lp.PPS_API_VERS_1
            self.mode = buf.mode
        elif request == lp.PPS_FETCH:
            assert buf.timeout.flags == 0 and buf.timeout.sec == 1 and buf.timeout.nsec == 500_000_000
            if not self.events:
                raise OSError(errno.ETIMEDOUT, "Connection timed out")
            seq, real = self.events.pop(0)
            buf.info.assert_sequence = seq
            buf.info.assert_tu.sec, buf.info.assert_tu.nsec = divmod(real, NS_PER_S)
        else:
            raise OSError(errno.ENOTTY, "Inappropriate ioctl for device")
        return 0


def test_kernel_pps_decodes_fetch_and_counts_lost_edges(tmp_path: Path, monkeypatch: pytest.MonkeyPatch
                                                        ) -> None:
    device = tmp_path / "pps0"
    device.write_bytes(b"")
    fake = _FakePpsDevice(lp.PPS_CAPTUREASSERT | lp.PPS_CANWAIT)
    monkeypatch.setattr(fcntl, "ioctl", fake.ioctl)
    pps = lp.LinuxPps(str(device))
    assert fake.mode & lp.PPS_CAPTUREASSERT and fake.mode & lp.PPS_TSFMT_TSPEC
    now_real = time.clock_gettime_ns(time.CLOCK_REALTIME)
    now_mono = time.monotonic_ns()
    fake.events = [(10, now_real - 300_000), (10, now_real - 300_000), (13, now_real + 5_000)]
    first = pps.wait_edge(1.5)
    assert first is not None and first.sequence == 10
    assert abs(first.local_ns - (now_mono - 300_000)) < 5_000_000   # realtime -> monotonic
    assert pps.wait_edge(1.5) is None                               # same sequence: nothing new
    third = pps.wait_edge(1.5)
    assert third is not None and third.sequence == 13 and pps.lost == 2
    assert abs(third.local_ns - first.local_ns - 305_000) < 50_000     # clock pair read twice
    assert pps.wait_edge(1.5) is None                               # timeout
    pps.close()
    without_wait = _FakePpsDevice(lp.PPS_CAPTUREASSERT)
    monkeypatch.setattr(fcntl, "ioctl", without_wait.ioctl)
    with pytest.raises(TimingError, match="PPS_CANWAIT"):
        lp.LinuxPps(str(device))


class _FakeModemPort:
    """A serial port whose DCD line a thread toggles: high for 100 ms every ``period_s``."""

    port = "/dev/ttyFAKE"

    def __init__(self, period_s: float, pulses: int) -> None:
        self.cd = False
        self.rises: list[int] = []
        self._thread = threading.Thread(target=self._run, args=(period_s, pulses), daemon=True)

    def start(self) -> None:
        self._thread.start()

    def _run(self, period_s: float, pulses: int) -> None:
        for _ in range(pulses):
            time.sleep(period_s - 0.1)
            self.rises.append(time.monotonic_ns())
            self.cd = True
            time.sleep(0.1)
            self.cd = False

    def read(self, n: int) -> bytes:
        return b""

    def close(self) -> None:
        pass


def test_dcd_edges_from_a_modem_line() -> None:
    port = _FakeModemPort(0.25, 4)
    pps = DcdPps(port, poll_interval_s=0.0005, use_tiocmiwait=False)
    port.start()
    edges: list[PpsEdge] = []
    while len(edges) < 4:
        edge = pps.wait_edge(1.0)
        assert edge is not None, "an edge was missed"
        edges.append(edge)
    assert [e.sequence for e in edges] == [1, 2, 3, 4]                 # one per rising edge
    delays_ms = [(e.local_ns - r) / 1e6 for e, r in zip(edges, port.rises, strict=True)]
    assert all(-0.1 < d < 20.0 for d in delays_ms), delays_ms
    assert pps.wait_edge(0.2) is None


def test_dcd_on_a_pty_says_it_has_no_modem_lines() -> None:
    master, slave = os.openpty()
    try:
        with pytest.raises(TimingError, match="cannot read the DCD line"):
            DcdPps.open(os.ttyname(slave))
    finally:
        os.close(master)
        os.close(slave)


def test_specs() -> None:
    assert parse_pps_spec("kernel:/dev/pps0") == ("kernel", "/dev/pps0")
    assert parse_pps_spec("dcd:/dev/ttyS0") == ("dcd", "/dev/ttyS0")
    for bad in ("kernel", "gpio:/dev/x", "simulated:/x"):
        with pytest.raises(TimingError, match=f"PPS source '{bad}' not understood"):
            parse_pps_spec(bad)
    with pytest.raises(TimingError, match="needs the simulated world"):
        open_pps_source("simulated")


def test_simulated_pps_live_paced_with_outage() -> None:
    """At 20x real time: edges every 50 ms, on the simulated oscillator, none during the outage."""
    epoch = 2320 * 604_800 * NS_PER_S + 100 * NS_PER_S
    world = SimWorld(epoch, time.monotonic_ns(), 20.0, OscillatorSettings(pps_jitter_sigma_ns=1000.0))
    clock = SimulatedLocalClock(world)
    pps = SimulatedPps(world, PpsFaults(outages_s=[(3.0, 2.0)]), clock)
    got = []
    t_end = time.monotonic() + 0.45                     # 9 simulated seconds
    while time.monotonic() < t_end:
        edge = pps.wait_edge(0.1)
        if edge is not None:
            got.append(edge)
    true = [clock.true_at(e.local_ns) for e in got]
    seconds = [round((t - epoch) / NS_PER_S) for t in true]
    assert 3 not in seconds and 4 not in seconds
    assert {1, 2, 5, 6, 7} <= set(seconds)
    assert all(abs(t - (epoch + s * NS_PER_S)) < 10_000 for t, s in zip(true, seconds, strict=True))


def _nmea(identity: str, **fields: Any) -> bytes:
    return bytes(NMEAMessage("GN", identity, 0, **fields).serialize())


def test_time_labels_from_tim_tp_zda_rmc_among_garbage() -> None:
    reader = TimeMessageReader(MonotonicClock(), leap_seconds=18)
    pulse = 2320 * 604_800 * NS_PER_S + 3600 * NS_PER_S
    when = dt.datetime(2024, 6, 24, 8, 20, 7, tzinfo=dt.UTC)
    data = (b"\x00junk" + ubx_encode.tim_tp(pulse, 12e-9) + b"$GPXXX,bad*00\r\n"
            + _nmea("ZDA", time=when.time(), day=24, month=6, year=2024, ltzh="00", ltzn="00")
            + _nmea("RMC", time=when.time(), date=when.date(), status="A", lat=35.1, NS="N", lon=136.9,
                    EW="E", spd=0.0, cog=0.0, posMode="A"))
    labels = reader.feed(data, arrival_local_ns=123)
    assert [(x.message, x.kind) for x in labels] == [("TIM-TP", "next_edge"), ("ZDA", "previous_edge"),
                                                     ("RMC", "previous_edge")]
    assert labels[0].gps_ns == pulse and labels[0].quantization_error_s == pytest.approx(12e-9)
    utc_ns = int(when.timestamp()) * NS_PER_S
    assert labels[1].gps_ns == labels[2].gps_ns == from_unix_ns(utc_ns, 18)
    assert all(x.arrival_local_ns == 123 for x in labels)


def test_time_labels_from_a_real_receiver_capture(shared_data: Path) -> None:
    """pygpsdata-nmea4.log (pynmeagps test suite): GNRMC and GNZDA of 2021-03-06 10:36:07 UTC."""
    reader = TimeMessageReader(MonotonicClock(), leap_seconds=18)
    labels = reader.feed((shared_data / "receivers/nmea/pygpsdata-nmea4.log").read_bytes())
    expected = from_unix_ns(int(dt.datetime(2021, 3, 6, 10, 36, 7, tzinfo=dt.UTC).timestamp()) * NS_PER_S, 18)
    assert {x.message for x in labels} == {"RMC", "ZDA"}
    assert all(x.gps_ns == expected for x in labels)


def test_simulated_receiver_tim_tp_and_simulated_pps_lock_a_timebase() -> None:
    """Offline end to end: TIM-TP bytes (as the simulated receiver writes them) label simulated edges."""
    epoch = 2320 * 604_800 * NS_PER_S
    world = SimWorld(epoch, 0, 1.0, OscillatorSettings(pps_jitter_sigma_ns=20_000.0))
    clock = SimulatedLocalClock(world)
    reader = TimeMessageReader(clock)
    tb = Timebase(TimebaseSettings(discipline=DisciplineSettings(pps_jitter_sigma_ns=20_000.0)))
    from insgps_ros.nav.timing.oscillator import pps_edges

    errors = []
    for gps, local in pps_edges(clock.oscillator, 1, 120):
        for label in reader.feed(ubx_encode.tim_tp(gps), clock.local_at(gps - 700_000_000)):
            tb.on_time_pulse(label.arrival_local_ns, label.gps_ns, label.quantization_error_s)
        tb.on_edge(local)
        probe = gps + 400_000_000
        errors.append(tb.estimate().gps_ns(clock.local_at(probe)) - probe)
    assert tb.status(clock.local_at(epoch + 120 * NS_PER_S)) is ClockStatus.LOCKED
    assert np.max(np.abs(errors[20:])) < 50_000
