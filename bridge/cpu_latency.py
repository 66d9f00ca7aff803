"""A CPU latency request (Linux PM QoS, ``/dev/cpu_dma_latency``) held while the bridge runs.

An idle core sleeps in an idle state, and a frame that arrives then waits for it to wake up.
While a process holds the device open with a value written to it, the kernel keeps every core
out of the idle states that take longer than that to leave (kernel documentation, "PM Quality
Of Service Interface"); 0 us leaves only polling: an idle core spins, the wake-up costs
nothing, and the core draws its full power while idle (a VM's vCPU stays busy on its host).
Closing the device, or the process ending, withdraws the request.

``handbridge serve`` holds one of 0 us by default while frames flow: from a frame after
``IDLE_RELEASE_S`` without any until that long without one again, so that an idle bridge
leaves the cores to sleep (setting ``cpu_latency_us``, flag ``--cpu-latency-us N``, ``off``:
none). Writing needs root or access to the device (``chmod``/a udev rule); where it cannot be
held (another OS, no permission) the bridge says why in its log and in its status, runs
without it and does not ask again.

Only a cpuidle driver acts on the request: without one (``/sys/devices/system/cpu/cpuidle/
current_driver`` reads "none", as in the EPYC VM of 2026-12-18) an idle core halts whatever
was asked. The request then holds but does nothing, and the state, the log and the status say
so. With one (``haltpoll`` in the Xeon VM and in the EPYC VM of 2026-12-21) 0 us keeps idle
vCPUs polling, so the host does not hand their cores to another guest in between frames
(``bridge.cpu_steal``: the bench's share of CPU time stolen fell from 12-19 % to 0.4 %).
"""

from __future__ import annotations

import argparse
import logging
import os
import struct
from dataclasses import dataclass

log = logging.getLogger(__name__)
DEVICE = "/dev/cpu_dma_latency"
CPUIDLE_DRIVER = "/sys/devices/system/cpu/cpuidle/current_driver"
IDLE_RELEASE_S = 1.0
"""The bridge withdraws its request after this long without a frame (s)."""
OFF = "off"
"""``--cpu-latency-us off``: no request."""


def read_cpuidle_driver(path: str = CPUIDLE_DRIVER) -> str | None:
    """The kernel's cpuidle driver ("none": idle cores halt whatever is asked; None: unknown)."""
    try:
        with open(path) as f:
            return f.read().strip()
    except OSError:
        return None


def valid_us(value: object) -> bool:
    """Whether value can be a request: an int (not a bool) of microseconds in [0, 2**31)."""
    return isinstance(value, int) and not isinstance(value, bool) and 0 <= value < 2**31


def latency_arg(text: str) -> int | str:
    """The ``--cpu-latency-us`` value: microseconds (an integer >= 0) or ``off``."""
    if text == OFF:
        return OFF
    if text.isascii() and text.isdigit() and valid_us(int(text)):
        return int(text)
    raise argparse.ArgumentTypeError(f"expected microseconds (an integer >= 0) or {OFF!r}, "
                                     f"got {text!r}")


@dataclass
class CpuLatencyRequest:
    """A request for idle-state exit latencies of at most max_us microseconds on every core.

    ``hold()`` opens the device and writes the value; ``release()`` closes it (idempotent).
    ``state`` says what happened: "not held" (not yet), "held N us", "held N us (no effect: no
    cpuidle driver)", "refused: <why>" or "released". cpuidle_driver: the sysfs file naming the
    driver.
    """

    max_us: int
    device: str = DEVICE
    cpuidle_driver: str = CPUIDLE_DRIVER

    def __post_init__(self) -> None:
        if not valid_us(self.max_us):
            raise ValueError(f"cpu latency must be an integer of microseconds >= 0, "
                             f"got {self.max_us!r}")
        self._fd: int | None = None
        self._held_before = False
        self.state = "not held"

    @property
    def held(self) -> bool:
        """Whether the request is in force (the device open with the value written)."""
        return self._fd is not None

    @property
    def refused(self) -> bool:
        """Whether the last ``hold()`` was refused (asking again would be refused again)."""
        return self.state.startswith("refused")

    def hold(self) -> bool:
        """Open the device and write the request (a native 32-bit int); whether it holds."""
        if self._fd is not None:
            return True
        try:
            fd = os.open(self.device, os.O_WRONLY)
        except OSError as exc:
            return self._refused(exc)
        try:
            os.write(fd, struct.pack("=i", self.max_us))
        except OSError as exc:
            os.close(fd)
            return self._refused(exc)
        self._fd = fd
        self.state = f"held {self.max_us} us"
        first, self._held_before = not self._held_before, True  # say it once, not per stream
        if self._no_cpuidle_driver():
            self.state += " (no effect: no cpuidle driver)"
            if first:
                log.warning("CPU latency request of %d us held, but this kernel has no "
                            "cpuidle driver (%s): idle cores halt regardless", self.max_us,
                            self.cpuidle_driver)
        elif first:
            log.info("CPU latency request of %d us held (%s)", self.max_us, self.device)
        return True

    def _no_cpuidle_driver(self) -> bool:
        """Whether the kernel says it has no cpuidle driver (unreadable: not known, False)."""
        return read_cpuidle_driver(self.cpuidle_driver) == "none"

    def release(self) -> None:
        """Withdraw the request (nothing when not held)."""
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None
            self.state = "released"

    def _refused(self, exc: OSError) -> bool:
        why = f"{exc.strerror or exc} ({self.device})"
        self.state = f"refused: {why}"
        log.warning("cannot hold a CPU latency request of %d us: %s; running without it",
                    self.max_us, why)
        return False

    def __enter__(self) -> CpuLatencyRequest:
        self.hold()
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()
