"""The one node skeleton: declare and validate parameters, build the app, spin, shut down cleanly.

Every node module has ``main()`` calling :func:`run_node` with its name, its parameter specs
(:mod:`insgps_ros.params`) and a ``build(context) -> app`` function that creates publishers,
subscriptions, timers and worker threads. The skeleton

1. declares every spec on the node (typed, described, ranged: ``declare_node``) from the params
   file the launcher passes (``--ros-args --params-file config/<node>.yaml``); an unknown key, a
   missing key or a bad value refuses the start with one log line naming the node, the key, the
   value and what is allowed, and exit status 2 (the launcher does not restart such a node);
2. calls ``build``; a :class:`ConfigError` or :class:`DataError` there (a port that cannot be
   opened, a combination the backends refuse) ends the same way;
3. spins until SIGINT/SIGTERM (rclpy's handlers) or an external ``rclpy.shutdown``; then
   ``app.close()`` stops the app's threads, the node is destroyed and the context shut down; exit
   status 0. An exception escaping a callback is logged with its traceback and exits with 1, so
   the launcher restarts the node.

:class:`Diagnostics` publishes the app's counters as ``diagnostic_msgs/DiagnosticArray`` on
``/diagnostics`` once a second (level OK / WARN / ERROR with a one-line message).
"""

from __future__ import annotations

import gc
import itertools
import logging
import os
import resource
import sys
import threading
import traceback
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple, Protocol

from insgps_ros.io.errors import DataError
from insgps_ros.params.spec import ConfigError, Params, ParamSpec, declare_node

EXIT_OK = 0
EXIT_CRASH = 1
EXIT_CONFIG = 2
# rclpy's own parameters, accepted on every node besides its specs
_ROS_PARAMETERS = {"use_sim_time", "start_type_description_service"}


class NodeApp(Protocol):
    def close(self) -> None: ...


@dataclass
class NodeContext:
    node: Any  # rclpy.node.Node
    params: Params
    name: str
    crashed: list[str] = field(default_factory=list)  # tracebacks of app threads (exit status 1)

    @property
    def log(self) -> Any:
        return self.node.get_logger()


def _unknown_keys(node: Any, specs: Sequence[ParamSpec]) -> list[str]:
    overrides = getattr(node, "_parameter_overrides", {}) or {}
    known = {s.name for s in specs} | _ROS_PARAMETERS
    return sorted(k for k in overrides if k not in known)


def run_node(
    name: str,
    specs: Sequence[ParamSpec],
    build: Callable[[NodeContext], NodeApp],
    argv: Sequence[str] | None = None,
) -> int:
    import rclpy as rclpy_module
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.signals import SignalHandlerOptions

    rclpy: Any = rclpy_module  # partly annotated: used through Any
    args = list(sys.argv if argv is None else argv)
    logging.basicConfig(level=logging.INFO, format=f"%(asctime)s %(levelname)s {name}: %(message)s")
    for flag, path in itertools.pairwise(args):  # rcl's own message names no reason
        if flag == "--params-file" and not Path(path).is_file():
            logging.getLogger(name).critical(
                f"refusing to start: node {name}: params file {path}: no such file"
            )
            return EXIT_CONFIG
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.ALL)
    except Exception as err:  # malformed --ros-args: a configuration error
        logging.getLogger(name).critical(
            f"refusing to start: the ROS arguments {args[1:]} do not parse: {err}"
        )
        return EXIT_CONFIG
    from insgps_ros.nodes.orphan import stop_when_orphaned

    stop_when_orphaned(name)   # after rclpy.init: its SIGTERM handler makes the stop a clean one
    node: Any = Node(name)
    app: NodeApp | None = None
    status = EXIT_OK
    try:
        try:
            unknown = _unknown_keys(node, specs)
            if unknown:
                plural = "s" if len(unknown) > 1 else ""
                raise ConfigError(
                    f"node {node.get_fully_qualified_name()} parameters: unknown key{plural} "
                    f"{', '.join(map(repr, unknown))}; known: "
                    f"{', '.join(sorted(s.name for s in specs))}"
                )
            try:
                params = declare_node(node, specs)
            except ConfigError:
                raise
            except Exception as err:  # rclpy refuses a value of the wrong ROS type: same error class
                raise ConfigError(f"node {node.get_fully_qualified_name()} parameters: {err}") from err
            ctx = NodeContext(node, params, name)
            app = build(ctx)
        except (ConfigError, DataError) as err:
            node.get_logger().fatal(f"refusing to start: {err}")
            return EXIT_CONFIG
        _settle_process(node, params)
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        try:
            executor.spin()
        except (KeyboardInterrupt, ExternalShutdownException):
            pass  # a requested stop
        except Exception:  # a bug: log it whole and let the launcher restart
            node.get_logger().error(f"crashed:\n{traceback.format_exc()}")
            status = EXIT_CRASH
        if ctx.crashed:  # a DedicatedReader's callback raised (logged there)
            status = EXIT_CRASH
    finally:
        if app is not None:
            try:
                app.close()
            except Exception:
                node.get_logger().error(f"error while closing:\n{traceback.format_exc()}")
                status = EXIT_CRASH
        node.destroy_node()
        rclpy.try_shutdown()
    return status


