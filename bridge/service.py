"""``handbridge serve``: marker frames in over Zenoh, hand poses out, live.

Key expressions (``bridge.keys``): subscribes to ``handtrack/v1/markers/<source>`` (``*`` by
default), publishes ``handtrack/v1/poses/<source_id>`` (priority REAL_TIME, congestion control
DROP unless the ``block`` setting, express), answers ``handtrack/v1/status/<bridge_id>`` with
a BridgeStatus (protobuf; the reply's attachment holds every counter as JSON), and holds the
liveliness token
``handtrack/v1/alive/bridge/<bridge_id>``.

Threads: Zenoh's callback stamps the receive time and decodes (a malformed payload is counted
there). When the bridge is idle (no frame in work or waiting, and the last one finished at least
``INLINE_GAP_NS`` before: no backlog in the link; puts that never block; the source's publisher
declared) the callback runs the frame itself, saving the wake-up of another thread (about
0.13 ms on the 2-core VM); while it does, later frames wait in the link, unstamped, so the
bridge's own latency figures leave that wait out (the subscriber's end-to-end times do not).
Otherwise it appends the frame to a
bounded queue (``queue_size``, default 6); when that is full the oldest frame is dropped and
counted as ``skipped``, so a slow frame never builds latency; the worker thread takes the queue.
One frame is in work at a time, in arrival order: ordering, the Pipeline and publishing, then
the relabels the frame deferred (``TrackerConfig.defer_confirmation``, off by default, and
``agreement_hold_s``: ``Pipeline.confirm``; outside the frame's latency figures), before the
next frame.
While frames flow the bridge holds a CPU latency request of ``cpu_latency_us`` (0 by default:
idle cores poll instead of sleeping, so a frame never waits for one to wake), from the first
frame until ``cpu_latency.IDLE_RELEASE_S`` without one (``bridge.cpu_latency``; null: none;
refused: not asked again; its state is the ``cpu_latency`` counter).
``handbridge serve`` runs its threads under ``SCHED_FIFO`` at ``realtime_priority`` (1 by
default; ``bridge.realtime``: a woken thread preempts normal ones at once; refused without the
privilege, then at normal priority; its state is the ``realtime`` counter). A service built in
another process (tests, an embedding application) leaves that process's policy alone.
Failure modes (each counted, logged at most once per ``log_interval_s``, and the service keeps
running): docs/service.md.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import signal
import threading
import time
from collections import deque
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import zenoh

from . import __version__
from .cpu_latency import IDLE_RELEASE_S, OFF, CpuLatencyRequest, latency_arg
from .errors import HandbridgeError, MalformedFrame, ServiceConfigError
from .keys import alive_key, last_chunk, markers_key, poses_key, status_key
from .labeling.compiled import backend as view_backend
from .markerset import default_markerset
from .pipeline import IKFactory, Pipeline, pinocchio_ik_factory
from .realtime import add_argument as add_realtime_argument
from .realtime import request_realtime
from .settings import BridgeSettings
from .tracking.hands import SideFn
from .tracking.tracker import LabelFn, shape_backend
from .wire.convert import (
    RawMarkerFrame,
    Status,
    decode_marker_frame,
    encode_pose_frame,
    encode_status,
)

INLINE_GAP_NS = 200_000
"""A frame that arrives within this of the last frame's end is a backlog: it goes to the queue
(where drop-oldest bounds the latency) instead of running in Zenoh's callback."""

_YIELD = getattr(os, "sched_yield", None)  # POSIX only; elsewhere nothing to yield to

log = logging.getLogger(__name__)


GHOST_SHARE = 0.5
"""Above this share of frames with points no hand labeled, a high CNN share is put down to
ghosts rather than to the calibration (demo replay without ghosts: 0 % of frames)."""


class BridgeConflict(HandbridgeError):
    """Another live bridge already holds this bridge id."""


