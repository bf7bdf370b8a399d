"""The simulated receivers of ``insgps run --simulate``: real UBX and RTCM 3 bytes, paced by the world.

Not a ROS node: simulated *hardware*. From the run's simulation.yaml (and the config folder's
receiver_sim.yaml, gnss_sim.yaml, gnss.yaml, ekf.yaml for the lever arm) it simulates the GPS
observables of the drive's antenna and of the static base with real broadcast ephemerides
(:func:`insgps_ros.nav.gnss.simulate.simulate`), encodes them (:mod:`insgps_ros.io.receivers.sim`)
and writes them when the simulated world reaches each message's output time:

- the vehicle receiver's data port (a pty, read by the gps_parser like a serial port): RXM-RAWX,
  RXM-SFRBX, NAV-PVT, NAV-RELPOSNED (dual-antenna heading of the true body heading plus noise);
- its second port (another pty, read by the timebase): TIM-TP before every PPS edge;
- the base (a TCP server, read by the gps_parser as ``tcp:HOST:PORT``): RTCM 3 MSM, 1005, 1019.

It prints one JSON line with the pty paths and the TCP port, then streams. The observables are
simulated ``CHUNK_EPOCHS`` at a time ahead of the pace, so a long drive starts at once, by a thread
of their own that keeps up to ``CHUNKS_AHEAD`` chunks ready (a machine busy for a while, or a world
faster than real time, would otherwise delay the epochs of the next chunk past their output times:
a burst of late epochs, which the ekf rightly treats as a base data gap); every time
of the config (``remote_outages_s``, the injected faults) counts from the drive's first epoch, not
from a chunk's.

Injected faults (config/gnss_sim.yaml, :class:`insgps_ros.nav.gnss.faults.RankedFaults`): the base
stream lost (no RTCM at all for those epochs), the remote limited to its strongest satellites, a
pseudorange blunder, a satellite gone for good, and broadcast clocks off while flagged healthy (both
receivers relay the bad ephemeris; the observables are simulated with the true one). Satellites
named by rank are resolved to PRNs once at start, from the simulation at that time.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import os
import queue
import signal
import socket
import sys
import threading
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from insgps_ros.io.gnss_files import load_gps_ephemerides
from insgps_ros.io.receivers.sim import Timed, base_stream, open_pty, pty_writer, vehicle_stream
from insgps_ros.io.timing.clocks import SimWorld
from insgps_ros.nav.gnss import faults as gf
from insgps_ros.nav.gnss.ephemeris import EphemerisStore
from insgps_ros.nav.gnss.simulate import SimulationConfig, SimulationResult, simulate
from insgps_ros.nav.gnss.types import ObservationEpoch
from insgps_ros.nav.gpstime import NS_PER_S
from insgps_ros.params.spec import ConfigError

log = logging.getLogger("insgps.sim_receivers")
CHUNK_EPOCHS = 60
CHUNKS_AHEAD = 3   # chunks simulated ahead of the one streaming (memory: a few MB each)


class Streams:
    """Generates the three byte streams chunk by chunk (a generator per stream, in time order)."""

    def __init__(self, simulation_file: Path) -> None:
        from insgps_ros.params.gnss import load_gnss_settings
        from insgps_ros.params.gnss_sim import load_receiver_faults, load_simulation_config
        from insgps_ros.params.receiver_sim import load_sim_receiver_config
        from insgps_ros.params.simulation import load_drive, load_simulation

        sim = load_simulation(simulation_file)
        self.drive, self.world = load_drive(sim), sim.world()
        self.ephemerides = load_gps_ephemerides(sim.nav_file)
        self.rcfg = load_sim_receiver_config(sim.config_file("receiver_sim.yaml"))
        self.sim_cfg = load_simulation_config(sim.config_file("gnss_sim.yaml"))
        ranked = load_receiver_faults(sim.config_file("gnss_sim.yaml"))
        settings = load_gnss_settings(sim.config_file("gnss.yaml"))
        self.store = EphemerisStore(settings.ephemeris, self.ephemerides)
        self.iono = settings.solver.klobuchar_default
        self.interval_ns = round(self.sim_cfg.interval_s * NS_PER_S)
        # epochs from one interval after the start to one before the end: the receiver clock bias puts
        # the true reception times a little off the tags, and the drive must cover them
        self.first_epoch_ns = self.drive.start_gps_ns + self.interval_ns
        self.faults, bad_clocks = gf.resolve(ranked, self._prn_of_rank)
        # what the receivers relay (the observables use the true orbits and clocks)
        self.relayed = [gf.bad_ephemeris(e, bad_clocks[e.prn]) if e.prn in bad_clocks else e
                        for e in self.ephemerides]
        if not ranked.empty:
            log.info("injected faults: %s; bad broadcast clocks (PRN: m) %s", self.faults, bad_clocks)

    def _prn_of_rank(self, t_s: float, rank: int) -> int:
        """The PRN of the ``rank``-th strongest satellite the remote receives ``t_s`` after the first
        epoch."""
        t0 = self.first_epoch_ns + round(t_s * NS_PER_S) // self.interval_ns * self.interval_ns
        one = simulate(self.store, self.iono, dataclasses.replace(self.sim_cfg, remote_outages_s=()), t0, 1,
                       self.drive.antenna, self.drive.base_pos_e)
        by_cn0 = sorted(one.remote[0].observations, key=lambda o: -o.cn0_dbhz)
        if not 1 <= rank <= len(by_cn0):
            raise ConfigError(
                f"gnss_sim.yaml: no satellite of rank {rank} at {t_s:g} s ({len(by_cn0)} received)")
        return by_cn0[rank - 1].prn

    def _chunk_config(self, first: int) -> SimulationConfig:
        """The simulator's config for the chunk starting ``first`` epochs after the first epoch."""
        offset_s = first * self.sim_cfg.interval_s
        # a new seed per chunk: one seed would repeat the same noise and multipath in every chunk,
        # a bias that no filter can average out (the multipath restarts every chunk instead); the
        # outages shifted to the chunk's own first epoch (the simulator counts from there)
        return dataclasses.replace(
            self.sim_cfg,
            seed=self.sim_cfg.seed + 7919 * first,
            remote_outages_s=tuple((a - offset_s, b - offset_s) for a, b in self.sim_cfg.remote_outages_s
                                   if b > offset_s),
        )

    def _heading(self, gps_ns: int) -> tuple[float, float] | None:
        t = self.drive.trajectory.sample_gps(np.array([gps_ns], dtype=np.int64))
        return float(t.heading_rad[0]), float(t.pitch_rad[0])

    def epochs(self) -> Iterator[tuple[SimulationResult, list[ObservationEpoch], list[ObservationEpoch]]]:
        """(the simulation, remote epochs, master epochs with the faults in), chunk after chunk."""
        start = self.first_epoch_ns
        n_total = int((self.drive.end_gps_ns - start) // self.interval_ns)
        first = 0
        while first < n_total:
            n = min(CHUNK_EPOCHS, n_total - first)
            t0 = start + first * self.interval_ns
            result = simulate(self.store, self.iono, self._chunk_config(first), t0, n, self.drive.antenna,
                              self.drive.base_pos_e)
            yield (result, gf.apply(result.remote, self.faults, start, remote=True),
                   gf.apply(result.master, self.faults, start, remote=False))
            first += n

    def chunks(self) -> Iterator[tuple[list[Timed], list[Timed], list[Timed]]]:
        """(vehicle data, vehicle TIM-TP, base) message lists, chunk after chunk to the drive's end."""
        for result, remote, master in self.epochs():
            vehicle = vehicle_stream(
                remote,
                result.truth.remote_pos_e,
                result.truth.remote_vel_e,
                self.relayed,
                self.rcfg,
                self._heading,
            )
            base = base_stream(master, self.drive.base_pos_e, self.relayed, self.rcfg)
            yield (
                [m for m in vehicle if m.what != "TIM-TP"],
                [m for m in vehicle if m.what == "TIM-TP"],
                base,
            )


def _pace(
    world: SimWorld, messages: list[Timed], write: Callable[[bytes], None], stop: threading.Event
) -> None:
    for m in messages:
        if not world.sleep_until(m.out_ns, stop):
            return
        try:
            write(m.data)
        except OSError as err:
            log.warning("write failed (%s): the reader is gone", err)
            return


def _simulate_ahead(streams: Streams, ready: queue.Queue[Any], stop: threading.Event) -> None:
    """Put the chunks into ``ready`` as they are simulated (blocks while it is full), then None; an
    exception of the simulation is put there too (the streaming thread raises it)."""
    try:
        for chunk in streams.chunks():
            while not stop.is_set():
                try:
                    ready.put(chunk, timeout=0.2)
                    break
                except queue.Full:
                    continue
            if stop.is_set():
                return
        ready.put(None)
    except BaseException as err:  # handed over: the streaming thread raises it
        ready.put(err)


def _next_chunk(ready: queue.Queue[Any], stop: threading.Event
                ) -> tuple[list[Timed], list[Timed], list[Timed]] | None:
    """The next simulated chunk, None at the drive's end or on stop."""
    while not stop.is_set():
        try:
            item = ready.get(timeout=0.2)
        except queue.Empty:
            continue
        if isinstance(item, BaseException):
            raise item
        return item  # type: ignore[no-any-return]
    return None


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m insgps_ros.nodes.sim_receivers")
    parser.add_argument("--simulation", type=Path, required=True, help="the run's simulation.yaml")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s sim_receivers: %(message)s")
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    from insgps_ros.nodes.orphan import stop_when_orphaned

    stop_when_orphaned("sim_receivers")
    streams = Streams(args.simulation)
    vehicle_fd, vehicle_path = open_pty()
    timing_fd, timing_path = open_pty()
    base = _BaseServer(streams.rcfg.tcp_host)
    print(json.dumps({"vehicle": vehicle_path, "timing": timing_path, "base_tcp": base.port}), flush=True)
    write_vehicle, write_timing = pty_writer(vehicle_fd), pty_writer(timing_fd)
    threads: list[threading.Thread] = []
    ready: queue.Queue[tuple[list[Timed], list[Timed], list[Timed]] | BaseException | None] = queue.Queue(
        CHUNKS_AHEAD)
    threading.Thread(target=_simulate_ahead, args=(streams, ready, stop), daemon=True).start()
    try:
        while True:
            item = _next_chunk(ready, stop)
            if item is None:
                break
            vehicle, timing, base_msgs = item
            for t in threads:
                while t.is_alive() and not stop.is_set():
                    t.join(0.2)
            if stop.is_set():
                break
            threads = [
                threading.Thread(target=_pace, args=(streams.world, msgs, w, stop), daemon=True)
                for msgs, w in ((vehicle, write_vehicle), (timing, write_timing), (base_msgs, base.write))
            ]
            for t in threads:
                t.start()
            # the next chunks are simulated while this one streams
        for t in threads:
            while t.is_alive() and not stop.is_set():
                t.join(0.2)
    finally:
        stop.set()
        base.close()
        os.close(vehicle_fd)
        os.close(timing_fd)
    log.info("simulated receivers stopped")
    return 0


class _BaseServer:
    """The base receiver's TCP port: every connected client gets the stream from when it connects."""

    def __init__(self, host: str) -> None:
        self._server = socket.create_server((host, 0))
        self._server.settimeout(0.2)
        self.port = int(self._server.getsockname()[1])
        self._clients: list[socket.socket] = []
        self._lock = threading.Lock()
        self._stop = threading.Event()
        threading.Thread(target=self._accept, daemon=True).start()

    def _accept(self) -> None:
        while not self._stop.is_set():
            try:
                client, _ = self._server.accept()
            except TimeoutError:
                continue
            except OSError:
                return
            with self._lock:
                self._clients.append(client)

    def write(self, data: bytes) -> None:
        with self._lock:
            for client in list(self._clients):
                try:
                    client.sendall(data)
                except OSError:
                    self._clients.remove(client)  # that reader went away (a restarting node)
                    client.close()

    def close(self) -> None:
        self._stop.set()
        with self._lock:
            for client in self._clients:
                client.close()
        self._server.close()


if __name__ == "__main__":
    sys.exit(main())
