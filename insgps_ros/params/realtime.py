"""Process settings of the latency-critical nodes (imu_sampler, mechanization) and of the ekf, README
"The daemon". The ekf runs at a FIFO priority below the other two (config/ekf.yaml: 10 against 20):
in the normal class a machine at load 7-20 on 2 cores let it lag 50 s behind the IMU, past the
mechanization's ``history_s``, whose INS then refused its corrections and went free-inertial.

``realtime_priority``: 0 keeps the node in Linux's normal time-sharing class; 1..99 puts every
thread of its process (the executor, the DAQ reader, the DDS receive threads) into SCHED_FIFO at
that priority once the node is built, so that on a busy machine a block or a 64 Hz output is
handled when it arrives instead of after other processes' time slices (the latency tail of the
daemon benchmark). It needs CAP_SYS_NICE (root, or ``setcap cap_sys_nice``, or an rtprio limit in
/etc/security/limits.conf); without it the node runs in the normal class and says so in a
warning and in its diagnostics. The graph's realtime work is well under a core, so a FIFO node
cannot take the machine (the kernel's RT throttling, sched_rt_runtime_us, bounds it anyway).

``realtime_max_burst_s``: the safety net for a runaway thread (a busy loop at FIFO priority starves
every normal process on its core; measured with rclpy's experimental EventsExecutor, which spun at
95 % of a core each in two nodes): RLIMIT_RTTIME, the CPU time a realtime thread may use without
blocking once; beyond it the kernel ends the process (SIGXCPU, SIGKILL) and the launcher restarts
it, in the normal class after its restart limit. It must exceed the longest legitimate burst (a
first numba compilation, the release of the blocks that waited for the first clock model).

``INSGPS_REALTIME_PRIORITY`` (environment of ``insgps run`` / ``insgps replay --live``): when set,
the launcher gives every node that has ``realtime_priority`` this value instead of its parameter
file's (0: the normal class). The test fixture of the graph tests sets it to 0
(``tests/conftest.py``), so tests on a shared machine do not take cores at FIFO priority from
each other; a value outside 0..99 or not an integer refuses the start, naming the variable.
"""

from __future__ import annotations

import os

from insgps_ros.params.spec import ConfigError, ParamSpec

MAX_FIFO_PRIORITY = 99
REALTIME_PRIORITY_ENV = "INSGPS_REALTIME_PRIORITY"


def priority_from_environment() -> int | None:
    """``INSGPS_REALTIME_PRIORITY`` (module docstring), None when unset or empty."""
    text = os.environ.get(REALTIME_PRIORITY_ENV, "").strip()
    if not text:
        return None
    try:
        value = int(text)
    except ValueError as err:
        raise ConfigError(
            f"{REALTIME_PRIORITY_ENV}={text!r}: not an integer (0..{MAX_FIFO_PRIORITY})"
        ) from err
    if not 0 <= value <= MAX_FIFO_PRIORITY:
        raise ConfigError(f"{REALTIME_PRIORITY_ENV}={value}: outside 0..{MAX_FIFO_PRIORITY}")
    return value

REALTIME_SPECS: tuple[ParamSpec, ...] = (
    ParamSpec(
        "realtime_priority",
        int,
        "",
        "node process: SCHED_FIFO priority of its threads (1..99), 0 for the normal time-sharing class",
        0,
        MAX_FIFO_PRIORITY,
    ),
    ParamSpec(
        "realtime_max_burst_s",
        float,
        "s",
        "node process: CPU time a realtime thread may run without blocking before the kernel stops it",
        0.1,
        60.0,
    ),
)
