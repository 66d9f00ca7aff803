"""A hand's IK calibration estimated in the background from the bridge's own accepted frames.

A hand served without a calibration file starts on the population default, which fits a
given user's hand loosely: the IK check then rejects many correct labelings and the CNN has to
confirm them (on the demo 44 % of frames, against 2 % with the hand's own calibration).
``AutoCalibration`` collects the labeled markers (mm, tracker frame) of the first frames the
check accepted and, once it has ``frames`` of them, estimates the hand's calibration
(``bridge.ik.Calibration.estimate``) in a child process, so that the frame thread keeps its
pace; the hand's IK takes it over between two frames. A failed estimate is logged and the
default stays.

The child is started by a thread of its own at background priority
(``bridge.realtime.background_priority``), which the child inherits: started from the frame
thread it ran under the bridge's ``SCHED_FIFO`` and, computing for about a second, held a core
from the publisher's and the bridge's threads (on the 2-core VM a publisher beside the bridge
was 105-108 ms late and sent 674-680 frames in 6 s instead of 724-725:
``docs/bench/autocal_1222/``). The frame thread only starts that thread (it spent about 15 ms
on the frame when it started the process itself); the thread still takes the interpreter
lock for parts of the start, which the frame thread may wait for.
"""

from __future__ import annotations

import logging
import multiprocessing as mp
import threading
import time
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures import wait as wait_for_futures

import numpy as np

from .realtime import background_priority

log = logging.getLogger(__name__)

DEFAULT_FRAMES = 240
"""Accepted frames collected before estimating (2 s at 120 Hz)."""


def _estimate(frames_mm: np.ndarray, side: str):
    """The calibration of frames (F, M, 3) mm of one hand (in the child process)."""
    from .ik import Calibration
    from .markerset import default_markerset

    return Calibration.estimate(frames_mm, default_markerset(), side=side,
                                source=f"bridge: first {len(frames_mm)} accepted frames")


def _failed(exc: BaseException) -> Future:
    """A future that holds exc (the estimate could not even start)."""
    future: Future = Future()
    future.set_exception(exc)
    return future


class AutoCalibration:
    """Collects one hand's accepted frames, then estimates its calibration off the frame path."""

    def __init__(self, side: str, frames: int = DEFAULT_FRAMES) -> None:
        self.side, self.frames = side, frames
        self._collected: list[np.ndarray] = []
        self._pool: ProcessPoolExecutor | None = None
        self._future: Future | None = None
        self._thread: threading.Thread | None = None
        self._started = False
        self.done = False
        """True once the estimate came back (or failed): nothing more to collect or wait for."""

    def add(self, markers_mm: np.ndarray) -> None:
        """Keep the labeled markers (M, 3) mm of a frame the IK check accepted."""
        if self.done or self._started:
            return
        self._collected.append(np.array(markers_mm, dtype=np.float64))
        if len(self._collected) >= self.frames:
            self._started = True
            frames_mm, self._collected = np.stack(self._collected), []
            self._thread = threading.Thread(target=self._start, args=(frames_mm,), daemon=True,
                                            name=f"calibrate-{self.side}")
            try:
                self._thread.start()
            except RuntimeError as exc:  # no thread to start it from
                self._thread, self._future = None, _failed(exc)

    def _start(self, frames_mm: np.ndarray) -> None:
        """Start the estimate in a child process (on a thread of its own, which the child and
        the pool's threads inherit the background priority of). Whatever fails here ends
        as the future's exception, so that ``ready`` reports it and the default stays.
        """
        try:
            background_priority()
            self._pool = ProcessPoolExecutor(1, mp_context=mp.get_context("spawn"))
            future = self._pool.submit(_estimate, frames_mm, self.side)
        except Exception as exc:  # no child could start (out of processes or memory)
            future = _failed(exc)
        self._future = future

    def wait(self, timeout_s: float | None = None) -> bool:
        """Block until an estimate in flight has come back, at most timeout_s seconds in all
        (None: as long as it takes), so that ``ready`` returns it: for offline labeling, where
        the frames wait for the calibration instead of going on without it. True when nothing
        is in flight any more (at once when nothing was).
        """
        deadline = None if timeout_s is None else time.monotonic() + timeout_s

        def left() -> float | None:
            return None if deadline is None else max(0.0, deadline - time.monotonic())

        if self._thread is not None:
            self._thread.join(left())
            if self._thread.is_alive():
                return False
        if self._future is not None:
            wait_for_futures([self._future], left())
            return self._future.done()
        return True

    def close(self) -> None:
        """Let the estimate's child process go (a bridge or a run that ends before taking the
        estimate over); the hand keeps what it has.
        """
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = None

    def ready(self):
        """The estimated Calibration, once, when it has come back; else None."""
        if self._future is None or not self._future.done():
            return None
        future, self._future = self._future, None
        self.done = True
        if self._pool is not None:
            self._pool.shutdown(wait=False)
        try:
            cal = future.result()
        except Exception as exc:  # a CalibrationError or a dead child: keep the default
            log.warning("%s hand: no calibration from its first %d frames (%s); the default "
                        "stays", self.side, self.frames, exc)
            return None
        log.info("%s hand: calibrated from its first %d accepted frames (IK residual %.2f mm)",
                 self.side, self.frames, cal.info.get("residual_after_mm", float("nan")))
        return cal

    def discard(self) -> None:
        """Forget the frames collected so far (frames that were not this hand's)."""
        self._collected = []