def _settle_process(node: Any, params: Params) -> None:
    """After the build: freeze the start-up objects out of the garbage collector (module, rclpy and
    numpy objects never die; a full collection would walk them all, a pause of tens of ms in the
    middle of the 64 Hz stream) and apply ``realtime_priority`` (params/realtime.py) to every
    thread of the process."""
    gc.collect()
    gc.freeze()
    if "realtime_priority" not in params:
        return
    priority = params.integer("realtime_priority")
    if priority <= 0:
        return
    burst_us = round(params.number("realtime_max_burst_s") * 1e6)
    try:  # the kernel ends a thread that runs this long at realtime priority without blocking
        resource.setrlimit(resource.RLIMIT_RTTIME, (burst_us, burst_us))
    except (OSError, ValueError) as err:
        node.get_logger().warning(
            f"realtime_priority {priority}: no RLIMIT_RTTIME guard ({err}); running in the normal class"
        )
        return
    failed = []
    for task in os.listdir("/proc/self/task"):
        try:
            os.sched_setscheduler(int(task), os.SCHED_FIFO, os.sched_param(priority))
        except OSError as err:
            failed.append(f"thread {task}: {err.strerror}")
    if failed:
        node.get_logger().warning(
            f"realtime_priority {priority}: SCHED_FIFO refused ({failed[0]}); running in the normal "
            "time-sharing class (needs CAP_SYS_NICE or an rtprio limit)"
        )
    else:
        node.get_logger().info(f"SCHED_FIFO priority {priority} for its threads")


def take_waiting(sub: Any, limit: int) -> Iterator[Any]:
    """The messages already queued on subscription ``sub`` (at most ``limit``), taken directly: the
    executor hands out one message per subscription per round at ~300 us of CPU each, a take costs
    a few us (used by the ekf before a step and by the recorder to catch up)."""
    for _ in range(limit):
        with sub.handle:
            got = sub.handle.take_message(sub.msg_type, sub.raw)
        if got is None:
            return
        yield got[0]


def publish(publisher: Any, msg: Any) -> bool:
    """Publish from a worker thread; False (nothing raised) once the context is shutting down
    (rclpy's signal handler shuts it down before ``app.close()`` has stopped the threads)."""
    import rclpy

    try:
        publisher.publish(msg)
        return True
    except Exception:
        if not rclpy.ok():  # type: ignore[attr-defined]
            return False
        raise


class ReaderTopic(NamedTuple):
    """One subscription of a :class:`DedicatedReader`; ``wakes=False``: a message of it does not wake
    the thread, its queue is taken at every wake-up (a stream batched between the others)."""

    msg_type: Any
    topic: str
    qos_profile: Any
    callback: Callable[[Any], None]
    wakes: bool = True