@dataclass
class Counters:
    """What the bridge has seen since start (frames unless said otherwise)."""

    received: int = 0
    published: int = 0
    malformed: int = 0
    skipped: int = 0
    out_of_order: int = 0
    duplicate: int = 0
    restarts: int = 0
    unit_suspect: int = 0
    timestamps_backwards: int = 0
    labeling_errors: int = 0
    sources_refused: int = 0
    dropped_points_non_finite: int = 0
    relabels: int = 0
    unlabeled_points: int = 0
    """Points no hand labeled (ghosts, reflections), summed over the frames."""
    deferred: int = 0
    """Hands published before the relabel of their rejected tracked labels (defer_confirmation,
    agreement_hold_s)."""
    deferred_overturned: int = 0
    """Of those, the relabels that did not agree (the next frame carries theirs)."""
    behind: int = 0
    """Frames handled while others waited in the queue (their hands' CNN retries shed)."""
    malformed_reasons: dict[str, int] = field(default_factory=dict)
    states: dict[str, int] = field(default_factory=dict)


class _RateLimitedLog:
    """At most one log line per kind every `interval_s` seconds, with the count suppressed."""

    def __init__(self, interval_s: float) -> None:
        self.interval_s = interval_s
        self._last: dict[str, float] = {}
        self._suppressed: dict[str, int] = {}

    def warning(self, kind: str, msg: str, *args: Any) -> None:
        now = time.monotonic()
        if now - self._last.get(kind, -1e18) >= self.interval_s:
            n = self._suppressed.pop(kind, 0)
            more = f" (and {n} more since the last report)" if n else ""
            log.warning(msg + more, *args)
            self._last[kind] = now
        else:
            self._suppressed[kind] = self._suppressed.get(kind, 0) + 1


class _CnnShare:
    """The share of frames that called the CNN, per window of ``window`` frames, and the
    share with points no hand labeled.

    Tracked hands call the CNN on a few frames in a hundred (reappearing markers); far more
    means the IK check rejects the tracked labelings, mostly because the hand calibration is
    not this user's (demo replay, 2,400 two-hand frames: 2 % with each hand's calibration,
    44 % with the population default), or ghosts (the publisher's 2 ghosts lasting up to 60
    frames: the CNN on 26 % of frames, points left unlabeled in 99 %).
    """

    def __init__(self, window: int = 600, limit: float = 0.2) -> None:
        self.window, self.limit = window, limit
        self._frames = self._with_cnn = self._with_ghosts = 0

    def add(self, cnn_calls: int, unlabeled_points: int = 0) -> tuple[float, float] | None:
        """Count one frame; at the end of a window whose CNN share is above the limit, (that
        share, the share of its frames with unlabeled points); else None.
        """
        self._frames += 1
        self._with_cnn += cnn_calls > 0
        self._with_ghosts += unlabeled_points > 0
        if self._frames < self.window:
            return None
        share, ghosts = self._with_cnn / self._frames, self._with_ghosts / self._frames
        self.restart()
        return (share, ghosts) if share > self.limit else None

    def restart(self) -> None:
        """Start a new window (the frames counted so far are forgotten)."""
        self._frames = self._with_cnn = self._with_ghosts = 0


@dataclass
class _SourceOrder:
    last_frame: int
    last_t_ns: int
    last_seen: float


