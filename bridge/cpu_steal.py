"""CPU time the hypervisor took from this machine (steal), read from Linux's ``/proc/stat``.

On a virtual machine, steal is time a vCPU was ready to run while its host ran something
else: a frame that arrives then waits, whatever the code costs. ``handbridge bench`` reports
the share of all CPU time stolen during its main run, so that a slow run can be told from slow
code. The first line of ``/proc/stat`` sums every core's time in USER_HZ ticks: ``cpu user nice
system idle iowait irq softirq steal guest guest_nice`` (proc(5); guest time is already
counted in user and nice). Elsewhere (no such file, another OS) nothing is known: None.
"""

from __future__ import annotations

from typing import NamedTuple

PROC_STAT = "/proc/stat"


class CpuTimes(NamedTuple):
    """All cores' CPU time since boot (ticks): everything, and the part of it stolen."""

    total: int
    steal: int


def read_cpu_times(path: str = PROC_STAT) -> CpuTimes | None:
    """The machine's CPU times now; None when the file is missing or not in that format."""
    try:
        with open(path) as f:
            first = f.readline().split()
    except OSError:
        return None
    if len(first) < 9 or first[0] != "cpu":
        return None
    try:
        ticks = [int(v) for v in first[1:9]]  # user .. steal: guest is inside user and nice
    except ValueError:
        return None
    return CpuTimes(total=sum(ticks), steal=ticks[7])


def steal_fraction(before: CpuTimes | None, after: CpuTimes | None) -> float | None:
    """Share of the CPU time between two readings that was stolen, in [0, 1]; None when a
    reading is missing, no time passed between them or the steal counter went back.
    """
    if before is None or after is None or after.total <= before.total:
        return None
    if after.steal < before.steal:  # a counter stepped back: nothing known
        return None
    return min((after.steal - before.steal) / (after.total - before.total), 1.0)
