"""bridge.realtime: SCHED_FIFO for a process's threads, refused or unsupported without harm."""

from __future__ import annotations

import argparse
import logging
import os
import subprocess
import sys

import pytest

from bridge import realtime
from bridge.realtime import (
    BACKGROUND_NICENESS,
    background_priority,
    priority_arg,
    process_policy,
    request_realtime,
    valid_priority,
)

linux_only = pytest.mark.skipif(not hasattr(os, "sched_setscheduler"),
                                reason="no sched_setscheduler on this OS")


class _FakeScheduler:
    """os.sched_* on fake thread ids: a policy table; set() raises where told."""

    def __init__(self, monkeypatch, policies: dict[int, tuple[int, int]], fail: dict[int, OSError]):
        self.policies, self.fail, self.calls = dict(policies), fail, []
        for name, fn in (("sched_setscheduler", self.set), ("sched_getscheduler", self.get),
                         ("sched_getparam", self.param)):
            monkeypatch.setattr(os, name, fn, raising=False)

    def set(self, tid, policy, param):
        self.calls.append((tid, policy, param.sched_priority))
        if tid in self.fail and policy == os.SCHED_FIFO:
            raise self.fail[tid]
        self.policies[tid] = (policy, param.sched_priority)

    def get(self, tid):
        return self.policies[tid][0]

    def param(self, tid):
        return os.sched_param(self.policies[tid][1])


def _tasks(tmp_path, tids):
    for tid in tids:
        (tmp_path / str(tid)).mkdir()
    return str(tmp_path)


def test_a_priority_is_an_integer_from_0_to_99():
    assert all(valid_priority(p) for p in (0, 1, 99))
    assert not any(valid_priority(p) for p in (-1, 100, 1.0, True, "1", None))
    assert priority_arg("5") == 5
    for bad in ("-1", "100", "x", "1.5"):
        with pytest.raises(argparse.ArgumentTypeError, match="0-99"):
            priority_arg(bad)
    with pytest.raises(ValueError, match="0-99"):
        request_realtime(100)


def test_priority_0_leaves_the_policy_alone_and_says_what_it_is(monkeypatch):
    monkeypatch.setattr(os, "sched_setscheduler", None, raising=False)  # would fail if called
    assert request_realtime(0) == process_policy()


