"""bridge.realtime: SCHED_FIFO for a process's threads, refused or unsupported without harm."""

from __future__ import annotations

import argparse
import logging
import os
import subprocess
import sys
import threading

import pytest

from bridge import realtime
from bridge.realtime import priority_arg, request_realtime, threads_started_within, valid_priority

linux_only = pytest.mark.skipif(not hasattr(os, "sched_setscheduler"),
                                reason="no sched_setscheduler on this OS")


def test_a_priority_is_an_integer_from_0_to_99():
    assert all(valid_priority(p) for p in (0, 1, 99))
    assert not any(valid_priority(p) for p in (-1, 100, 1.0, True, "1", None))
    assert priority_arg("5") == 5
    for bad in ("-1", "100", "x", "1.5"):
        with pytest.raises(argparse.ArgumentTypeError, match="0-99"):
            priority_arg(bad)
    with pytest.raises(ValueError, match="0-99"):
        request_realtime(100)


def test_priority_0_leaves_the_policy_alone(monkeypatch):
    monkeypatch.setattr(os, "sched_setscheduler", None, raising=False)  # would fail if called
    assert request_realtime(0) == "off"
    with threads_started_within(0) as state:
        assert state == "off"


@linux_only
def test_every_thread_and_those_started_later_get_the_policy_or_none_does():
    """In a child process (this one keeps its policy): as root SCHED_FIFO everywhere, else a
    refusal and the normal policy everywhere.
    """
    code = """
import os, threading, time
from bridge.realtime import request_realtime
early = threading.Event(); threading.Thread(target=early.wait, daemon=True).start()
state = request_realtime(1)
late = []
t = threading.Thread(target=lambda: late.append(os.sched_getscheduler(0))); t.start(); t.join()
tids = [int(x) for x in os.listdir("/proc/self/task")]
print(state)
print(sorted({os.sched_getscheduler(tid) for tid in tids}), late)
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=60, check=True).stdout.splitlines()
    state, policies = out[0], out[1]
    if state == "SCHED_FIFO 1":
        assert policies == f"[{os.SCHED_FIFO}] [{os.SCHED_FIFO}]"
    else:
        assert state.startswith("refused: ")
        assert policies == f"[{os.SCHED_OTHER}] [{os.SCHED_OTHER}]"


def test_a_refusal_is_logged_and_undoes_the_threads_already_set(tmp_path, monkeypatch, caplog):
    for tid in (11, 12, 13):
        (tmp_path / str(tid)).mkdir()
    calls = []

    def setscheduler(tid, policy, param):
        calls.append((tid, policy))
        if tid == 12 and policy == os.SCHED_FIFO:
            raise PermissionError(1, "Operation not permitted")

    monkeypatch.setattr(os, "sched_setscheduler", setscheduler, raising=False)
    monkeypatch.setattr(os, "SCHED_FIFO", 1, raising=False)
    monkeypatch.setattr(os, "SCHED_OTHER", 0, raising=False)
    with caplog.at_level(logging.WARNING, logger="bridge.realtime"):
        state = request_realtime(3, tasks=str(tmp_path))
    assert state == "refused: Operation not permitted"
    assert "normal priority" in caplog.text
    assert calls[:2] == [(11, 1), (12, 1)] and (11, 0) in calls[2:]  # 11 put back


def test_a_thread_that_ended_meanwhile_is_skipped(tmp_path, monkeypatch):
    for tid in (21, 22):
        (tmp_path / str(tid)).mkdir()
    done = []

    def setscheduler(tid, policy, param):
        if tid == 21:
            raise ProcessLookupError(3, "No such process")
        done.append((tid, param.sched_priority))

    monkeypatch.setattr(os, "sched_setscheduler", setscheduler, raising=False)
    assert request_realtime(2, tasks=str(tmp_path)) == "SCHED_FIFO 2"
    assert done == [(22, 2)]


def test_an_os_without_the_call_runs_at_normal_priority(monkeypatch, caplog):
    monkeypatch.delattr(os, "sched_setscheduler", raising=False)
    with caplog.at_level(logging.WARNING, logger="bridge.realtime"):
        assert request_realtime(1).startswith("unsupported: ")
        with threads_started_within(1) as state:
            assert state.startswith("unsupported: ")
    assert "normal priority" in caplog.text


@linux_only
def test_threads_started_within_the_block_inherit_it_and_the_caller_gets_its_own_back():
    before = os.sched_getscheduler(0), os.sched_getparam(0).sched_priority
    seen = []
    with threads_started_within(1) as state:
        t = threading.Thread(target=lambda: seen.append(os.sched_getscheduler(0)))
        t.start()
        t.join()
    assert (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority) == before
    if state == "SCHED_FIFO 1":
        assert seen == [os.SCHED_FIFO]
    else:
        assert state.startswith("refused: ") and seen == [before[0]]


def test_the_commands_take_the_flag():
    from bridge.cli import build_parser

    for cmd, default in (("serve", None), ("publish", realtime.DEFAULT_PRIORITY),
                         ("bench", realtime.DEFAULT_PRIORITY)):
        assert build_parser([cmd]).parse_args([cmd]).realtime_priority == default
        argv = [cmd, "--realtime-priority", "0"]
        assert build_parser(argv).parse_args(argv).realtime_priority == 0