class DedicatedReader:
    """High-rate subscriptions served by a thread of their own, outside the executor.

    rclpy's SingleThreadedExecutor rebuilds its wait set over every entity of the node (each
    subscription, timer, parameter service, QoS event handler) for each message: measured on this
    2-core machine at load ~10, a 64 Hz subscriber spends ~720 us of CPU per message in it
    (4.6 % of a core) against ~330 us (2.1 %) with a wait set holding only its subscription. The
    subscriptions live on a second, unspun node of the same context (``<name>_<suffix>``: no
    parameter services, no rosout), so the executor does not wait on them too; one wait set holds
    them all. After each wake-up the thread takes every message already queued, subscription by
    subscription in the order of ``topics``, and runs its callback under ``lock``, which the app's
    other callbacks (the executor's thread) take as well: all callbacks of the reader run in one
    thread, in that order. ``after_wake`` (optional, under the lock too) runs after the messages of
    each wake-up and returns how long the next wait may last at most (seconds; None: until a waking
    message). The thread exists before ``_settle_process``, so it gets the node's
    realtime priority. An exception in a callback ends the node like one in the executor: logged
    with its traceback, exit status 1 (:func:`run_node`), so the launcher restarts it.
    """

    def __init__(self, ctx: NodeContext, suffix: str, topics: Sequence[ReaderTopic],
                 lock: threading.Lock, after_wake: Callable[[], float | None] | None = None) -> None:
        from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
        from rclpy.node import Node

        self._ctx = ctx
        self._lock = lock
        self._after_wake = after_wake
        self._wakes = [t.wakes for t in topics]
        self._node: Any = Node(f"{ctx.name}_{suffix}", context=ctx.node.context,
                               start_parameter_services=False, enable_rosout=False)
        # the rclpy Subscription of each topic, in the order given (take_waiting works on them)
        self.subscriptions: list[Any] = [
            self._node.create_subscription(t.msg_type, t.topic, t.callback, t.qos_profile) for t in topics
        ]
        with ctx.node.context.handle:
            self._wake = _rclpy.GuardCondition(ctx.node.context.handle)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=f"{suffix}_reader", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        from contextlib import ExitStack

        from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

        context, subs = self._ctx.node.context, self.subscriptions
        current = subs[0]
        try:
            with ExitStack() as handles:
                handles.enter_context(context.handle)
                for sub in subs:
                    handles.enter_context(sub.handle)
                handles.enter_context(self._wake)
                waking = [sub for sub, wakes in zip(subs, self._wakes, strict=True) if wakes]
                wait_set = _rclpy.WaitSet(len(waking), 1, 0, 0, 0, 0, context.handle)
                timeout_ns = -1
                while not self._stop.is_set():
                    wait_set.clear_entities()
                    for sub in waking:
                        wait_set.add_subscription(sub.handle)
                    wait_set.add_guard_condition(self._wake)
                    wait_set.wait(timeout_ns)
                    ready = wait_set.get_ready_entities("subscription")
                    for sub, wakes in zip(subs, self._wakes, strict=True):
                        if wakes and sub.handle.pointer not in ready:
                            continue
                        current = sub
                        while not self._stop.is_set():  # every message already here
                            got = sub.handle.take_message(sub.msg_type, sub.raw)
                            if got is None:
                                break
                            with self._lock:
                                sub.callback(got[0])
                    if self._after_wake is not None and not self._stop.is_set():
                        with self._lock:
                            wait_s = self._after_wake()
                        timeout_ns = -1 if wait_s is None else max(round(wait_s * 1e9), 0)
        except Exception:
            if self._stop.is_set() or not context.ok():
                return  # the node is stopping (SIGINT/SIGTERM shut the context down)
            self._ctx.crashed.append(traceback.format_exc())
            self._ctx.log.error(f"crashed in the {current.topic_name} reader:\n{self._ctx.crashed[-1]}")
            context.try_shutdown()  # ends the executor's spin: exit status 1

    def close(self) -> None:
        self._stop.set()
        with self._wake:
            self._wake.trigger_guard_condition()
        self._thread.join()
        self._wake.destroy_when_not_in_use()
        self._node.destroy_node()


class Diagnostics:
    """``/diagnostics`` once a second from ``report() -> (level, message, counters)``."""

    OK, WARN, ERROR = 0, 1, 2

    def __init__(
        self,
        ctx: NodeContext,
        report: Callable[[], tuple[int, str, Mapping[str, object]]],
        period_s: float = 1.0,
    ) -> None:
        from diagnostic_msgs.msg import DiagnosticArray

        self._ctx = ctx
        self._report = report
        self._pub = ctx.node.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self._timer = ctx.node.create_timer(period_s, self.publish)
        self._lock = threading.Lock()

    def publish(self) -> None:
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

        with self._lock:
            level, message, values = self._report()
        msg = DiagnosticArray()
        msg.header.stamp = self._ctx.node.get_clock().now().to_msg()
        status = DiagnosticStatus(
            level=bytes([level]), name=f"insgps/{self._ctx.name}", message=message, hardware_id=self._ctx.name
        )
        status.values = [KeyValue(key=str(k), value=str(v)) for k, v in values.items()]
        msg.status = [status]
        self._pub.publish(msg)
