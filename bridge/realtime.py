"""Real-time scheduling (Linux ``SCHED_FIFO``) for a process on the latency path.

Under the normal policy a thread woken by a frame may have to wait for the thread that holds
its core; on the 2-core development VM (``CONFIG_HZ=250``) the bench's frames then spent
2-4.6 ms in one Zenoh hop, against 0.2-0.3 ms usually, and at 240 Hz every frame wakes three
processes in turn (the publisher, the bridge, the subscriber). A ``SCHED_FIFO`` thread
preempts every normal one as soon as it is woken (not one of its own priority: those take
turns as each blocks); priority 1, the lowest, still yields to the kernel's own real-time
threads. Should one spin, the kernel's real-time throttling (``sched_rt_runtime_us``: 950,000
of every 1,000,000 us by default, none where it is -1) leaves normal tasks 5 % of a CPU.

``request_realtime(priority)`` puts every thread of this process under ``SCHED_FIFO``; the
threads it starts later (Zenoh's, ONNX Runtime's) inherit the policy, which is why the
commands ask before they open Zenoh: zenoh-python keeps one set of runtime threads per
process, started with the first session. ``handbridge serve``, ``publish`` and ``bench``
ask for priority 1 by default (``--realtime-priority``, setting ``realtime_priority``; 0
turns it off); ``process_policy()`` says what is in force. It needs root, ``CAP_SYS_NICE``
or an ``rtprio`` limit (``ulimit -r``, ``/etc/security/limits.conf``); where it is refused,
or on an OS without the call, the process says why in its log (the bridge also in its status)
and keeps the policy it had. Measured: docs/measurements.md, "Real-time priority".

A child process inherits the policy too: one that computes for a second (the bridge's
auto-calibration) would hold a core from the frames' threads, so it is started from a thread
that called ``background_priority()`` (the normal policy, niceness at least
``BACKGROUND_NICENESS``; no privilege needed).
"""

from __future__ import annotations

import argparse
import logging
import os

log = logging.getLogger(__name__)
DEFAULT_PRIORITY = 1
MAX_PRIORITY = 99
BACKGROUND_NICENESS = 10
"""Niceness of background work (``background_priority``): it yields to normal tasks too."""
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
    priority (1-99; 0: leave the policy alone). Returns the state: "SCHED_FIFO N", "refused:
    <why>" (logged; each thread keeps the policy it had), "unsupported: <why>", or for 0 the
    policy in force (``process_policy``).
    """
    if not valid_priority(priority):
        raise ValueError(f"real-time priority must be an integer in 0-{MAX_PRIORITY}, "
                         f"got {priority!r}")
    if priority == 0:
        return process_policy(tasks)
    if not hasattr(os, "sched_setscheduler"):
        log.warning("real-time priority unsupported (this OS has no sched_setscheduler): "
                    "running at normal priority")
        return "unsupported: this OS has no sched_setscheduler"
    before = _policies(_threads(tasks))
    param = os.sched_param(priority)
    try:
        for tid in before:
            try:
                os.sched_setscheduler(tid, os.SCHED_FIFO, param)
            except ProcessLookupError:  # a thread that ended meanwhile
                continue
    except OSError as exc:
        _restore(before)
        why = exc.strerror or str(exc)
        log.warning("real-time priority %d refused (%s; needs root, CAP_SYS_NICE or an rtprio "
                    "limit): running at normal priority", priority, why)
        return f"refused: {why}"
    log.info("real-time priority: SCHED_FIFO %d for %d thread(s)", priority, len(before))
    return f"SCHED_FIFO {priority}"


def background_priority() -> None:
    """Put the calling thread under the normal policy at niceness BACKGROUND_NICENESS at
    least, for background work in a real-time process: the threads and the processes it
    starts then inherit that instead of ``SCHED_FIFO``. Lowering a priority needs no
    privilege; where the OS has no such calls nothing changes.
    """
    if hasattr(os, "sched_setscheduler"):
        try:
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
        except OSError:  # a SCHED_IDLE thread may not leave it unprivileged: it stays there
            pass
    if hasattr(os, "setpriority"):
        nice = max(os.getpriority(os.PRIO_PROCESS, 0), BACKGROUND_NICENESS)
        os.setpriority(os.PRIO_PROCESS, 0, nice)  # the calling thread on Linux


def process_policy(tasks: str = TASKS) -> str:
    """The policy in force for this process's threads: "SCHED_FIFO N" (all of them, at N),
    "normal" (none under a real-time policy), "mixed: K of T threads SCHED_FIFO" or
    "unknown" (no way to ask).
    """
    if not hasattr(os, "sched_getscheduler"):
        return "unknown"
    policies = _policies(_threads(tasks))
    if not policies:
        return "unknown"
    fifo = [p.sched_priority for policy, p in policies.values() if policy == os.SCHED_FIFO]
    if not fifo:
        return "normal"
    if len(fifo) == len(policies) and len(set(fifo)) == 1:
        return f"SCHED_FIFO {fifo[0]}"
    return f"mixed: {len(fifo)} of {len(policies)} threads SCHED_FIFO"


def _threads(tasks: str) -> list[int]:
    """The thread ids of this process (``tasks``; without /proc: [0], this thread)."""
    try:
        return sorted(int(t) for t in os.listdir(tasks))
    except OSError:
        return [0]


def _policies(threads: list[int]) -> dict[int, tuple[int, os.sched_param]]:
    """Each thread's (policy, param); threads that ended meanwhile left out."""
    out = {}
    for tid in threads:
        try:
            out[tid] = os.sched_getscheduler(tid), os.sched_getparam(tid)
        except OSError:
            continue
    return out


def _restore(policies: dict[int, tuple[int, os.sched_param]]) -> None:
    """Give threads back the policies they had (after a refusal half-way)."""
    for tid, (policy, param) in policies.items():
        try:
            os.sched_setscheduler(tid, policy, param)
        except OSError:
            continue
