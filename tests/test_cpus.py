"""bridge.cpus: the bridge's core and everyone else's."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from bridge.cpus import cpu_split, pin_this_thread, start_on_own_core

pytestmark = pytest.mark.skipif(not hasattr(os, "sched_getaffinity"),
                                reason="no CPU affinity here")


def test_the_bridge_gets_the_last_core_and_the_others_the_rest(monkeypatch):
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 2, 3})
    assert cpu_split() == ({3}, {0, 2})
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {5})
    assert cpu_split() is None  # one core: nothing to split


def test_what_starts_on_its_own_core_stays_there_and_this_thread_moves_on():
    split = cpu_split()
    if split is None:
        pytest.skip("one core")
    child, used, before = start_on_own_core(lambda: subprocess.Popen(
        [sys.executable, "-c", "import os; print(sorted(os.sched_getaffinity(0)))"],
        stdout=subprocess.PIPE, text=True))
    try:
        assert used == split
        assert os.sched_getaffinity(0) == split[1]
        assert child.communicate(timeout=30)[0].strip() == str(sorted(split[0]))
    finally:
        pin_this_thread(before)
    assert os.sched_getaffinity(0) == before


def test_a_failed_start_gives_this_thread_its_cores_back():
    before = os.sched_getaffinity(0)

    def fail():
        raise RuntimeError("no bridge")

    with pytest.raises(RuntimeError, match="no bridge"):
        start_on_own_core(fail)
    assert os.sched_getaffinity(0) == before


def test_pinning_to_no_core_is_refused_quietly():
    assert not pin_this_thread(None)
    assert not pin_this_thread({10_000})  # no such core: a warning, not an error
