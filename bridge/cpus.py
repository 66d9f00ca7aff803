"""A core of its own for the bridge, when the demo and the bench start it beside their
publisher and subscriber (as in a deployment where the tracker and the game engine are other
machines or other cores: ``taskset -c N handbridge serve`` by hand).

Linux only (``os.sched_setaffinity``); elsewhere, or with one core, nothing is pinned. The
mask is the calling thread's: the processes and threads it starts afterwards inherit it
(Zenoh's, when a session opens after), the threads already running keep theirs.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Callable
from typing import TypeVar

log = logging.getLogger(__name__)
T = TypeVar("T")
Split = tuple[set[int], set[int]]


def cpu_split() -> Split | None:
    """(the bridge's cores, everyone else's): the last usable core for the bridge, the rest
    for the others; None with fewer than two cores or no affinity support (macOS, Windows).
    """
    if not hasattr(os, "sched_setaffinity"):
        return None
    cores = sorted(os.sched_getaffinity(0))
    if len(cores) < 2:
        return None
    return {cores[-1]}, set(cores[:-1])


def pin_this_thread(cores: set[int] | None) -> bool:
    """Run the calling thread on cores (None: leave it), best effort; whether it did."""
    if cores is None:
        return False
    try:
        os.sched_setaffinity(0, cores)
    except OSError as exc:  # a cpuset changed under us: run unpinned
        log.warning("cannot pin to cores %s: %s", sorted(cores), exc)
        return False
    return True


def start_on_own_core(start: Callable[[], T]) -> tuple[T, Split | None, set[int] | None]:
    """start() (the bridge's process) with this thread on the last core, then this thread on
    the others.

    Returns start()'s result, the split in force (None: nothing pinned) and the cores this
    thread had before, to give back with ``pin_this_thread`` when done.
    """
    split = cpu_split()
    before = os.sched_getaffinity(0) if split else None
    pinned = pin_this_thread(split[0] if split else None)
    try:
        started = start()
    except BaseException:
        pin_this_thread(before)
        raise
    pinned = pin_this_thread(split[1] if split else None) and pinned
    return started, (split if pinned else None), before
