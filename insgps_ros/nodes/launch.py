"""The launcher behind ``insgps run``: the five nodes as processes, supervised, with a status line.

``run(options)``:

1. Checks every node's parameter file offline first (the same specs the nodes declare), so a bad
   value fails before anything starts, naming the file, node, key, value and what is allowed.
2. ``--simulate``: writes the run's simulation.yaml (the simulation epoch from the broadcast
   ephemerides, the shared start on CLOCK_MONOTONIC a few seconds ahead, the config folder), starts
   the simulated receivers (:mod:`.sim_receivers`) and points the nodes at them: the timebase at the
   simulated PPS and the receiver's TIM-TP port, the imu_sampler at the simulated DAQ, the
   gps_parser at the vehicle pty and the base's TCP port. Nothing else differs from a real run.
3. Starts each node as its own process (``python -m insgps_ros.nodes.<node> --ros-args
   --params-file <config>/<node>.yaml -p ...``), logs in ``<run>/logs/<node>.log``, supervised by
   :class:`~.supervisor.Supervisor` (restart with a limit; a refused configuration is not restarted).
   ``--record BAG``: the recorder process (:mod:`.recorder`) first, and the sensor nodes (timebase,
   imu_sampler, gps_parser) with ``wait_for_recorder:=true``: none of them publishes before the
   recorder's subscription to that topic is matched (:mod:`.recorder_wait`; the raw topics are
   volatile, so a message sent before would be missing from the bag), at most their
   ``recorder_wait_timeout_s``.
4. A status line from the graph's ``/diagnostics`` (mode, satellites, IMU rate, clock status, position
   sigma, restarts): rewritten in place on a terminal, one log line every 10 s otherwise.
5. Ctrl-C, SIGTERM, ``--duration`` or a node that could not be kept alive: stops everything (the
   recorder last) and, when simulating, prints the error table against the simulation's truth
   (:mod:`insgps_ros.nav.live.evaluate`) from the bag (or what the launcher collected).

Replay mode (``insgps replay BAG --live``, :class:`ReplayMode`): only mechanization and ekf are
started, with ``use_sim_time:=true`` (and the ekf without the wait for a running INS to take over:
there is none), plus the recorder with ``--record``; then the player (:mod:`.player`) publishes the
bag's raw topics (the sensor nodes' outputs: raw IMU blocks, observations, ephemerides, heading,
the receiver's fix, clock model and time reference) and ``/clock`` at the bag's pace or K times it,
once every played topic has its subscribers. When the player has played the bag the graph gets
``drain_s`` to finish, then everything stops (the recorder last). The launcher collects the ekf's
corrections and prints how far they are from the offline forward filter on the same bag
(:mod:`insgps_ros.flows.live_replay`).

Exit status: 0, or the supervisor's (2: a node refused its configuration, 3: a node could not be kept
alive), or 1 when the run could not start or a simulated run's evaluation failed.
"""

from __future__ import annotations

import json
import logging
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from insgps_ros.io.atomic import atomic_output
from insgps_ros.io.errors import DataError
from insgps_ros.nodes.orphan import LAUNCHER_PID_ENV
from insgps_ros.nodes.supervisor import EXIT_OK, ProcessSpec, Supervisor
from insgps_ros.params import realtime
from insgps_ros.params.files import config_path

log = logging.getLogger("insgps.run")
NODES = ("timebase", "imu_sampler", "gps_parser", "mechanization", "ekf")
REPLAY_NODES = ("mechanization", "ekf")
REALTIME_NODES = ("imu_sampler", "mechanization", "ekf")   # the nodes with params/realtime.py's keys
SENSOR_NODES = ("timebase", "imu_sampler", "gps_parser")   # the raw inputs: params/recording.py's keys
BEHIND_WARN_S = 2.0   # a replay whose nodes finish this long after the player did not keep up
SIM_FILES = ("simulation.yaml", "receiver_sim.yaml", "gnss_sim.yaml", "imu_sim.yaml", "gnss.yaml")


