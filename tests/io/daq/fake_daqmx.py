"""A fake NI-DAQmx *driver library* under the real ``nidaqmx`` package.

``nidaqmx`` calls the C library (``libnidaqmx.so`` / ``nicaiu.dll``) through
``nidaqmx._library_interpreter.LibraryInterpreter`` and ``nidaqmx._lib.lib_importer``. This module
replaces only that library: every ``DAQmx*`` C function the backend's calls reach is a Python
callable taking the same ctypes arguments (handles, ``byref`` pointers, numpy buffers) and
returning a DAQmx status code, so ``nidaqmx.Task``, its channel/timing/trigger collections, the
``in_stream`` properties and ``AnalogMultiChannelReader`` all run for real above it. A function not
implemented here makes nidaqmx raise ``DaqFunctionNotSupportedError``, so the backend cannot call
anything this fake does not know.

The simulated device: a continuous acquisition at the configured rate on a crystal with
``rate_error_ppm``, started on the first "PPS" edge (whole seconds of ``gps_of_monotonic``) after
StartTask when a start trigger is configured. Sample values encode the device's absolute sample
number since the first trigger: channel c holds ``c + (n mod 100000) * 1e-5`` V, so a test can
check every sample's index independently of the code under test. The buffer holds
``input_buf_size`` samples; older unread samples are overwritten and the next read fails with
-200279 (DAQmxErrorSamplesNoLongerAvailable), as with DAQmx's default DoNotOverwriteUnreadSamples.
Constant values are those of NIDAQmx.h (as nidaqmx.constants enumerates them).
"""

from __future__ import annotations

import ctypes
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

import numpy as np

DAQMX_VAL_CONT_SAMPS = 10123
DAQMX_VAL_RISING = 10280
ATTR_READ_AVAIL_SAMP_PER_CHAN = 0x1223
ATTR_READ_NUM_CHANS = 0x217B
ATTR_BUF_INPUT_BUF_SIZE = 0x186C
ERR_SAMPLES_NO_LONGER_AVAILABLE = -200279
ERR_INVALID_DEVICE = -200220
ERR_TIMEOUT = -200284


@dataclass
class FakeTask:
    name: str
    channels: list[dict[str, Any]] = field(default_factory=list)
    timing: dict[str, Any] = field(default_factory=dict)
    start_trigger: dict[str, Any] | None = None
    buffer_size: int = 0
    running: bool = False
    start_ns: int | None = None         # monotonic ns of the first sample of this run
    read: int = 0                       # samples read in this run
    origin_ns: int | None = None        # monotonic ns of sample 0 of the first run (absolute numbering)


