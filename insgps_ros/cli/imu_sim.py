"""``insgps imu-sim``: simulate a MotionPak along a named trajectory; write IMU CSV and truth CSV.

    insgps imu-sim --scenario van|aircraft|static --minutes M --imu IMU.csv --truth TRUTH.csv
                   [--units volts|engineering] [--ideal] [--seed N] [--power-on-minutes P]
                   [--config imu_sim.yaml] [--channels imu_sampler.yaml] [--truth-rate-hz 64]
                   [--start-week W --start-tow S]

The sensor model comes from config/imu_sim.yaml (``--config``), the channel calibration and
DAQ from config/imu_sampler.yaml (``--channels``);
``--ideal`` switches every sensor error off (the oracle case; volts are then not quantized).
``--power-on-minutes`` is how long the unit has been on at the start (its warm-up state).
The truth file has the trajectory CSV layout at ``--truth-rate-hz``.
"""

from __future__ import annotations

import argparse
import logging

NAME = "imu-sim"
NODES = ("imu_sim", "imu_sampler")
HELP = "simulate MotionPak IMU samples along a trajectory (IMU CSV + truth trajectory CSV)"
log = logging.getLogger("insgps.imu_sim")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from insgps_ros.cli._helpers import integer, number, output_file, text_file

    parser.add_argument("--scenario", choices=("van", "aircraft", "static"), default="van")
    parser.add_argument("--minutes", type=number(0.0, 24 * 60.0, above=True, unit="min"), default=10.0,
                        help="duration (van: any; aircraft: 10)")
    parser.add_argument("--imu", type=output_file, required=True, help="IMU CSV to write")
    parser.add_argument("--truth", type=output_file, required=True, help="truth trajectory CSV to write")
    parser.add_argument("--units", choices=("volts", "engineering"), default="volts")
    parser.add_argument("--ideal", action="store_true", help="no sensor errors at all")
    parser.add_argument("--seed", type=integer(0), default=None, help="override the model's seed")
    parser.add_argument("--power-on-minutes", type=number(0.0, unit="min"), default=0.0,
                        help="time since power-on at the start")
    parser.add_argument("--config", type=text_file, default=None,
                        help="sensor model (default config/imu_sim.yaml)")
    parser.add_argument("--channels", type=text_file, default=None,
                        help="channel calibration and DAQ (default config/imu_sampler.yaml)")
    parser.add_argument("--truth-rate-hz", type=number(0.0, 1000.0, above=True, unit="Hz"), default=64.0)
    parser.add_argument("--start-week", type=integer(0, 10000), default=2300)
    parser.add_argument("--start-tow", type=number(0.0, 604800.0, below=True, unit="s of week"),
                        default=345_600.0)


def run(args: argparse.Namespace) -> int:


    from insgps_ros.cli._helpers import overrides
    from insgps_ros.io.atomic import atomic_output
    from insgps_ros.io.errors import DataError
    from insgps_ros.io.imu.csv import ImuCsvWriter
    from insgps_ros.io.trajectory.csv import TrajectoryRows, write_trajectory
    from insgps_ros.nav import trajectory as tr
    from insgps_ros.nav.errors import NavError
    from insgps_ros.nav.gpstime import NS_PER_S, from_week_tow
    from insgps_ros.nav.imu import motionpak as mp
    from insgps_ros.params import imu_sampler, imu_sim

    try:
        start_ns = from_week_tow(args.start_week, args.start_tow)
        if args.scenario == "van":
            traj = tr.van_trajectory(args.minutes, start_gps_ns=start_ns)
        elif args.scenario == "aircraft":
            traj = tr.aircraft_trajectory(start_gps_ns=start_ns)
        else:
            traj = tr.static_trajectory(args.minutes * 60.0, start_gps_ns=start_ns)
        sim_overrides = overrides(args, "imu_sim") | ({} if args.seed is None else {"seed": args.seed})
        if args.ideal:
            model = mp.MotionPakModel.ideal()
        else:
            model = imu_sim.load_motionpak_model(args.config, sim_overrides)
        channels, daq = imu_sampler.load_channels(args.channels, overrides(args, "imu_sampler"))
        power_on = start_ns - round(args.power_on_minutes * 60.0 * NS_PER_S)
        sim = mp.MotionPakSimulator(model, channels, None if args.ideal else daq, power_on)
        volts = args.units == "volts"
        n_imu = 0
        with atomic_output(args.imu) as fh:
            made_by = (f"insgps imu-sim --scenario {args.scenario} --minutes {args.minutes} "
                       f"{'--ideal ' if args.ideal else ''}seed {model.seed}")
            writer = ImuCsvWriter(fh, args.units, [made_by])
            for ns, samples in mp.simulate(traj, sim, volts=volts):
                writer.write(ns, samples)
                n_imu += len(ns)
        ns = traj.sample_times_ns(args.truth_rate_hz)
        s = traj.sample_gps(ns)
        truth = TrajectoryRows.build(ns, s.lat_rad, s.lon_rad, s.height_m, vel_enu=s.vel_l,
                                     roll_rad=s.roll_rad,
                                     pitch_rad=s.pitch_rad, heading_rad=s.heading_rad)
        write_trajectory(args.truth, truth, [f"truth of insgps imu-sim --scenario {args.scenario}"],
                         output=False)
    except (DataError, NavError, OSError) as err:
        log.error("%s", err)
        return 2
    print(f"insgps imu-sim: {n_imu} IMU samples ({args.units}) -> {args.imu}; {len(ns)} truth rows -> "
          f"{args.truth}; DAQ clipped {sim.clipped} values")
    return 0