@dataclass
class ReplayMode:
    """``insgps replay --live``: the bag to play and how (module docstring)."""

    bag: Path
    rate: float = 1.0
    drain_s: float = 1.0
    drain_timeout_s: float = 600.0
    subscribe_timeout_s: float = 60.0
    lever_arm_b_m: tuple[float, float, float] | None = None


@dataclass
class RunOptions:
    config_dir: Path | None = None
    simulate: bool = False
    duration_s: float | None = None
    record: Path | None = None
    run_dir: Path | None = None
    startup_lead_s: float = 6.0
    max_restarts: int = 3
    restart_window_s: float = 60.0
    status: bool = True
    extra_overrides: dict[str, dict[str, object]] = field(default_factory=dict)
    replay: ReplayMode | None = None
    record_compress: bool = False
    record_skip: tuple[str, ...] = ()
    record_storage: str = "mcap"
    record_split_size_bytes: int | None = None
    record_split_duration_s: float | None = None

    @property
    def nodes(self) -> tuple[str, ...]:
        return REPLAY_NODES if self.replay is not None else NODES


def config_file(options: RunOptions, name: str) -> Path:
    if options.config_dir is not None and (options.config_dir / name).is_file():
        return options.config_dir / name
    return config_path(name)


def check_configs(options: RunOptions) -> None:
    """Every node's file through its specs (what the node will declare); DataError on the first fault."""
    import importlib

    from insgps_ros.params.spec import load_node

    for name in options.nodes:
        module = importlib.import_module(f"insgps_ros.params.{name}")
        load_node(
            config_file(options, module.FILE), module.NODE, module.SPECS, options.extra_overrides.get(name)
        )


