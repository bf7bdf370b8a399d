"""``insgps receiver-sim``: simulated vehicle (UBX) and base (RTCM 3) receivers for demos and tests.

The GPS core's simulator (config/gnss_sim.yaml) makes the observables of a static base and a
vehicle on a straight line (config/receiver_sim.yaml) with the broadcast ephemerides of ``--nav``
(:mod:`insgps_ros.flows.receiver_sim`); :mod:`insgps_ros.io.receivers.sim` turns them into UBX and
RTCM 3 and streams them at real-time pace (``realtime_factor``) to a pty (its path is printed: use
it as ``serial:PATH``) and/or TCP ports, or writes them to log files at once.
"""

from __future__ import annotations

import argparse
import logging
import threading

NAME = "receiver-sim"
NODES = ("receiver_sim", "gnss_sim", "gnss")
HELP = "simulated UBX vehicle and RTCM 3 base receivers on a pty, TCP ports or files"
log = logging.getLogger("insgps.receiver_sim")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from insgps_ros.cli._helpers import input_file, integer, number, output_file

    parser.add_argument("--nav", type=input_file, required=True,
                        help="broadcast ephemerides (RINEX nav, UBX or RTCM 3 log)")
    parser.add_argument("--seconds", type=number(0.0, 86400.0, above=True, unit="s"), default=60.0,
                        help="length of the simulation (s)")
    parser.add_argument("--start-tow", type=number(0.0, 604800.0, below=True, unit="s of week"),
                        help="start, GPS seconds of week of the ephemerides' week (default: the median toe)")
    parser.add_argument("--vehicle-pty", action="store_true", help="stream the vehicle UBX to a new pty")
    parser.add_argument("--vehicle-tcp", type=integer(0, 65535),
                        help="serve the vehicle UBX on this TCP port (0: any)")
    parser.add_argument("--base-tcp", type=integer(0, 65535),
                        help="serve the base RTCM 3 on this TCP port (0: any)")
    parser.add_argument("--vehicle-file", type=output_file,
                        help="write the vehicle UBX to this file (no pacing)")
    parser.add_argument("--base-file", type=output_file,
                        help="write the base RTCM 3 to this file (no pacing)")
    parser.add_argument("--realtime-factor", type=number(0.0, above=True),
                        help="override realtime_factor (as --set receiver_sim.realtime_factor=...)")


def run(args: argparse.Namespace) -> int:
    import dataclasses
    import os

    from insgps_ros.cli._helpers import overrides
    from insgps_ros.flows.receiver_sim import simulate_receivers
    from insgps_ros.io.atomic import atomic_binary_output
    from insgps_ros.io.errors import DataError
    from insgps_ros.io.receivers.sim import TcpStreamer, open_pty, pty_writer, stream_paced
    from insgps_ros.nav.errors import NavError
    from insgps_ros.params.gnss import load_gnss_settings
    from insgps_ros.params.gnss_sim import load_simulation_config
    from insgps_ros.params.receiver_sim import load_sim_receiver_config

    outputs = (args.vehicle_pty, args.vehicle_tcp, args.base_tcp, args.vehicle_file, args.base_file)
    if all(o is None or o is False for o in outputs):
        log.error("no output: give --vehicle-pty, --vehicle-tcp, --base-tcp, --vehicle-file or --base-file")
        return 2
    try:
        cfg = load_sim_receiver_config(overrides=overrides(args, "receiver_sim"))
        if args.realtime_factor:
            cfg = dataclasses.replace(cfg, realtime_factor=args.realtime_factor)
        sim = simulate_receivers(args.nav, args.seconds, cfg, load_simulation_config(overrides=overrides(
            args, "gnss_sim")), load_gnss_settings(overrides=overrides(args, "gnss")), args.start_tow)
        for path, messages in ((args.vehicle_file, sim.vehicle), (args.base_file, sim.base)):
            if path is not None:
                with atomic_binary_output(path) as fh:
                    fh.write(b"".join(m.data for m in messages))
                print(f"{path}: {len(messages)} messages, {sum(len(m.data) for m in messages)} bytes")
    except DataError as err:
        log.error("%s", err)
        return 1
    except NavError as err:
        log.error("simulation failed: %s", err)
        return 1
    threads = []
    streamers = []
    if args.vehicle_pty:
        fd, pty_path = open_pty()
        print(f"vehicle UBX on pty {pty_path} (use serial:{pty_path})", flush=True)
        threads.append(threading.Thread(target=stream_paced,
                                        args=(sim.vehicle, pty_writer(fd), cfg.realtime_factor), daemon=True))
    served = ((args.vehicle_tcp, sim.vehicle, "vehicle UBX"), (args.base_tcp, sim.base, "base RTCM 3"))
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
