"""Real-time scheduling (Linux ``SCHED_FIFO``) for a process on the latency path.

Under the normal policy a thread woken by a frame may have to wait for the thread that holds
its core; on the 2-core development VM (``CONFIG_HZ=250``) the bench's frames then spent
2-4.6 ms in one Zenoh hop, against 0.2-0.3 ms usually, and at 240 Hz every frame wakes three
processes in turn (the publisher, the bridge, the subscriber). A ``SCHED_FIFO`` thread
preempts every normal one as soon as it is woken; at priority 1, the lowest, it still yields
to the kernel's own real-time threads, and the kernel's real-time throttling
(``/proc/sys/kernel/sched_rt_runtime_us``, 95 % by default) leaves the other processes their
share should it ever spin.

``request_realtime(priority)`` puts every thread of this process under ``SCHED_FIFO``; the
threads it starts later (Zenoh's, ONNX Runtime's) inherit the policy. ``handbridge serve``
and ``publish`` ask for priority 1 by default (``--realtime-priority``, setting
``realtime_priority``; 0 turns it off); ``handbridge bench`` passes its own flag to both and
takes it for the run, its subscriber's Zenoh session and its own thread
(``threads_started_within``: the calling thread and the threads started in the block, so
that a caller's process keeps its policy). It needs root,
``CAP_SYS_NICE`` or an ``rtprio`` limit (``ulimit -r``, ``/etc/security/limits.conf``);
where it is refused, or on an OS without the call, the process says why in its log (the
bridge also in its status) and runs at normal priority. Measured: docs/measurements.md,
"Real-time priority".
"""

from __future__ import annotations

import argparse
import logging
import os
from collections.abc import Iterator
from contextlib import contextmanager

log = logging.getLogger(__name__)
DEFAULT_PRIORITY = 1
MAX_PRIORITY = 99
TASKS = "/proc/self/task"


def valid_priority(value: object) -> bool:
    """Whether value can be a request: an int (not a bool) in [0, 99]; 0 means off."""
    return isinstance(value, int) and not isinstance(value, bool) and 0 <= value <= MAX_PRIORITY


def priority_arg(text: str) -> int:
    """Argparse type of ``--realtime-priority``: an integer in 0-99."""
    try:
        value = int(text)
    except ValueError:
        value = -1
    if not valid_priority(value):
        raise argparse.ArgumentTypeError(f"must be an integer in 0-{MAX_PRIORITY} (0: normal "
                                         f"priority), got {text!r}")
    return value


def add_argument(parser: argparse.ArgumentParser, default: int | None = DEFAULT_PRIORITY) -> None:
    """``--realtime-priority N`` (default: DEFAULT_PRIORITY; None: the settings file's)."""
    parser.add_argument("--realtime-priority", type=priority_arg, default=default, metavar="N",
                        help=f"SCHED_FIFO priority of this process's threads, 1-{MAX_PRIORITY} "
                        f"(default {DEFAULT_PRIORITY}; 0: normal priority; needs root, "
                        "CAP_SYS_NICE or an rtprio limit, else it runs at normal priority and "
                        "says so)")


def request_realtime(priority: int, tasks: str = TASKS) -> str:
    """Put every thread of this process (the ids in ``tasks``) under ``SCHED_FIFO`` at
    priority (1-99; 0: leave the policy alone). Returns the state: "off", "SCHED_FIFO N",
    "refused: <why>" (nothing changed, logged) or "unsupported: <why>".
    """
    if not valid_priority(priority):
        raise ValueError(f"real-time priority must be an integer in 0-{MAX_PRIORITY}, "
                         f"got {priority!r}")
    if priority == 0:
        return "off"
    if not hasattr(os, "sched_setscheduler"):
        return _unsupported("this OS has no sched_setscheduler")
    try:
        threads = sorted(int(t) for t in os.listdir(tasks))
    except OSError:
        threads = [0]  # no /proc: this thread, and those it starts later
    param = os.sched_param(priority)
    try:
        for tid in threads:
            try:
                os.sched_setscheduler(tid, os.SCHED_FIFO, param)
            except ProcessLookupError:  # a thread that ended meanwhile
                continue
    except OSError as exc:
        _normal(threads)
        why = exc.strerror or str(exc)
        log.warning("real-time priority %d refused (%s; needs root, CAP_SYS_NICE or an rtprio "
                    "limit): running at normal priority", priority, why)
        return f"refused: {why}"
    log.info("real-time priority: SCHED_FIFO %d for %d thread(s)", priority, len(threads))
    return f"SCHED_FIFO {priority}"


@contextmanager
def threads_started_within(priority: int) -> Iterator[str]:
    """The calling thread, for the block's length, and the threads started inside it (a
    Zenoh session's, opened there), which inherit it, run under ``SCHED_FIFO`` at priority.
    Yields the state, as ``request_realtime``.
    """
    if not valid_priority(priority):
        raise ValueError(f"real-time priority must be an integer in 0-{MAX_PRIORITY}, "
                         f"got {priority!r}")
    if priority == 0 or not hasattr(os, "sched_setscheduler"):
        yield "off" if priority == 0 else _unsupported("this OS has no sched_setscheduler")
        return
    before = os.sched_getscheduler(0), os.sched_getparam(0)
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except OSError as exc:
        why = exc.strerror or str(exc)
        log.warning("real-time priority %d refused (%s): running at normal priority",
                    priority, why)
        yield f"refused: {why}"
        return
    try:
        yield f"SCHED_FIFO {priority}"
    finally:
        os.sched_setscheduler(0, *before)


def _normal(threads: list[int]) -> None:
    """Put threads back to the normal policy (after a refusal half-way)."""
    for tid in threads:
        try:
            os.sched_setscheduler(tid, os.SCHED_OTHER, os.sched_param(0))
        except OSError:
            pass


def _unsupported(why: str) -> str:
    log.warning("real-time priority unsupported (%s): running at normal priority", why)
    return f"unsupported: {why}"