def prepare_simulation(options: RunOptions, run_dir: Path) -> Path:
    """The run's simulation.yaml: epoch, shared start, config folder, a drive long enough."""
    from insgps_ros.io.gnss_files import load_gps_ephemerides
    from insgps_ros.nav.gpstime import NS_PER_S, from_week_tow
    from insgps_ros.params.simulation import load_simulation

    source = config_file(options, "simulation.yaml")
    sim = load_simulation(source)
    if not sim.nav_file.is_file():
        raise DataError(
            f"{source}: nav_file {sim.nav_file}: no such file (the simulated receivers need real "
            "broadcast ephemerides; give nav_file)"
        )
    ephemerides = load_gps_ephemerides(sim.nav_file)
    if not ephemerides:
        raise DataError(f"{sim.nav_file}: no GPS ephemerides")
    toes = sorted(e.toe_gps_ns for e in ephemerides)
    median = toes[len(toes) // 2]
    epoch = median if sim.start_tow_s < 0 else from_week_tow(median // (604_800 * NS_PER_S), sim.start_tow_s)
    epoch = epoch // NS_PER_S * NS_PER_S
    doc = yaml.safe_load(source.read_text())
    values = doc["simulation"]["ros__parameters"]
    if options.duration_s is not None:
        # --duration is wall time; the simulated world runs realtime_factor times as fast
        needed = options.duration_s * sim.realtime_factor / 60.0 + 0.5
        if needed > sim.drive_minutes:
            values["drive_minutes"] = float(np.ceil(needed))
    values["epoch_gps_ns"] = int(epoch)
    values["start_monotonic_ns"] = time.monotonic_ns() + round(options.startup_lead_s * NS_PER_S)
    cfg_dir = run_dir / "config"
    values["config_dir"] = str(cfg_dir)
    out = run_dir / "simulation.yaml"
    out.write_text(yaml.safe_dump(doc, sort_keys=False))
    return out


def _copy_config(options: RunOptions, run_dir: Path) -> Path:
    """The run's config folder: every file the nodes and the simulation read (reproducible runs)."""
    folder = run_dir / "config"
    folder.mkdir(parents=True, exist_ok=True)
    for name in (*[f"{n}.yaml" for n in NODES], *SIM_FILES):
        shutil.copy(config_file(options, name), folder / name)
    return folder


def _node_argv(name: str, params_file: Path, overrides: dict[str, object]) -> list[str]:
    argv = [sys.executable, "-m", f"insgps_ros.nodes.{name}", "--ros-args", "--params-file", str(params_file)]
    for key, value in overrides.items():
        if isinstance(value, str):
            text = "'" + value.replace("'", "''") + "'"  # a YAML string, also when empty
        else:
            text = yaml.safe_dump(value, default_flow_style=True).removesuffix("\n...\n").strip()
        argv += ["-p", f"{key}:={text}"]
    return argv


class StatusMonitor:
    """The launcher's own small ROS participant: /diagnostics for the status line, the real-time
    states and clock models for a simulated run's report when nothing is recorded."""

    def __init__(self, collect: bool, corrections: bool = False) -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from insgps_msgs.msg import ClockModel, FilterCorrection, InsState, RawImuBlock
        from rclpy.node import Node

        from insgps_ros.nodes import qos, topics

        self.context: Any = rclpy.Context()  # type: ignore[attr-defined]
        rclpy.init(context=self.context)
        self.node: Any = Node("insgps_run_status", context=self.context)
        self.status: dict[str, tuple[int, str, dict[str, str]]] = {}
        self.states: list[Any] = []
        self.clocks: list[Any] = []
        self.blocks: list[tuple[int, int, int]] = []
        self.corrections: list[Any] = []
        self.sim_clock_ns: int | None = None
        self._clock_from: tuple[float, int, float] | None = None
        self.node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self._on_diag, 50)
        if corrections:  # replay mode: the ekf's corrections, and the bag's clock
            from rosgraph_msgs.msg import Clock

            self.node.create_subscription(FilterCorrection, topics.CORRECTION, self.corrections.append,
                                          qos.EVENTS)
            self.node.create_subscription(Clock, "/clock", self._on_clock, qos.EVENTS)
            self.clock_pub = self.node.create_publisher(Clock, "/clock", qos.EVENTS)
            self.node.create_timer(0.05, self._tick)
        if collect:
            self.node.create_subscription(InsState, topics.INS_STATE, self.states.append, qos.SENSOR)
            self.node.create_subscription(ClockModel, topics.CLOCK_MODEL, self.clocks.append, qos.EVENTS)
            self.node.create_subscription(
                RawImuBlock,
                topics.RAW_IMU,
                self._on_block,
                qos.RAW,
            )
        from rclpy.executors import SingleThreadedExecutor

        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _on_clock(self, msg: Any) -> None:
        if self._clock_from is None:
            self.sim_clock_ns = int(msg.clock.sec) * 1_000_000_000 + int(msg.clock.nanosec)

    def continue_clock(self, rate: float) -> None:
        """After the player: keep /clock running (at ``rate`` x the wall clock) so that the nodes'
        timers (diagnostics) still fire while they work through what they received."""
        if self.sim_clock_ns is not None:
            self._clock_from = (time.monotonic(), self.sim_clock_ns, rate)

    def _tick(self) -> None:
        if self._clock_from is None:
            return
        from rosgraph_msgs.msg import Clock

        wall0, sim0, rate = self._clock_from
        t = sim0 + round((time.monotonic() - wall0) * rate * 1e9)
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(t, 1_000_000_000)
        self.clock_pub.publish(msg)

    def blocks_taken(self, node: str) -> int:
        """RawImuBlocks a node has taken, from its last diagnostics (-1 before any)."""
        values = self.status.get(f"insgps/{node}", (0, "", {}))[2]
        if "blocks" not in values:
            return -1
        return int(values["blocks"]) + int(values.get("wrong_rate_blocks", "0"))

    def _on_block(self, m: Any) -> None:
        self.blocks.append((int(m.sequence), int(m.first_sample_index), int(m.num_samples)))

    def _spin(self) -> None:
        try:
            while self.context.ok():
                self.executor.spin_once(timeout_sec=0.2)
        except Exception:  # the context was shut down under the spin
            return

    def _on_diag(self, msg: Any) -> None:
        for s in msg.status:
            self.status[s.name] = (
                s.level[0] if isinstance(s.level, bytes) else int(s.level),
                s.message,
                {v.key: v.value for v in s.values},
            )

    def line(self, elapsed_s: float, restarts: int) -> str:
        def value(node: str, key: str, default: str = "-") -> str:
            return self.status.get(f"insgps/{node}", (0, "", {}))[2].get(key, default)

        return (
            f"{int(elapsed_s) // 60:02d}:{int(elapsed_s) % 60:02d}  mode {value('ekf', 'mode', 'init')}  "
            f"sats {value('ekf', 'satellites')}  IMU {value('imu_sampler', 'rate_hz')} Hz "
            f"(lost {value('imu_sampler', 'lost_samples', '0')})  clock {value('timebase', 'status')} "
            f"{value('timebase', 'sigma_us')} us  sigma {value('mechanization', 'position_sigma_m')} m  "
            f"restarts {restarts}"
        )

    def close(self) -> None:
        import rclpy

        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)  # type: ignore[attr-defined]
        self.thread.join(timeout=2.0)


