"""The background calibration of a hand served without a calibration file."""

from __future__ import annotations

import os
import subprocess
import sys
import time

import numpy as np
import pytest

from bridge.auto_calibration import AutoCalibration
from bridge.ik import Calibration, HandModel
from bridge.ik.synthetic import observe, trajectory
from bridge.realtime import BACKGROUND_NICENESS


def _wait(auto: AutoCalibration, timeout_s: float = 120.0):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout_s:
        if (cal := auto.ready()) is not None or auto.done:
            return cal
        time.sleep(0.05)
    raise AssertionError("no answer from the calibration process")


def test_the_hand_is_calibrated_from_its_first_accepted_frames():
    truth = Calibration.default().scaled(0.85)
    model = HandModel.build(truth, side="right")
    rng = np.random.default_rng(2)
    frames = observe(model, trajectory(model, rng, 60, keyframe_every=10), rng, noise_mm=0.5)
    auto = AutoCalibration("right", frames=40)
    for f in frames[:39]:
        auto.add(f)
    assert auto.ready() is None and not auto.done  # still collecting
    auto.add(frames[39])
    cal = _wait(auto)
    assert cal is not None and auto.done
    assert cal.hand_length_m == pytest.approx(truth.hand_length_m, rel=0.05)
    auto.add(frames[40])  # nothing more is collected
    assert auto.ready() is None


def test_wait_blocks_until_the_estimate_is_back():
    model = HandModel.build(Calibration.default(), side="right")
    rng = np.random.default_rng(3)
    frames = observe(model, trajectory(model, rng, 30, keyframe_every=10), rng, noise_mm=0.5)
    auto = AutoCalibration("right", frames=30)
    assert auto.wait()  # nothing in flight: at once
    for f in frames:
        auto.add(f)
    t0 = time.monotonic()
    assert not auto.wait(0.05)  # a child process starts in far more than 50 ms
    assert time.monotonic() - t0 < 0.5  # one deadline for the thread and the estimate
    assert auto.wait()
    assert auto.ready() is not None and auto.done


def test_a_failed_estimate_keeps_the_default(caplog):
    auto = AutoCalibration("left", frames=20)
    for _ in range(20):
        auto.add(np.full((19, 3), np.nan))  # no triad ever seen
    assert _wait(auto) is None and auto.done
    assert "the default stays" in caplog.text


def test_a_child_that_cannot_start_keeps_the_default(monkeypatch, caplog):
    import bridge.auto_calibration as ac

    def no_process(*args, **kwargs):
        raise OSError(11, "Resource temporarily unavailable")

    monkeypatch.setattr(ac, "ProcessPoolExecutor", no_process)
    auto = AutoCalibration("right", frames=1)
    auto.add(np.zeros((19, 3)))
    assert _wait(auto, 10.0) is None and auto.done
    assert "Resource temporarily unavailable" in caplog.text and "the default stays" in caplog.text


def test_a_start_that_fails_anywhere_keeps_the_default(monkeypatch, caplog):
    """No thread to start from, or the priority call refused: the hand does not wait for an
    estimate for ever (it would count as calibrating, and the CNN-share window with it).
    """
    import bridge.auto_calibration as ac

    def refused():
        raise PermissionError(1, "Operation not permitted")

    monkeypatch.setattr(ac, "background_priority", refused)
    auto = AutoCalibration("right", frames=1)
    auto.add(np.zeros((19, 3)))
    assert _wait(auto, 10.0) is None and auto.done and "not permitted" in caplog.text

    class NoThread:
        def __init__(self, *args, **kwargs):
            pass

        def start(self):
            raise RuntimeError("can't start new thread")

    monkeypatch.setattr(ac.threading, "Thread", NoThread)
    auto = AutoCalibration("left", frames=1)
    auto.add(np.zeros((19, 3)))
    assert _wait(auto, 10.0) is None and auto.done and "can't start new thread" in caplog.text


def test_discarded_frames_do_not_count():
    auto = AutoCalibration("right", frames=3)
    auto.add(np.zeros((19, 3)))
    auto.add(np.zeros((19, 3)))
    auto.discard()  # e.g. the bridge's warm-up frame, another hand
    auto.add(np.zeros((19, 3)))
    auto.add(np.zeros((19, 3)))
    assert not auto._started and len(auto._collected) == 2  # two of three: still collecting


@pytest.mark.skipif(not hasattr(os, "sched_setscheduler"), reason="no sched_setscheduler")
def test_the_estimate_runs_at_background_priority_under_a_real_time_bridge(tmp_path):
    """The child would inherit the bridge's SCHED_FIFO and hold a core for its second of work:
    it runs under the normal policy at BACKGROUND_NICENESS instead, and the frame thread keeps
    its own policy (as root the parent is really SCHED_FIFO; elsewhere the niceness shows it).
    """
    (tmp_path / "probe.py").write_text(
        "import os\n"
        "def estimate(frames_mm, side):  # in the child: its policy and niceness\n"
        "    return os.sched_getscheduler(0), os.getpriority(os.PRIO_PROCESS, 0)\n")
    code = """
import os, time
import numpy as np
import bridge.auto_calibration as ac
import probe
from bridge.realtime import process_policy, request_realtime
ac._estimate = probe.estimate
state = request_realtime(1)
nice = os.getpriority(os.PRIO_PROCESS, 0)
auto = ac.AutoCalibration("right", frames=1)
auto.add(np.zeros((19, 3)))
while auto._future is None or not auto._future.done():
    time.sleep(0.01)
print(state); print(process_policy()); print(nice, os.getpriority(os.PRIO_PROCESS, 0))
print(*auto._future.result())
"""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, (
        str(tmp_path), os.environ.get("PYTHONPATH"))))}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=60, check=True, env=env).stdout.splitlines()
    state, policy = out[0], out[1]
    nice, nice_after = (int(v) for v in out[2].split())
    child_policy, child_nice = (int(v) for v in out[3].split())
    assert child_policy == os.SCHED_OTHER
    assert child_nice == max(nice, BACKGROUND_NICENESS) and nice_after == nice
    if state == "SCHED_FIFO 1":  # the frame thread's own policy is untouched
        assert policy.startswith("mixed: ") or policy == "SCHED_FIFO 1"
    else:
        assert policy == "normal"