class BridgeService:
    """The bridge on one Zenoh session (see the module docstring).

    label_fn: ``Labeler.label``; ik_factory: one HandIK per hand (None: no IK). warm_up: run
    the labeler and IK once at start so that the first frames are not late. ``start()`` opens
    everything, ``close()`` undeclares and closes; also a context manager.
    """

    def __init__(self, settings: BridgeSettings, zenoh_config: zenoh.Config, label_fn: LabelFn,
                 ik_factory: IKFactory | None = None, models: tuple[str, ...] = (),
                 warm_up: bool = True, side_fn: SideFn | None = None) -> None:
        self.settings = settings
        self.warm_up = warm_up
        self.zenoh_config = zenoh_config
        self.pipeline = Pipeline(settings, label_fn, ik_factory, side_fn=side_fn)
        self.models = models
        self.counters = Counters()
        self._lock = threading.Lock()  # counters and latency ring
        self._latency_ns = np.zeros(settings.latency_window, dtype=np.int64)
        self._n_latency = 0
        self._queue: deque[tuple[RawMarkerFrame, int]] = deque()
        self._cond = threading.Condition()  # the queue, _busy and _idle_since_ns
        self._busy = False  # a frame is in work (in the worker or in Zenoh's callback)
        self._idle_since_ns = 0
        self._last_frame_ns = 0  # when the last well-formed frame arrived (cpu_latency)
        self._stop = threading.Event()
        self._order: dict[str, _SourceOrder] = {}
        self._publishers: dict[str, Any] = {}
        self._sources: list[str] = []
        self._warn = _RateLimitedLog(settings.log_interval_s)
        self._cnn_share = _CnnShare()
        self._session: Any = None
        self._worker: threading.Thread | None = None
        self._decls: list[Any] = []
        self.started_unix_ns = 0
        self.cpu_latency = (None if settings.cpu_latency_us is None
                            else CpuLatencyRequest(settings.cpu_latency_us))
        self.realtime = "off"  # the process's policy, as handbridge serve set it (bridge.realtime)

    # -- life cycle -------------------------------------------------------------------------
    def __enter__(self) -> BridgeService:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def start(self) -> None:
        """Open the session, refuse a duplicate bridge id, declare everything, start working."""
        s = self.settings
        self._session = zenoh.open(self.zenoh_config)
        try:
            others = self._live_bridges()
            if s.bridge_id in others:
                raise BridgeConflict(
                    f"a bridge with id {s.bridge_id!r} is already running (liveliness "
                    f"{alive_key(s.bridge_id)}); give this one another --bridge-id"
                )
            if others:
                log.warning("other bridges are running: %s; if they serve the same sources, "
                            "clients get poses from each", ", ".join(sorted(others)))
            if self.warm_up:
                log.info("warm-up (models, IK) took %.2f s", self.pipeline.warm_up())
            self.started_unix_ns = time.time_ns()
            self._worker = threading.Thread(target=self._work, name="bridge-worker", daemon=True)
            self._worker.start()
            self._decls = [
                self._session.declare_subscriber(markers_key(s.source), self._on_sample),
                self._session.declare_queryable(status_key(s.bridge_id), self._on_query),
                self._session.liveliness().declare_token(alive_key(s.bridge_id)),
            ]
        except BaseException:
            self.close()
            raise
        log.info("bridge %s: %s -> %s, status %s", s.bridge_id, markers_key(s.source),
                 poses_key("*"), status_key(s.bridge_id))

    def close(self) -> None:
        """Stop taking frames, let the one in work finish, stop the worker, undeclare, close
        the session (idempotent).
        """
        self._stop.set()
        if self._decls:  # the subscriber first: no new frame starts in Zenoh's callback
            try:
                self._decls[0].undeclare()
            except Exception as exc:  # zenoh.ZError after the session went away
                log.debug("undeclare: %s", exc)
            self._decls = self._decls[1:]
        with self._cond:
            self._cond.notify_all()
            if not self._cond.wait_for(lambda: not self._busy, timeout=5.0):
                log.warning("a frame was still in work after 5 s at shutdown")
        if self._worker is not None:
            self._worker.join(timeout=5.0)
            self._worker = None
        for d in reversed(self._decls + list(self._publishers.values())):
            try:
                d.undeclare()
            except Exception as exc:  # zenoh.ZError after the session went away
                log.debug("undeclare: %s", exc)
        self._decls, self._publishers = [], {}
        if self._session is not None:
            self._session.close()
            self._session = None
        if self.cpu_latency is not None:
            self.cpu_latency.release()

    def _live_bridges(self) -> set[str]:
        replies = self._session.liveliness().get(alive_key("*"), timeout=0.5)
        out = set()
        for reply in replies:
            if reply.ok is not None:
                out.add(last_chunk(reply.ok.key_expr))
        return out

    # -- zenoh callbacks (keep them short) ------------------------------------------------
    def _on_sample(self, sample: zenoh.Sample) -> None:
        t = time.time_ns()
        with self._lock:
            self.counters.received += 1
        try:  # decoding here (tens of microseconds) counts every malformed frame, even when
            # the worker is busy and the frame would have been dropped from the queue
            raw = decode_marker_frame(sample.payload.to_bytes(),
                                      max_points=self.settings.max_points)
        except MalformedFrame as exc:
            with self._lock:
                self.counters.malformed += 1
                r = self.counters.malformed_reasons
                r[exc.reason] = r.get(exc.reason, 0) + 1
            self._warn.warning("malformed", "malformed frame on %s: %s", sample.key_expr, exc)
            return
        with self._cond:
            self._last_frame_ns = t
            if (req := self.cpu_latency) is not None and not req.held and not req.refused:
                req.hold()  # refused: logged, in the status, served without
            inline = self._may_work_inline(raw, t)
            if inline:
                self._busy = True
            else:
                if len(self._queue) >= self.settings.queue_size:
                    self._queue.popleft()
                    with self._lock:
                        self.counters.skipped += 1
                self._queue.append((raw, t))
                self._cond.notify()
        if inline:
            self._run(raw, t)

    def _may_work_inline(self, raw: RawMarkerFrame, t_recv: int) -> bool:
        """Whether Zenoh's callback may work on this frame itself (the caller holds _cond):
        the bridge is idle and not behind (INLINE_GAP_NS), the frame's publisher exists (no
        declaring inside a callback) and puts never block (``block`` off: a put that waits
        for the link must not hold the thread that reads it).
        """
        return (not self._busy and not self._queue and not self._stop.is_set()
                and not self.settings.block and raw.source_id in self._publishers
                and t_recv - self._idle_since_ns >= INLINE_GAP_NS)

    def _on_query(self, query: zenoh.Query) -> None:
        payload = encode_status(self.status())
        attachment = json.dumps(self.counters_dict()).encode()
        # this bridge's own key, not the query's: a get on status/* learns who answered
        query.reply(status_key(self.settings.bridge_id), payload, attachment=attachment)

    # -- status -----------------------------------------------------------------------------
    def latency_ms(self, q: float) -> float:
        """Percentile q (0-100) of bridge time, receive to publish, over the recent frames."""
        with self._lock:
            n = min(self._n_latency, len(self._latency_ns))
            if n == 0:
                return 0.0
            return float(np.percentile(self._latency_ns[:n], q)) * 1e-6

    def counters_dict(self) -> dict[str, Any]:
        """Every counter, the latency percentiles (ms), sources, models and calibration."""
        with self._lock:
            out = asdict(self.counters)
            out["dropped"] = self.counters.skipped
        solves, ik_ns = self.pipeline.ik_totals()
        published = max(out["published"], 1)
        out.update(
            ik_solves=solves, ik_ms_per_frame=ik_ns * 1e-6 / published,
            ik_ms_per_solve=ik_ns * 1e-6 / max(solves, 1),
            latency_ms_p50=self.latency_ms(50), latency_ms_p90=self.latency_ms(90),
            latency_ms_p99=self.latency_ms(99), sources=list(self._sources),
            models=list(self.models), calibration=self.calibration_text(),
            version=__version__, bridge_id=self.settings.bridge_id, ik_backend=self.ik_backend(),
            shape_backend=shape_backend(self.settings.tracker), view_backend=view_backend(),
            cpu_latency="off" if self.cpu_latency is None else self.cpu_latency.state,
            realtime=self.realtime,
        )
        return out

    def ik_backend(self) -> str:
        """Where the IK iterations run: "compiled" (bridge.ik._dls_kernel), "python" or "off";
        read off the built solvers (before any is built: whether the kernel is there).
        """
        if not self.settings.ik:
            return "off"
        built = self.pipeline.ik_backends()
        if built:
            return ", ".join(sorted(built))
        from .ik.solver import compiled_backend_available

        return "compiled" if compiled_backend_available() else "python"

    def calibration_text(self) -> str:
        """Which calibration each hand uses: one file ("default", or "auto" where the hand
        calibrates itself), else "side: file, ...".
        """
        unset = "auto" if self.settings.auto_calibrate_frames else "default"
        per_side = {side: self.settings.calibration_of(side) or unset
                    for side in self.settings.sides}
        if len(set(per_side.values())) == 1:
            return next(iter(per_side.values()))
        return ", ".join(f"{side}: {path}" for side, path in per_side.items())

    def status(self) -> Status:
        """The BridgeStatus reply."""
        from .ik import JOINT_NAMES

        c = self.counters
        ms = default_markerset()
        return Status(
            bridge_id=self.settings.bridge_id,
            software_version=__version__,
            marker_set=ms.name,
            marker_names=ms.names,
            joint_names=tuple(JOINT_NAMES),
            labeling_method=self.settings.method,
            sides=self.settings.sides,
            source_ids=tuple(self._sources),
            started_unix_ns=self.started_unix_ns,
            frames_received=c.received,
            frames_published=c.published,
            frames_malformed=c.malformed,
            frames_skipped=c.skipped,
            relabels=c.relabels,
            latency_p50_ms=self.latency_ms(50),
            latency_p99_ms=self.latency_ms(99),
        )

    # -- the worker -------------------------------------------------------------------------
    def _work(self) -> None:
        while not self._stop.is_set():
            with self._cond:
                if not self._queue or self._busy:
                    self._cond.wait(timeout=0.1)
                    self._release_cpu_latency_when_idle()
                if not self._queue or self._busy:
                    continue
                raw, t_recv = self._queue.popleft()
                self._busy = True
            self._run(raw, t_recv)

    def _release_cpu_latency_when_idle(self) -> None:
        """Withdraw the CPU latency request after IDLE_RELEASE_S without a frame (the caller
        holds _cond), so that an idle bridge lets the cores sleep.
        """
        req = self.cpu_latency
        if (req is not None and req.held and not self._busy
                and time.time_ns() - self._last_frame_ns > IDLE_RELEASE_S * 1e9):
            req.release()
            log.info("no frames for %.1f s: CPU latency request withdrawn until the next",
                     IDLE_RELEASE_S)

    def _run(self, raw: RawMarkerFrame, t_recv: int) -> None:
        """Handle one frame (the caller set _busy); then hand the queue to the worker."""
        try:
            self._handle(raw, t_recv)
        except Exception as exc:  # a bug must not stop the bridge: log, count, go on
            log.exception("frame %d from %s failed: %s", raw.frame_number, raw.source_id, exc)
            with self._lock:
                self.counters.labeling_errors += 1
        finally:
            with self._cond:
                self._busy = False
                self._idle_since_ns = time.time_ns()
                if self._queue or self._stop.is_set():  # the worker, or close() waiting
                    self._cond.notify_all()

    def _count(self, name: str, n: int = 1) -> None:
        with self._lock:
            setattr(self.counters, name, getattr(self.counters, name) + n)

    def _handle(self, raw: RawMarkerFrame, t_recv: int) -> None:
        s = self.settings
        if raw.dropped_non_finite:
            self._count("dropped_points_non_finite", raw.dropped_non_finite)
        if not self._in_order(raw.source_id, raw.frame_number, raw.tracker_timestamp_ns):
            return
        behind = bool(self._queue)  # frames wait: shed the CNN retries to catch up
        if behind:
            self._count("behind")
        frame, info = self.pipeline.process(raw, t_recv, behind)
        if info.unit_suspect:
            self._count("unit_suspect")
            self._warn.warning("unit", "frame %d of %s spans under %.0f mm: wrong unit?",
                               raw.frame_number, raw.source_id, s.min_extent_mm)
        if info.labeling_errors:
            self._count("labeling_errors", info.labeling_errors)
        if info.unlabeled_points:
            self._count("unlabeled_points", info.unlabeled_points)
        try:
            pub = self._publisher(raw.source_id)
            t_pub = time.time_ns()
            payload = encode_pose_frame(frame, bridge_publish_ns=t_pub)
            pub.put(payload)
            t_done = time.time_ns()
        finally:  # deferred relabels run after the poses went out (or failed to)
            if self.pipeline.deferring and _YIELD is not None:
                # Zenoh's sending thread shares this CPU (the bench pins the bridge to one):
                # let it send before the relabel's milliseconds, not after them
                _YIELD()
            later = self.pipeline.confirm()
            with self._lock:
                c = self.counters
                c.relabels += info.cnn_calls + later.cnn_calls
                c.labeling_errors += later.labeling_errors
                c.deferred += info.deferred
                c.deferred_overturned += later.overturned
        with self._lock:  # the frame went out
            c = self.counters
            c.published += 1
            for h in frame.hands:
                c.states[h.state] = c.states.get(h.state, 0) + 1
            self._latency_ns[self._n_latency % len(self._latency_ns)] = t_done - t_recv
            self._n_latency += 1
        self._watch_cnn_share(info.cnn_calls + later.cnn_calls, info.unlabeled_points)

    def _watch_cnn_share(self, cnn_calls: int, unlabeled_points: int) -> None:
        """Count one published frame towards the CNN share's window and warn when a full one
        is above the limit. While a hand still calibrates itself the window starts over: the
        frames on the population default say nothing of the calibration that follows (the
        window's first frames would otherwise blame the hand's own, just estimated).
        """
        if self.pipeline.calibrating():
            self._cnn_share.restart()
        elif (shares := self._cnn_share.add(cnn_calls, unlabeled_points)) is not None:
            self._warn_cnn_share(*shares)

    def _warn_cnn_share(self, share: float, ghosts: float) -> None:
        """Log why so many frames needed the CNN: ghosts when most frames had points no hand
        labeled, else the hand calibration.
        """
        n = self._cnn_share.window
        if ghosts > GHOST_SHARE:
            self._warn.warning("cnn_share", "%.0f %% of the last %d frames needed the CNN and "
                               "%.0f %% had points no hand labeled: ghosts or reflections? "
                               "Mask them in the tracking software.", 100 * share, n,
                               100 * ghosts)
        else:
            self._warn.warning("cnn_share", "%.0f %% of the last %d frames needed the CNN: the "
                               "IK check rejects many tracked labelings. Is the hand "
                               "calibration (%s) this user's? See `handbridge calibrate`.",
                               100 * share, n, self.calibration_text())

    def _in_order(self, source: str, frame_number: int, t_ns: int) -> bool:
        """Drop duplicates and late frames; a big step back or a long silence is a restart."""
        s = self.settings
        now = time.monotonic()
        prev = self._order.get(source)
        if prev is None:
            if len(self._order) >= s.max_sources:
                self._count("sources_refused")
                self._warn.warning("sources", "frame from a new source %r refused: already %d "
                                   "sources (max_sources)", source, len(self._order))
                return False
            self._order[source] = _SourceOrder(frame_number, t_ns, now)
            self._sources.append(source)
            return True
        restart = (now - prev.last_seen > s.restart_gap_s
                   or frame_number < prev.last_frame - s.reorder_window)
        if restart and frame_number <= prev.last_frame:
            self._count("restarts")
            log.info("source %s restarted (frame %d after %d)", source, frame_number,
                     prev.last_frame)
            self.pipeline.reset(source)
        elif frame_number == prev.last_frame:
            self._count("duplicate")
            self._warn.warning("duplicate", "duplicate frame %d from %s", frame_number, source)
            return False
        elif frame_number < prev.last_frame:
            self._count("out_of_order")
            self._warn.warning("order", "late frame %d from %s (after %d): dropped",
                               frame_number, source, prev.last_frame)
            return False
        elif t_ns < prev.last_t_ns:
            self._count("timestamps_backwards")
            self._warn.warning("clock", "tracker timestamp went backwards on %s", source)
        prev.last_frame, prev.last_t_ns, prev.last_seen = frame_number, t_ns, now
        return True

    def _publisher(self, source: str) -> Any:
        pub = self._publishers.get(source)
        if pub is None:
            pub = self._session.declare_publisher(
                poses_key(source),
                priority=zenoh.Priority.REAL_TIME,
                congestion_control=(zenoh.CongestionControl.BLOCK if self.settings.block
                                    else zenoh.CongestionControl.DROP),
                express=True,
            )
            self._publishers[source] = pub
        return pub