def run(options: RunOptions) -> int:
    run_dir = options.run_dir or Path(os.environ.get("TMPDIR", "/tmp")) / f"insgps-run-{os.getpid()}"
    run_dir.mkdir(parents=True, exist_ok=True)
    (run_dir / "logs").mkdir(exist_ok=True)
    try:
        check_configs(options)
    except DataError as err:
        log.error("refusing to start: %s", err)
        return 2
    cfg = _copy_config(options, run_dir)
    overrides: dict[str, dict[str, object]] = {n: dict(options.extra_overrides.get(n, {})) for n in NODES}
    overrides["mechanization"]["filter_config_file"] = str(cfg / "ekf.yaml")
    overrides["ekf"]["live_config_dir"] = str(cfg)
    try:
        priority = realtime.priority_from_environment()
    except DataError as err:
        log.error("refusing to start: %s", err)
        return 2
    if priority is not None:
        for name in REALTIME_NODES:
            overrides[name]["realtime_priority"] = priority
        log.info("%s: realtime_priority %d for %s", realtime.REALTIME_PRIORITY_ENV, priority,
                 ", ".join(REALTIME_NODES))
    played: list[str] = []
    played_blocks = 0
    if options.replay is not None:
        try:
            played, played_blocks = _prepare_replay(options.replay, cfg, overrides)
        except DataError as err:
            log.error("cannot replay: %s", err)
            return 2
    sim_proc: subprocess.Popen[str] | None = None
    sim_file: Path | None = None
    env = dict(os.environ)
    env[LAUNCHER_PID_ENV] = str(os.getpid())   # its nodes stop if this process is killed (nodes/orphan.py)
    if options.simulate:
        try:
            sim_file = prepare_simulation(
                RunOptions(cfg, True, options.duration_s, startup_lead_s=options.startup_lead_s), run_dir
            )
        except DataError as err:
            log.error("cannot simulate: %s", err)
            return 1
        sim_log = (run_dir / "logs" / "sim_receivers.log").open("w")
        sim_proc = subprocess.Popen(
            [sys.executable, "-m", "insgps_ros.nodes.sim_receivers", "--simulation", str(sim_file)],
            stdout=subprocess.PIPE,
            stderr=sim_log,
            text=True,
            env=env,
            start_new_session=True,
        )
        assert sim_proc.stdout is not None
        line = sim_proc.stdout.readline()
        if not line:
            log.error("the simulated receivers did not start; see %s", run_dir / "logs" / "sim_receivers.log")
            return 1
        ports = json.loads(line)
        log.info(
            "simulated receivers: vehicle %s, its time port %s, base tcp:127.0.0.1:%s",
            ports["vehicle"],
            ports["timing"],
            ports["base_tcp"],
        )
        overrides["timebase"].update(
            {
                "pps_source": "simulated",
                "time_source": f"serial:{ports['timing']}",
                "simulation_file": str(sim_file),
            }
        )
        overrides["imu_sampler"].update(
            {"backend": "simulated", "timing_mode": "local_clock", "simulation_file": str(sim_file)}
        )
        overrides["gps_parser"].update(
            {
                "remote_source": f"serial:{ports['vehicle']}",
                "master_source": f"tcp:127.0.0.1:{ports['base_tcp']}",
                "heading_source": "",
            }
        )
    specs: list[ProcessSpec] = []
    if options.record is not None:
        if options.record.exists():
            log.error("refusing to start: --record %s exists already", options.record)
            _stop_sim(sim_proc)
            return 2
        from insgps_ros.io.bags import BagError, RecorderSettings

        try:  # the recorder would refuse them after the graph started
            RecorderSettings(storage=options.record_storage, split_size_bytes=options.record_split_size_bytes,
                             split_duration_s=options.record_split_duration_s,
                             compress=options.record_compress).check()
        except BagError as err:
            log.error("refusing to start: --record %s: %s", options.record, err)
            _stop_sim(sim_proc)
            return 2
        from insgps_ros.nodes import topics

        raw = set(_raw_topics())
        bad = [t for t in options.record_skip if t not in topics.TYPES or t in raw]
        if bad:
            log.error("refusing to start: --record-skip %s: only output topics can be left out of a "
                      "recording (every raw input stays); outputs: %s", " ".join(bad),
                      " ".join(sorted(set(topics.TYPES) - raw)))
            _stop_sim(sim_proc)
            return 2
        for name in SENSOR_NODES:  # their first messages wait for the recorder (nodes/recorder_wait.py)
            if name in options.nodes:
                overrides[name]["wait_for_recorder"] = True
        rec_argv = [sys.executable, "-m", "insgps_ros.nodes.recorder", "--out", str(options.record),
                    "--topics", *[t for t in sorted(topics.TYPES) if t not in options.record_skip]]
        if options.record_compress:
            rec_argv.append("--compress")
        rec_argv += ["--storage", options.record_storage]
        if options.record_split_size_bytes is not None:
            rec_argv += ["--split-size-bytes", str(options.record_split_size_bytes)]
        if options.record_split_duration_s is not None:
            rec_argv += ["--split-duration-s", repr(options.record_split_duration_s)]
        specs.append(
            ProcessSpec(
                "recorder",
                rec_argv,
                env,
                restart=False,
                log_path=str(run_dir / "logs" / "recorder.log"),
                stop_last=True,
                stop_timeout_s=60.0,
            )
        )
    for name in options.nodes:
        specs.append(
            ProcessSpec(
                name,
                _node_argv(name, cfg / f"{name}.yaml", overrides[name]),
                env,
                log_path=str(run_dir / "logs" / f"{name}.log"),
            )
        )
    if options.replay is not None:
        specs.append(_player_spec(options.replay, played, options.record is not None, env, run_dir))
    from insgps_ros.nodes import topics as _topics

    # a simulated run's report from the bag, or from what the launcher collects when the bag lacks
    # the real-time states
    from_monitor = options.record is None or _topics.INS_STATE in options.record_skip
    monitor = StatusMonitor(collect=options.simulate and from_monitor,
                            corrections=options.replay is not None)
    sup = Supervisor(specs, max_restarts=options.max_restarts, restart_window_s=options.restart_window_s)
    stop = threading.Event()
    previous = {s: signal.signal(s, lambda *_: stop.set()) for s in (signal.SIGINT, signal.SIGTERM)}
    tty = sys.stdout.isatty() and options.status
    t0 = time.monotonic()
    sup.start()
    log.info("run folder %s (logs, config)", run_dir)
    last_print = 0.0
    pids: dict[str, int] = {}
    player_status: int | None = None
    try:
        while not stop.is_set():
            if not sup.poll():
                log.error("stopping: %s", sup.failure)
                break
            if sup.pids() != pids:  # which process is which node (tests, operators, benchmarks)
                pids = sup.pids()
                extra = {"sim_receivers": sim_proc.pid} if sim_proc is not None else {}
                # atomically: a reader (tests, benchmarks) never sees a half-written file
                with atomic_output(run_dir / "pids.json") as fh:
                    fh.write(json.dumps({**pids, **extra}))
            elapsed = time.monotonic() - t0
            if options.duration_s is not None and elapsed >= options.duration_s + options.startup_lead_s:
                break
            player = sup.children.get("player")
            if options.replay is not None and player is not None and player.popen.poll() is not None:
                player_status = player.popen.returncode
                if player_status == 0:
                    _drain(options.replay, played_blocks, monitor, sup, stop)
                else:
                    log.error("the player ended with status %s; see %s", player_status,
                              run_dir / "logs" / "player.log")
                break
            restarts = sum(sup.restart_counts.values())
            if tty:
                print("\r" + monitor.line(elapsed, restarts).ljust(110), end="", flush=True)
            elif options.status and elapsed - last_print >= 10.0:
                last_print = elapsed
                log.info("%s", monitor.line(elapsed, restarts))
            stop.wait(0.5)
    finally:
        if tty:
            print()
        for s, h in previous.items():
            signal.signal(s, h)
        sup.stop()
        _stop_sim(sim_proc)
        status_now = dict(monitor.status)
        monitor.close()
    status = sup.exit_status
    recorder = sup.children.get("recorder")
    if recorder is not None and recorder.popen.returncode not in (0, None):
        log.error("the recorder ended with status %s: the bag may be incomplete", recorder.popen.returncode)
        status = status or 1
    del status_now
    if options.replay is not None:
        if player_status != 0:
            status = status or 1
        try:
            print(replay_comparison(options.replay, cfg, options.record, monitor.corrections))
        except (ValueError, DataError, OSError) as err:
            log.error("comparison with the offline forward filter failed: %s", err)
            status = status or 1
    if options.simulate and sim_file is not None:
        try:
            print(report(sim_file, None if from_monitor else options.record, monitor))
        except (ValueError, DataError, OSError) as err:
            log.error("evaluation failed: %s", err)
            status = status or 1
        try:
            log.info("the simulation's truth (for insgps report --reference): %s", write_truth(sim_file))
        except (ValueError, DataError, OSError) as err:
            log.error("writing the simulation's truth failed: %s", err)
            status = status or 1
    return status if status != EXIT_OK else 0