@linux_only
def test_every_thread_and_zenohs_get_the_policy_or_none_does():
    """In a child process (this one keeps its policy): as root SCHED_FIFO everywhere, Zenoh's
    runtime threads included, else a refusal and the normal policy everywhere.
    """
    code = """
import threading, zenoh
from bridge.realtime import process_policy, request_realtime
from bridge.zenoh_config import loopback_config
early = threading.Event(); threading.Thread(target=early.wait, daemon=True).start()
state = request_realtime(1)
with zenoh.open(loopback_config()) as session:
    print(state); print(process_policy())
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=60, check=True).stdout.splitlines()
    state, policy = out[0], out[1]
    if state == "SCHED_FIFO 1":
        assert policy == "SCHED_FIFO 1"
    else:
        assert state.startswith("refused: ") and policy == "normal"


def test_a_refusal_is_logged_and_gives_each_thread_its_own_policy_back(tmp_path, monkeypatch,
                                                                       caplog):
    batch = getattr(os, "SCHED_BATCH", 3)
    sched = _FakeScheduler(monkeypatch, {11: (batch, 0), 12: (0, 0), 13: (0, 0)},
                           {12: PermissionError(1, "Operation not permitted")})
    with caplog.at_level(logging.WARNING, logger="bridge.realtime"):
        state = request_realtime(3, tasks=_tasks(tmp_path, (11, 12, 13)))
    assert state == "refused: Operation not permitted" and "normal priority" in caplog.text
    assert sched.calls[:2] == [(11, os.SCHED_FIFO, 3), (12, os.SCHED_FIFO, 3)]
    assert sched.policies == {11: (batch, 0), 12: (0, 0), 13: (0, 0)}  # 11 back to SCHED_BATCH


def test_a_thread_that_ended_meanwhile_is_skipped(tmp_path, monkeypatch):
    sched = _FakeScheduler(monkeypatch, {21: (0, 0), 22: (0, 0)},
                           {21: ProcessLookupError(3, "No such process")})
    assert request_realtime(2, tasks=_tasks(tmp_path, (21, 22))) == "SCHED_FIFO 2"
    assert sched.policies[22] == (os.SCHED_FIFO, 2) and sched.policies[21] == (0, 0)


def test_background_work_leaves_real_time_and_never_gains_priority(monkeypatch):
    """The calling thread (id 0) to the normal policy at niceness BACKGROUND_NICENESS, or
    kept nicer; where leaving its policy is refused (SCHED_IDLE) it is reniced all the same.
    """
    fifo = os.SCHED_FIFO if hasattr(os, "SCHED_FIFO") else 1
    monkeypatch.setattr(os, "SCHED_FIFO", fifo, raising=False)
    monkeypatch.setattr(os, "SCHED_OTHER", 0, raising=False)
    nice = {}
    monkeypatch.setattr(os, "getpriority", lambda which, tid: nice[tid], raising=False)
    monkeypatch.setattr(os, "setpriority", lambda which, tid, n: nice.__setitem__(tid, n),
                        raising=False)
    for start_nice, want_nice in ((0, BACKGROUND_NICENESS), (15, 15)):
        sched, nice[0] = _FakeScheduler(monkeypatch, {0: (fifo, 1)}, {}), start_nice
        background_priority()
        assert sched.policies[0] == (0, 0) and nice[0] == want_nice

    def refuse(tid, policy, param):
        raise PermissionError(1, "Operation not permitted")

    monkeypatch.setattr(os, "sched_setscheduler", refuse, raising=False)
    nice[0] = 0
    background_priority()
    assert nice[0] == BACKGROUND_NICENESS


def test_the_policy_in_force_is_read_off_every_thread(tmp_path, monkeypatch):
    fifo = os.SCHED_FIFO if hasattr(os, "SCHED_FIFO") else 1
    monkeypatch.setattr(os, "SCHED_FIFO", fifo, raising=False)
    tasks = _tasks(tmp_path, (1, 2, 3))
    _FakeScheduler(monkeypatch, {1: (fifo, 4), 2: (fifo, 4), 3: (fifo, 4)}, {})
    assert process_policy(tasks) == "SCHED_FIFO 4"
    _FakeScheduler(monkeypatch, {1: (fifo, 4), 2: (0, 0), 3: (0, 0)}, {})
    assert process_policy(tasks) == "mixed: 1 of 3 threads SCHED_FIFO"
    _FakeScheduler(monkeypatch, {1: (0, 0), 2: (0, 0), 3: (0, 0)}, {})
    assert process_policy(tasks) == "normal"


def test_an_os_without_the_call_keeps_its_policy(monkeypatch, caplog):
    monkeypatch.delattr(os, "sched_setscheduler", raising=False)
    monkeypatch.delattr(os, "sched_getscheduler", raising=False)
    with caplog.at_level(logging.WARNING, logger="bridge.realtime"):
        assert request_realtime(1).startswith("unsupported: ")
    assert "normal priority" in caplog.text
    assert process_policy() == "unknown"


def test_the_commands_take_the_flag():
    from bridge.cli import build_parser

    for cmd, default in (("serve", None), ("publish", realtime.DEFAULT_PRIORITY),
                         ("bench", realtime.DEFAULT_PRIORITY)):
        assert build_parser([cmd]).parse_args([cmd]).realtime_priority == default
        argv = [cmd, "--realtime-priority", "0"]
        assert build_parser(argv).parse_args(argv).realtime_priority == 0
