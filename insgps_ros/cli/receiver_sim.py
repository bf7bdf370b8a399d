"""``insgps receiver-sim``: simulated vehicle (UBX) and base (RTCM 3) receivers for demos and tests.

The GPS core's simulator (config/gnss_sim.yaml) makes the observables of a static
base and a vehicle on a straight line (config/receiver_sim.yaml) with the broadcast
ephemerides of ``--nav``; :mod:`insgps_ros.io.receivers.sim` turns them into UBX and RTCM 3 and
streams them at real-time pace (``realtime_factor``) to a pty (its path is printed: use it as
``serial:PATH``) and/or TCP ports, or writes them to log files at once.
"""

from __future__ import annotations

import argparse
import logging
import math
import threading
from pathlib import Path

NAME = "receiver-sim"
HELP = "simulated UBX vehicle and RTCM 3 base receivers on a pty, TCP ports or files"
log = logging.getLogger("insgps.receiver_sim")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--nav", type=Path, required=True,
                        help="broadcast ephemerides (RINEX nav, UBX or RTCM 3 log)")
    parser.add_argument("--seconds", type=float, default=60.0, help="length of the simulation (s)")
    parser.add_argument("--start-tow", type=float, help="start, GPS seconds of week of the ephemerides' "
                        "week (default: the median toe)")
    parser.add_argument("--vehicle-pty", action="store_true", help="stream the vehicle UBX to a new pty")
    parser.add_argument("--vehicle-tcp", type=int, help="serve the vehicle UBX on this TCP port (0: any)")
    parser.add_argument("--base-tcp", type=int, help="serve the base RTCM 3 on this TCP port (0: any)")
    parser.add_argument("--vehicle-file", type=Path, help="write the vehicle UBX to this file (no pacing)")
    parser.add_argument("--base-file", type=Path, help="write the base RTCM 3 to this file (no pacing)")
    parser.add_argument("--realtime-factor", type=float, help="override config realtime_factor")


def run(args: argparse.Namespace) -> int:
    import dataclasses
    import os

    import numpy as np

    from insgps_ros.io.errors import DataError
    from insgps_ros.io.gnss_files import load_gps_ephemerides
    from insgps_ros.io.receivers.sim import (
        TcpStreamer,
        base_stream,
        open_pty,
        pty_writer,
        stream_paced,
        vehicle_stream,
    )
    from insgps_ros.nav import earth
    from insgps_ros.nav.errors import NavError
    from insgps_ros.nav.gnss.ephemeris import EphemerisStore
    from insgps_ros.nav.gnss.simulate import simulate
    from insgps_ros.nav.gpstime import NS_PER_S, from_week_tow
    from insgps_ros.params.gnss import load_gnss_settings
    from insgps_ros.params.gnss_sim import load_simulation_config
    from insgps_ros.params.receiver_sim import load_sim_receiver_config

    outputs = (args.vehicle_pty, args.vehicle_tcp, args.base_tcp, args.vehicle_file, args.base_file)
    if all(o is None or o is False for o in outputs):
        log.error("no output: give --vehicle-pty, --vehicle-tcp, --base-tcp, --vehicle-file or --base-file")
        return 2
    try:
        cfg = load_sim_receiver_config()
        if args.realtime_factor:
            cfg = dataclasses.replace(cfg, realtime_factor=args.realtime_factor)
        settings = load_gnss_settings()
        sim_cfg = load_simulation_config()
        ephemerides = load_gps_ephemerides(args.nav)
        iono = settings.solver.klobuchar_default
        try:
            from insgps_ros.io.rinex import read_nav_file

            nav = read_nav_file(args.nav)
            if nav.klobuchar_alpha is not None and nav.klobuchar_beta is not None:
                from insgps_ros.nav.gnss.propagation import KlobucharCoefficients

                iono = KlobucharCoefficients(nav.klobuchar_alpha, nav.klobuchar_beta)
        except DataError:
            log.info("%s: not RINEX navigation, using the config's Klobuchar coefficients", args.nav)
    except DataError as err:
        log.error("%s", err)
        return 1
    if not ephemerides:
        log.error("%s: no GPS ephemerides", args.nav)
        return 1
    toes = sorted(e.toe_gps_ns for e in ephemerides)
    median = toes[len(toes) // 2]
    start_ns = (from_week_tow(median // (604_800 * NS_PER_S), args.start_tow) if args.start_tow is not None
                else median)
    lat, lon, h = cfg.base_position_deg_deg_m
    base_e = earth.geodetic_to_ecef(math.radians(lat), math.radians(lon), h)
    rot = earth.dcm_e_l(math.radians(lat), math.radians(lon))
    offset, velocity = np.array(cfg.vehicle_offset_enu_m), np.array(cfg.vehicle_velocity_enu_mps)

    def trajectory(t_ns: int) -> tuple[np.ndarray, np.ndarray]:
        dt = (t_ns - start_ns) / NS_PER_S
        return base_e + rot @ (offset + velocity * dt), rot @ velocity

    n_epochs = max(1, round(args.seconds / sim_cfg.interval_s))
    try:
        store = EphemerisStore(settings.ephemeris, ephemerides)
        result = simulate(store, iono, sim_cfg, start_ns, n_epochs, trajectory, base_e)
    except NavError as err:
        log.error("simulation failed: %s", err)
        return 1
    vehicle = vehicle_stream(result.remote, result.truth.remote_pos_e, result.truth.remote_vel_e,
                             ephemerides, cfg)
    base = base_stream(result.master, base_e, ephemerides, cfg)
    for path, messages in ((args.vehicle_file, vehicle), (args.base_file, base)):
        if path is not None:
            path.write_bytes(b"".join(m.data for m in messages))
            print(f"{path}: {len(messages)} messages, {sum(len(m.data) for m in messages)} bytes")
    threads = []
    streamers = []
    if args.vehicle_pty:
        fd, pty_path = open_pty()
        print(f"vehicle UBX on pty {pty_path} (use serial:{pty_path})", flush=True)
        threads.append(threading.Thread(target=stream_paced,
                                        args=(vehicle, pty_writer(fd), cfg.realtime_factor), daemon=True))
    served = ((args.vehicle_tcp, vehicle, "vehicle UBX"), (args.base_tcp, base, "base RTCM 3"))
    for port, messages, what in served:
        if port is not None:
            streamer = TcpStreamer(messages, cfg.tcp_host, port, cfg.realtime_factor)
            print(f"{what} on tcp:{streamer.address[0]}:{streamer.address[1]}", flush=True)
            streamers.append(streamer.start())
    for thread in threads:
        thread.start()
    try:
        for thread in threads:
            thread.join()
        for streamer in streamers:
            streamer.join()
    except KeyboardInterrupt:
        log.info("interrupted")         # Ctrl-C ends the demo streams
    finally:
        for streamer in streamers:
            streamer.close()
        if args.vehicle_pty:
            os.close(fd)
    return 0