def _raw_topics() -> tuple[str, ...]:
    """What the sensor nodes publish (timebase, imu_sampler, gps_parser): the player's share."""
    from insgps_ros.nodes import topics

    return (topics.CLOCK_MODEL, topics.TIME_REFERENCE, topics.RAW_IMU, topics.REMOTE_OBS, topics.MASTER_OBS,
            topics.EPHEMERIS, topics.HEADING, topics.RECEIVER_FIX)


def _prepare_replay(replay: ReplayMode, cfg: Path, overrides: dict[str, dict[str, object]]
                    ) -> tuple[list[str], int]:
    """The nodes on the bag's clock; the lever arm into the run's ekf.yaml; the topics to play and
    the number of raw IMU blocks among them."""
    from insgps_ros.io.bags.errors import BagError
    from insgps_ros.io.bags.reader import open_bag
    from insgps_ros.nodes import topics

    if not replay.rate > 0:
        raise DataError(f"--rate {replay.rate}: must be > 0")
    try:
        bag = open_bag(replay.bag)
    except BagError as err:
        raise DataError(str(err)) from err
    played = [t for t in _raw_topics() if t in bag.topics]
    if topics.RAW_IMU not in played:
        raise DataError(f"{replay.bag}: no {topics.RAW_IMU}: nothing for the mechanization; the bag holds "
                        f"{sorted(bag.topics)}")
    try:
        bag.check_types(played)
    except BagError as err:
        raise DataError(str(err)) from err
    for name in REPLAY_NODES:
        overrides[name]["use_sim_time"] = True
    overrides["ekf"]["live_reinit_wait_s"] = 0.0   # no running INS to take over from
    if replay.lever_arm_b_m is not None:
        doc = yaml.safe_load((cfg / "ekf.yaml").read_text())
        doc["ekf"]["ros__parameters"]["lever_arm_m"] = [float(v) for v in replay.lever_arm_b_m]
        (cfg / "ekf.yaml").write_text(yaml.safe_dump(doc, sort_keys=False))
    return played, bag.count(topics.RAW_IMU)


