"""Process supervision for ``insgps run``: each node its own OS process, restarted when it dies.

A :class:`Supervisor` starts :class:`ProcessSpec` commands, each in its own session (a terminal's
Ctrl-C reaches the launcher only, which then stops the children in order), polls them, and
restarts one that exited unexpectedly, at most ``max_restarts`` times within ``restart_window_s``
(each restart logged with the exit status). An exit with :data:`EXIT_CONFIG` means the node refused
its configuration: restarting cannot help, so the run fails at once, naming the node. A node that
cannot be kept alive ends the run with a non-zero status. :meth:`Supervisor.stop` sends SIGINT
(rclpy shuts down cleanly), then SIGTERM, then SIGKILL to whatever still runs, each after
``stop_timeout_s``.
"""

from __future__ import annotations

import contextlib
import logging
import os
import signal
import subprocess
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

log = logging.getLogger("insgps.run")

EXIT_OK = 0
EXIT_CONFIG = 2  # a node refused its parameters (node, key, value, allowed in its log)
EXIT_GAVE_UP = 3  # the launcher could not keep a node alive


@dataclass(frozen=True)
class ProcessSpec:
    name: str
    argv: Sequence[str]
    env: dict[str, str] | None = None
    restart: bool = True  # False: a helper whose exit ends nothing (e.g. a simulator)
    critical: bool = True  # a critical process that cannot be kept alive fails the run
    pass_fds: tuple[int, ...] = ()
    log_path: str | None = None  # child stdout+stderr go here (default: inherited)
    stop_last: bool = False  # stopped after all others (a recorder: it sees everything)
    stop_timeout_s: float | None = None  # per-signal wait when stopping (default: the supervisor's)


@dataclass
class _Child:
    spec: ProcessSpec
    popen: subprocess.Popen[bytes]
    started: float
    restarts: deque[float] = field(default_factory=deque)
    gave_up: bool = False


class Supervisor:
    def __init__(
        self,
        specs: Sequence[ProcessSpec],
        *,
        max_restarts: int = 3,
        restart_window_s: float = 60.0,
        stop_timeout_s: float = 5.0,
        on_restart: Callable[[str, int], None] | None = None,
    ) -> None:
        self.specs = list(specs)
        self.max_restarts = max_restarts
        self.restart_window_s = restart_window_s
        self.stop_timeout_s = stop_timeout_s
        self.on_restart = on_restart
        self.children: dict[str, _Child] = {}
        self.failure: str | None = None
        self.exit_status = EXIT_OK
        self.restart_counts: dict[str, int] = {}

    def _spawn(self, spec: ProcessSpec) -> subprocess.Popen[bytes]:
        out = None
        if spec.log_path is not None:
            out = open(spec.log_path, "ab")  # noqa: SIM115 -- closed right after the spawn
        popen = subprocess.Popen(
            list(spec.argv),
            env=spec.env,
            start_new_session=True,
            pass_fds=spec.pass_fds,
            stdout=out,
            stderr=subprocess.STDOUT if out is not None else None,
        )
        if out is not None:
            out.close()  # the child holds its own copy of the descriptor
        return popen

    def start(self) -> None:
        for spec in self.specs:
            self.children[spec.name] = _Child(spec, self._spawn(spec), time.monotonic())
            self.restart_counts[spec.name] = 0
            log.info("started %s (pid %d)", spec.name, self.children[spec.name].popen.pid)

    def pids(self) -> dict[str, int]:
        return {name: c.popen.pid for name, c in self.children.items() if c.popen.poll() is None}

    def poll(self) -> bool:
        """Check every child once; restart the dead ones. False once the run has failed."""
        now = time.monotonic()
        for name, child in self.children.items():
            code = child.popen.poll()
            if code is None or child.gave_up:
                continue
            spec = child.spec
            how = f"signal {-code}" if code < 0 else f"status {code}"
            if code == EXIT_CONFIG:
                log.error(
                    "%s refused its configuration (exit %d): not restarted; see its log above", name, code
                )
                child.gave_up = True
                self._fail(f"{name} refused its configuration", EXIT_CONFIG)
                continue
            if not spec.restart:
                log.info("%s ended (%s)", name, how)
                child.gave_up = True
                continue
            while child.restarts and now - child.restarts[0] > self.restart_window_s:
                child.restarts.popleft()
            if len(child.restarts) >= self.max_restarts:
                log.error(
                    "%s died (%s) %d times within %.0f s: giving up",
                    name,
                    how,
                    len(child.restarts) + 1,
                    self.restart_window_s,
                )
                child.gave_up = True
                if spec.critical:
                    self._fail(f"{name} could not be kept alive", EXIT_GAVE_UP)
                continue
            child.restarts.append(now)
            self.restart_counts[name] += 1
            log.warning(
                "%s died (%s) after %.1f s: restarting (%d of at most %d within %.0f s)",
                name,
                how,
                now - child.started,
                len(child.restarts),
                self.max_restarts,
                self.restart_window_s,
            )
            child.popen = self._spawn(spec)
            child.started = now
            if self.on_restart is not None:
                self.on_restart(name, code)
        return self.failure is None

    def _fail(self, why: str, status: int) -> None:
        if self.failure is None:
            self.failure = why
            self.exit_status = status

    def stop(self) -> None:
        """Stop every child: SIGINT, then SIGTERM, then SIGKILL; ``stop_last`` children after the rest."""
        children = list(reversed(list(self.children.values())))
        self._stop_group([c for c in children if not c.spec.stop_last])
        for child in children:
            if child.spec.stop_last:
                self._stop_group([child])

    def _stop_group(self, group: list[_Child]) -> None:
        running = [c for c in group if c.popen.poll() is None]
        if not running:
            return
        timeout = max(c.spec.stop_timeout_s or self.stop_timeout_s for c in running)
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            for child in running:
                if child.popen.poll() is None:
                    with contextlib.suppress(ProcessLookupError):  # exited meanwhile
                        os.killpg(child.popen.pid, sig)
            deadline = time.monotonic() + timeout
            while time.monotonic() < deadline and any(c.popen.poll() is None for c in running):
                time.sleep(0.05)
            still = [c for c in running if c.popen.poll() is None]
            if not still:
                break
            if sig is not signal.SIGKILL:
                log.warning(
                    "%s still running %.0f s after %s: sending the next signal",
                    ", ".join(c.spec.name for c in still),
                    timeout,
                    signal.Signals(sig).name,
                )
            running = still
        for child in self.children.values():
            code = child.popen.poll()
            if code is not None and code not in (0, -signal.SIGINT, -signal.SIGTERM) and not child.gave_up:
                log.info("%s exited with status %d on stop", child.spec.name, code)
