"""A node process stops when its launcher is gone.

The launcher starts every node in a session of its own (``start_new_session``: a Ctrl-C on the
terminal reaches the launcher, which stops the nodes in order). A launcher killed outright
(SIGKILL, the OOM killer, a test's timeout) cannot stop them: they would run on as orphans,
holding the ROS domain, the serial ports and an open bag (seen: six nodes left running for 80
minutes after a test's timeout killed their launcher, and their messages reached another test's
graph on the same domain). So the launcher names itself in ``INSGPS_LAUNCHER_PID``, and a process
started with it watches its parent: once the parent is no longer that process it sends itself
SIGTERM, the stop the launcher would have sent (the nodes' signal handlers shut down cleanly, the
recorder closes its bag). PR_SET_PDEATHSIG is not used: it fires when the *thread* that started
the child ends, not the launcher.
"""

from __future__ import annotations

import logging
import os
import signal
import threading
import time

LAUNCHER_PID_ENV = "INSGPS_LAUNCHER_PID"
# how often a node looks at its parent (s): a node outlives a killed launcher by at most this
CHECK_PERIOD_S = 1.0

log = logging.getLogger("insgps.orphan")


def stop_when_orphaned(name: str) -> threading.Thread | None:
    """Start the watch when the launcher named itself (None otherwise: a node started by hand)."""
    value = os.environ.get(LAUNCHER_PID_ENV)
    if not value:
        return None
    try:
        launcher = int(value)
    except ValueError:
        log.warning("%s: %s=%r is not a process id: not watching the launcher", name, LAUNCHER_PID_ENV, value)
        return None

    def watch() -> None:
        while os.getppid() == launcher:
            time.sleep(CHECK_PERIOD_S)
        log.warning("%s: the launcher (pid %d) is gone: stopping", name, launcher)
        os.kill(os.getpid(), signal.SIGTERM)

    thread = threading.Thread(target=watch, name=f"{name}-launcher-watch", daemon=True)
    thread.start()
    return thread