def _drain(replay: ReplayMode, blocks: int, monitor: StatusMonitor, sup: Supervisor,
           stop: threading.Event) -> None:
    """After the player: wait until both nodes have taken every block (from their diagnostics, on
    the /clock the monitor keeps running), at most ``drain_timeout_s``; then ``drain_s`` for the
    last outputs to reach the recorder. A machine that could not keep up at ``--rate`` has a
    backlog in the nodes' keep-all queues: it is worked off here, not dropped."""
    monitor.continue_clock(max(replay.rate, 1.0))
    t0 = time.monotonic()
    deadline = t0 + replay.drain_timeout_s
    while not stop.is_set() and sup.poll():
        taken = {n: monitor.blocks_taken(n) for n in REPLAY_NODES}
        if all(v >= blocks for v in taken.values()):
            behind = time.monotonic() - t0
            log.info("every node has taken the %d blocks (%.1f s after the player)", blocks, behind)
            if behind > BEHIND_WARN_S:
                log.warning("the graph fell %.0f s behind the player at --rate %g (it worked the backlog "
                            "off, but messages of different topics may have reached the ekf in another order "
                            "than the bag's): lower --rate for a faithful replay", behind, replay.rate)
            break
        if time.monotonic() > deadline:
            log.warning("after %.0f s the nodes have taken %s of %d blocks: stopping anyway",
                        replay.drain_timeout_s, taken, blocks)
            break
        stop.wait(0.2)
    stop.wait(replay.drain_s)