# ------------------------------------------------------------------------------- the command
def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags of ``handbridge serve``."""
    from .cli import add_zenoh_arguments

    add_settings_arguments(parser, hands_help="hands per source",
                           sides_default="right; --hands 2: left right")
    parser.add_argument("--bridge-id", help="id in the status and liveliness keys")
    parser.add_argument("--source", help="marker source id to subscribe to (default: every)")
    parser.add_argument("--cpu-latency-us", type=latency_arg, metavar="US|off",
                        help="hold a CPU latency request (Linux PM QoS) while frames flow: "
                        "idle cores wake within US microseconds (default 0: they poll; off: "
                        "none; needs root or access to /dev/cpu_dma_latency)")
    add_realtime_argument(parser, default=None)  # None: the settings file's (default 1)
    parser.add_argument("--seconds", type=float, help="stop after this long (tests, demos)")
    add_zenoh_arguments(parser)


def add_settings_arguments(parser: argparse.ArgumentParser, hands_help: str,
                           sides_default: str) -> None:
    """The flags ``settings_from_args`` reads that every user of the Pipeline shares: the
    settings file, the hands, the models and method, the calibrations and ``--no-ik``.
    """
    parser.add_argument("--settings", metavar="FILE",
                        help="bridge settings, .json or .toml (see docs/service.md)")
    parser.add_argument("--hands", type=int, choices=[1, 2], help=hands_help)
    parser.add_argument("--sides", nargs="+", choices=["left", "right"],
                        help=f"the hands expected (default: {sides_default})")
    parser.add_argument("--models", metavar="DIR",
                        help="models folder (default: the shipped models)")
    parser.add_argument("--method", choices=["rpa", "pca", "palmp", "multi"],
                        help="CNN method for relabeling (default: the settings', palmp)")
    parser.add_argument("--calibration", metavar="FILE",
                        help="hand calibration JSON (handbridge calibrate), both hands")
    parser.add_argument("--calibration-left", metavar="FILE", help="the left hand's own")
    parser.add_argument("--calibration-right", metavar="FILE", help="the right hand's own")
    parser.add_argument("--no-ik", action="store_true", help="labeled markers only, no poses")


def settings_from_args(args: argparse.Namespace) -> BridgeSettings:
    """BridgeSettings from --settings, then the flags on top."""
    base = BridgeSettings.load(args.settings) if getattr(args, "settings", None) else None
    data = {} if base is None else {
        k: getattr(base, k) for k in BridgeSettings.__dataclass_fields__
    }
    flags = {
        "bridge_id": getattr(args, "bridge_id", None),
        "source": getattr(args, "source", None),
        "models_dir": getattr(args, "models", None),
        "method": getattr(args, "method", None),
        "calibration": getattr(args, "calibration", None),
        "calibration_left": getattr(args, "calibration_left", None),
        "calibration_right": getattr(args, "calibration_right", None),
        "cpu_latency_us": getattr(args, "cpu_latency_us", None),
        "realtime_priority": getattr(args, "realtime_priority", None),
    }
    data.update({k: v for k, v in flags.items() if v is not None})
    if flags["cpu_latency_us"] == OFF:
        data["cpu_latency_us"] = None
    sides = getattr(args, "sides", None)
    hands = getattr(args, "hands", None)
    if sides:
        data["sides"] = tuple(sides)
    elif hands:
        data["sides"] = ("left", "right") if hands == 2 else ("right",)
    if getattr(args, "no_ik", False):
        data["ik"] = False
    return BridgeSettings(**data)


def build_service(settings: BridgeSettings, conf: zenoh.Config) -> BridgeService:
    """The service with the shipped labeler and, unless disabled, Pinocchio IK."""
    from .labeling import Labeler
    from .labeling.model import DEFAULT_MODELS

    folder = Path(settings.models_dir) if settings.models_dir else DEFAULT_MODELS
    labeler = Labeler.from_models(folder)
    ik_factory = pinocchio_ik_factory(settings) if settings.ik else None
    models = tuple(sorted(str(p) for p in folder.glob("*.onnx")))
    return BridgeService(settings, conf, labeler.label, ik_factory, models=models,
                         side_fn=labeler.sides_of)


def _endpoints_text(args: argparse.Namespace) -> str:
    """The session's flags in words, for an error ("connect tcp/10.0.0.2:7447; mode client"),
    or the default endpoint when none is given.
    """
    from .zenoh_config import DEFAULT_ENDPOINT

    parts = [f"{what} {', '.join(eps)}" for what, eps in
             (("listen", getattr(args, "listen", None) or []),
              ("connect", getattr(args, "connect", None) or [])) if eps]
    if getattr(args, "config", None):
        parts.append(f"config {args.config}")
    if getattr(args, "mode", None):
        parts.append(f"mode {args.mode}")
    return "; ".join(parts) or f"listen {DEFAULT_ENDPOINT} (the default)"


def run(args: argparse.Namespace) -> int:
    """``handbridge serve``: run until SIGINT/SIGTERM (or --seconds), then close cleanly."""
    from .zenoh_config import zenoh_config

    try:
        settings = settings_from_args(args)
        conf = zenoh_config(args, role="listen")
        service = build_service(settings, conf)
    except HandbridgeError as exc:
        log.error("%s", exc)
        return 2
    stop = threading.Event()

    def _stop(signum: int, _frame: Any) -> None:
        log.info("signal %d: shutting down", signum)
        stop.set()

    old = {sig: signal.signal(sig, _stop) for sig in (signal.SIGINT, signal.SIGTERM)}
    # every thread so far, and those start() opens (Zenoh's), inherit it
    service.realtime = request_realtime(settings.realtime_priority)
    try:
        service.start()
    except BridgeConflict as exc:
        log.error("%s", exc)
        return 3
    except zenoh.ZError as exc:  # e.g. the endpoint is taken by another bridge
        log.error("cannot open the Zenoh session (%s): %s", _endpoints_text(args), exc)
        return 3
    try:
        stop.wait(timeout=args.seconds) if getattr(args, "seconds", None) else _wait(stop)
    finally:
        service.close()
        for sig, handler in old.items():
            signal.signal(sig, handler)
        log.info("bridge stopped: %s", json.dumps(
            {k: v for k, v in service.counters_dict().items() if isinstance(v, (int, float))}))
    return 0


def _wait(stop: threading.Event) -> None:
    while not stop.wait(timeout=1.0):
        pass


__all__ = ["BridgeConflict", "BridgeService", "Counters", "ServiceConfigError", "build_service",
           "settings_from_args"]