class FakeDaqmxLibrary:
    def __init__(self, devices: tuple[str, ...] = ("Dev1",), rate_error_ppm: float = 0.0,
                 gps_offset_ns: int = 0) -> None:
        self.devices = devices
        self.rate_error_ppm = rate_error_ppm
        self.gps_offset_ns = gps_offset_ns     # "GPS" = monotonic + offset: PPS at whole GPS seconds
        self.tasks: dict[int, FakeTask] = {}
        self.calls: list[str] = []
        self.last_error = ""
        self._next_handle = 0x1000
        self._functions: dict[str, Callable[..., int]] = {}

    # --------------------------------------------------------------- plumbing
    def __getattr__(self, name: str) -> Any:
        if not name.startswith("DAQmx"):
            raise AttributeError(name)
        impl = getattr(type(self), "_" + name, None)
        if impl is None:
            raise AttributeError(name)      # nidaqmx turns this into DaqFunctionNotSupportedError
        if name not in self._functions:
            self._functions[name] = _CFunction(name, impl.__get__(self))
        return self._functions[name]

    def _task(self, handle: Any) -> FakeTask:
        return self.tasks[int(handle.value)]

    def _fail(self, code: int, message: str) -> int:
        self.last_error = message
        return code

    def now_ns(self) -> int:
        return time.monotonic_ns()

    def next_pps_ns(self, after_ns: int) -> int:
        gps = after_ns + self.gps_offset_ns
        return (gps // 1_000_000_000 + 1) * 1_000_000_000 - self.gps_offset_ns

    def _period_ns(self, task: FakeTask) -> float:
        return 1e9 / float(task.timing["rate"]) / (1.0 + self.rate_error_ppm * 1e-6)

    def acquired(self, task: FakeTask, now_ns: int | None = None) -> int:
        if not task.running or task.start_ns is None:
            return 0
        now = self.now_ns() if now_ns is None else now_ns
        if now < task.start_ns:
            return 0
        return int((now - task.start_ns) / self._period_ns(task)) + 1

    # --------------------------------------------------------------- DAQmx functions
    def _DAQmxGetSystemInfoAttribute(self, attribute: int, value_ref: Any) -> int:
        versions = {0x1272: 2025, 0x1923: 1, 0x2F22: 0}         # MajorVersion, MinorVersion, UpdateVersion
        if attribute not in versions:
            return self._fail(-200077, f"fake: system attribute 0x{attribute:x} not supported")
        value_ref._obj.value = versions[attribute]
        return 0

    def _DAQmxGetTaskAttribute(self, task: Any, attribute: int, value: Any, size: int = 0) -> int:
        t = self._task(task)
        if attribute == 0x1276:                                    # DAQmx_Task_Name (string)
            raw = t.name.encode()
            if size == 0:
                return len(raw) + 1
            value.value = raw[: size - 1]
            return 0
        if attribute == 0x2181:                                    # DAQmx_Task_NumChans (uInt32)
            value._obj.value = len(t.channels)
            return 0
        return self._fail(-200077, f"fake: task attribute 0x{attribute:x} not supported")

    def _DAQmxCreateTask(self, name: str, handle_ref: Any) -> int:
        handle = self._next_handle
        self._next_handle += 1
        self.tasks[handle] = FakeTask(name)
        handle_ref._obj.value = handle
        return 0

    def _DAQmxCreateAIVoltageChan(self, task: Any, physical: str, name: str, terminal: int, lo: float,
                                  hi: float, units: int, scale: str) -> int:
        device = physical.split("/")[0]
        if device not in self.devices:
            return self._fail(ERR_INVALID_DEVICE, f"Device identifier is invalid. Device Specified: {device}")
        self._task(task).channels.append({"physical": physical, "terminal": terminal, "min": lo, "max": hi,
                                          "units": units})
        return 0

    def _DAQmxCfgSampClkTiming(self, task: Any, source: str, rate: float, edge: int, mode: int,
                               samps: int) -> int:
        self._task(task).timing = {"source": source, "rate": rate, "edge": edge, "mode": mode, "samps": samps}
        return 0

    def _DAQmxCfgDigEdgeStartTrig(self, task: Any, source: str, edge: int) -> int:
        self._task(task).start_trigger = {"source": source, "edge": edge}
        return 0

    def _DAQmxSetBufferAttribute(self, task: Any, attribute: int, value: Any) -> int:
        if attribute != ATTR_BUF_INPUT_BUF_SIZE:
            return self._fail(-200077, f"fake: buffer attribute 0x{attribute:x} not supported")
        self._task(task).buffer_size = int(value.value)
        return 0

    def _DAQmxGetReadAttribute(self, task: Any, attribute: int, value_ref: Any) -> int:
        t = self._task(task)
        if attribute == ATTR_READ_AVAIL_SAMP_PER_CHAN:
            value_ref._obj.value = max(0, min(self.acquired(t) - t.read, t.buffer_size + 1))
        elif attribute == ATTR_READ_NUM_CHANS:
            value_ref._obj.value = len(t.channels)
        else:
            return self._fail(-200077, f"fake: read attribute 0x{attribute:x} not supported")
        return 0

    def _DAQmxStartTask(self, task: Any) -> int:
        t = self._task(task)
        now = self.now_ns()
        t.running = True
        t.read = 0
        t.start_ns = self.next_pps_ns(now) if t.start_trigger else now + 1_000_000
        if t.origin_ns is None:
            t.origin_ns = t.start_ns
        self.calls.append("start")
        return 0

    def _DAQmxStopTask(self, task: Any) -> int:
        self._task(task).running = False
        self.calls.append("stop")
        return 0

    def _DAQmxClearTask(self, task: Any) -> int:
        self.tasks.pop(int(task.value), None)
        self.calls.append("clear")
        return 0

    def _DAQmxTaskControl(self, task: Any, action: int) -> int:
        return 0

    def _DAQmxReadAnalogF64(self, task: Any, n: int, timeout: float, fill_mode: int, array: np.ndarray,
                            size: int, read_ref: Any, reserved: Any) -> int:
        t = self._task(task)
        if self.acquired(t) - t.read > t.buffer_size:
            read_ref._obj.value = 0
            return self._fail(ERR_SAMPLES_NO_LONGER_AVAILABLE,
                              "The application is not able to keep up with the hardware acquisition.")
        deadline = time.monotonic() + timeout
        while self.acquired(t) - t.read < n:
            if time.monotonic() > deadline:
                read_ref._obj.value = 0
                return self._fail(ERR_TIMEOUT, "Wait Until Done did not indicate that the task was done")
            time.sleep(0.001)
        assert t.start_ns is not None and t.origin_ns is not None
        first_abs = round((t.start_ns - t.origin_ns) / self._period_ns(t)) + t.read
        index = first_abs + np.arange(n)
        values = np.arange(len(t.channels))[:, None] + (index % 100_000)[None, :] * 1e-5
        assert fill_mode == 0 and size == array.size            # GroupByChannel
        array.reshape(len(t.channels), n)[:] = values
        t.read += n
        read_ref._obj.value = n
        return 0

    def _DAQmxGetExtendedErrorInfo(self, buffer: Any, size: int) -> int:
        buffer.value = self.last_error.encode()[: size - 1]
        return 0

    def _DAQmxGetErrorString(self, code: int, buffer: Any, size: int) -> int:
        if buffer is None:
            return len(self.last_error) + 1
        buffer.value = self.last_error.encode()[: size - 1]
        return 0


def decode_index(samples: np.ndarray) -> np.ndarray:
    """The absolute sample numbers (mod 100000) a block's channel 0 encodes."""
    return np.rint(samples[:, 0] / 1e-5).astype(np.int64)


class _CFunction:
    """What ``ctypes`` gives for a C function: callable, with ``argtypes`` nidaqmx sets once."""

    def __init__(self, name: str, impl: Callable[..., int]) -> None:
        self.__name__ = name
        self.argtypes: Any = None
        self.restype: Any = ctypes.c_int32
        self._impl = impl

    def __call__(self, *args: Any) -> int:
        return self._impl(*args)


@contextmanager
def installed(fake: FakeDaqmxLibrary) -> Iterator[FakeDaqmxLibrary]:
    """Make nidaqmx load ``fake`` as its driver library for the duration."""
    from nidaqmx import _lib

    importer = _lib.lib_importer
    saved = (importer._windll, importer._cdll, importer._encoding)
    importer._windll = _lib.DaqFunctionImporter(fake)
    importer._cdll = _lib.DaqFunctionImporter(fake)
    importer._encoding = "utf-8"
    try:
        yield fake
    finally:
        importer._windll, importer._cdll, importer._encoding = saved