def _player_spec(replay: ReplayMode, played: list[str], recording: bool, env: dict[str, str],
                 run_dir: Path) -> ProcessSpec:
    from insgps_ros.nodes import topics

    # who must listen before the first message: the navigation nodes (and the recorder: every topic)
    readers = {t: (1 if recording else 0) for t in played}
    readers[topics.RAW_IMU] += 2
    for t in (topics.REMOTE_OBS, topics.MASTER_OBS, topics.EPHEMERIS, topics.HEADING):
        if t in readers:
            readers[t] += 1
    wait = [f"{t}={n}" for t, n in readers.items() if n > 0]
    return ProcessSpec(
        "player",
        [sys.executable, "-m", "insgps_ros.nodes.player", str(replay.bag), "--rate", repr(replay.rate),
         "--topics", *played, "--wait-s", repr(replay.subscribe_timeout_s), "--subscribers", *wait],
        env,
        restart=False,
        critical=False,
        log_path=str(run_dir / "logs" / "player.log"),
    )


def replay_comparison(replay: ReplayMode, cfg: Path, bag: Path | None, collected: list[Any]) -> str:
    """The live run's corrections against the offline forward filter on the same bag and config."""
    from insgps_ros.flows import live_replay as lr
    from insgps_ros.flows.replay import replay as offline_replay

    live = lr.corrections_from_bag(bag) if bag is not None else lr.states_of_corrections(collected)
    offline = offline_replay(replay.bag, cfg)
    epochs = lr.states_of_records(offline.forward_epochs)
    agreement = lr.compare(live, epochs)
    source = f"recorded in {bag}" if bag is not None else "collected by the launcher"
    lines = [f"insgps replay --live: the ekf's corrections ({source})", f"  {agreement.line()}"]
    if bag is not None:
        from insgps_ros.io.bags.reader import open_bag
        from insgps_ros.nodes import topics

        have = open_bag(bag).topics
        if topics.FIX in have:
            lines.append(f"  {lr.fixes_against(bag, epochs).line()}")
        if topics.IMU in have:
            lines.append(f"  {lr.imu_against(bag, offline.forward).line()}")
    return "\n".join(lines)


def _stop_sim(proc: subprocess.Popen[str] | None) -> None:
    if proc is None:
        return
    proc.terminate()
    try:
        proc.wait(timeout=5)
    except subprocess.TimeoutExpired:
        proc.kill()


TRUTH_FILE = "truth.csv"
TRUTH_RATE_HZ = 64.0  # the rate of the navigation outputs (DESIGN.md), so insgps report compares row for row


def write_truth(sim_file: Path) -> Path:
    """The simulated drive as a trajectory CSV (DESIGN.md layout, IMU point, no ``sd_`` columns) beside
    the run's simulation.yaml: the reference that ``insgps report SOLUTION --reference`` takes for a
    replayed bag of the run. Written atomically (io/atomic.py), so a failed write leaves no file."""
    from insgps_ros.io.trajectory.csv import TrajectoryRows, write_trajectory
    from insgps_ros.params.simulation import load_drive, load_simulation

    traj = load_drive(load_simulation(sim_file)).trajectory
    ns = traj.sample_times_ns(TRUTH_RATE_HZ)
    s = traj.sample_gps(ns)
    rows = TrajectoryRows.build(ns, s.lat_rad, s.lon_rad, s.height_m, vel_enu=s.vel_l, roll_rad=s.roll_rad,
                                pitch_rad=s.pitch_rad, heading_rad=s.heading_rad)
    out = sim_file.parent / TRUTH_FILE
    write_trajectory(out, rows, [f"truth of {sim_file} (the simulated drive, IMU point)"], output=False)
    return out


def report(sim_file: Path, bag: Path | None, monitor: StatusMonitor) -> str:
    """The error table of a simulated run (from the bag when one was recorded)."""
    from insgps_ros.nav.live import evaluate as ev
    from insgps_ros.nodes.bag_reader import read_run
    from insgps_ros.params.simulation import load_drive, load_simulation

    sim = load_simulation(sim_file)
    drive = load_drive(sim)
    data = read_run(bag) if bag is not None else read_run(None, monitor)
    lines = ["", f"insgps run --simulate: the error table against the simulation's truth ({sim_file.parent})"]
    samples = ev.sample_report(data.block_seq, data.block_index, data.block_n)
    lines.append(
        f"IMU: {samples.blocks} RawImuBlocks, {samples.samples} samples of {samples.index_span} taken "
        f"({samples.lost} lost), {samples.sequence_gaps} sequence gaps"
    )
    osc = sim.world().make_oscillator()
    t = ev.time_report(data.clocks, osc, [(float(a), float(b)) for a, b in sim.pps_faults.outages_s])
    hold = (
        f"; PPS outage (holdover): max {t.holdover_max_us:.1f} us, {t.holdover_end_us:.1f} us at its end"
        if t.holdover_max_us is not None and t.holdover_end_us is not None
        else ""
    )
    lines.append(
        f"time tags (100 ppm oscillator, {sim.oscillator.pps_jitter_sigma_ns / 1e3:g} us PPS jitter): "
        f"RMS {t.rms_us:.1f} us, max {t.max_us:.1f} us over {t.models} clock models{hold}"
    )
    if len(data.ins_t) == 0:
        lines.append("navigation: no real-time output (the filter did not initialize)")
        return "\n".join(lines)
    sol = ev.solution_of(data.ins_t, data.ins_pos, data.ins_vel, data.ins_q, data.ins_cov, data.ins_mode)
    nav = ev.navigation_report(drive.trajectory, sol, settle_s=sim.report_settle_s)
    tab = nav.table
    lines.append(
        f"navigation (real-time INS, 64 Hz, {nav.epochs} outputs after {sim.report_settle_s:g} s): "
        "mean / RMS / max"
    )
    for label, mean, rms, mx in (
        ("position N E U (m)", tab.pos_mean, tab.pos_rms, tab.pos_max),
        ("velocity E N U (m/s)", tab.vel_mean, tab.vel_rms, None),
        ("roll pitch heading (deg)", tab.att_mean, tab.att_rms, tab.att_max),
    ):
        cells = " | ".join(
            f"{m:+.3f} / {r:.3f}" + (f" / {x:.3f}" if mx is not None else "")
            for m, r, x in zip(mean, rms, mx if mx is not None else [0, 0, 0], strict=True)
        )
        lines.append(f"  {label:26s} {cells}")
    lines.append(
        f"  NEES of the 9 navigation states in its 95 % band: {100 * nav.nees_in_band:.0f} % of the "
        f"epochs, below its upper bound: {100 * nav.nees_below_upper:.0f} %"
    )
    return "\n".join(lines)
