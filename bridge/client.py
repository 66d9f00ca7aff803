"""The Python client of the pose stream: subscribe, get the latest pose, iterate over frames.

::

    with HandPoseClient("tcp/127.0.0.1:7447", "optitrack") as client:
        client.wait_connected(timeout_s=5)
        frame = client.latest()              # PoseFrame or None; never blocks
        for frame in client.frames(timeout_s=1.0):   # every frame, oldest first
            print(frame.frame_number, frame.hands[0].joint_angles_rad)

Poses arrive as ``bridge.wire.PoseFrame`` (metres, the tracker's right-handed world frame,
quaternions x, y, z, w; see ``bridge/wire/convert.py``). Keys are those of ``bridge/keys.py``:
``handtrack/v1/poses/<source_id>``, the queryable ``handtrack/v1/status/<bridge_id>``, and the
bridge's liveliness token ``handtrack/v1/alive/bridge/<bridge_id>``. Tokens of other wire
versions (``handtrack/<v>/alive/bridge/*``) are watched too, so that a newer bridge reads as
``INCOMPATIBLE`` rather than absent.

Connection states (``client.state``): ``DISCONNECTED`` (no bridge seen since opening: none
running, or a wrong endpoint; Zenoh keeps trying), ``CONNECTED`` (a v1 bridge's token is
alive), ``RECONNECTING`` (a bridge was seen and went away), ``INCOMPATIBLE`` (only bridges of
another wire version are alive, or the last frame carried a newer schema version), ``CLOSED``.
Frames that do not decode are counted in ``client.stats``, never raised from the callback.
"""

from __future__ import annotations

import enum
import threading
import time
from collections import deque
from collections.abc import Iterator
from typing import NamedTuple

import zenoh

from . import keys
from .errors import ClientError, IncompatibleSchema, MalformedFrame
from .wire.convert import SCHEMA_VERSION, PoseFrame, Status, decode_pose_frame, decode_status
from .wire.handtrack.v1 import pose_pb2, status_pb2
from .zenoh_config import loopback_config

ALIVE_ANY_VERSION = "handtrack/*/alive/bridge/*"


class ConnectionState(enum.Enum):
    """What the client knows about the bridge (see the module docstring)."""

    DISCONNECTED = "disconnected"
    CONNECTED = "connected"
    RECONNECTING = "reconnecting"
    INCOMPATIBLE = "incompatible"
    CLOSED = "closed"


class ClientStats(NamedTuple):
    """Counters since the client opened (frames are HandPoseFrames on the poses key)."""

    frames_received: int  # decoded and accepted
    frames_dropped: int  # accepted but pushed out of the full queue before being read
    frames_missing: int  # frame-number gaps between consecutive accepted frames
    frames_incompatible: int  # newer schema version
    frames_malformed: int  # not a valid HandPoseFrame
    last_frame_number: int


def endpoint_config(endpoint: str) -> zenoh.Config:
    """A peer that connects to ``endpoint`` (e.g. ``tcp/127.0.0.1:7447``), scouting off.

    Zenoh retries the connection forever, at most one second apart, so a bridge that starts
    late or restarts is found again. Raises ZenohConfigError for a malformed endpoint.
    """
    config = loopback_config(connect=[endpoint])
    config.insert_json5(
        "connect/retry",
        '{"period_init_ms": 250, "period_max_ms": 1000, "period_increase_factor": 2}',
    )
    return config


class HandPoseClient:
    """Subscriber to one source's poses (``"*"``: every source) with the bridge's state.

    connection: a ``zenoh.Config`` or an endpoint string (``"tcp/host:port"``).
    queue_size: frames kept for ``next``/``frames`` (the oldest is dropped when full).
    """

    def __init__(
        self,
        connection: zenoh.Config | str = "tcp/127.0.0.1:7447",
        source_id: str = keys.WILDCARD,
        *,
        queue_size: int = 1024,
    ) -> None:
        if queue_size < 1:
            raise ClientError(f"queue_size must be >= 1, got {queue_size}")
        key = keys.poses_key(source_id)
        if isinstance(connection, str):
            config = endpoint_config(connection)
        elif isinstance(connection, zenoh.Config):
            config = connection
        else:
            raise ClientError(
                f"connection must be a zenoh.Config or an endpoint string, got {connection!r}"
            )
        self.source_id = source_id
        self._cond = threading.Condition()
        self._queue: deque[PoseFrame] = deque(maxlen=queue_size)
        self._latest: PoseFrame | None = None
        self._counts = dict.fromkeys(ClientStats._fields, 0)
        self._compatible: set[str] = set()
        self._other_version: set[str] = set()
        self._ever_connected = False
        self._last_incompatible = False
        self._closed = False
        self._session = zenoh.open(config)
        try:
            self._alive = self._session.liveliness().declare_subscriber(
                ALIVE_ANY_VERSION, self._on_token, history=True
            )
            self._subscriber = self._session.declare_subscriber(key, self._on_frame)
        except Exception:
            self._session.close()
            raise

    # ------------------------------------------------------------------ callbacks (zenoh thread)

    def _on_token(self, sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        version = key.split("/")[1] if key.count("/") >= 1 else ""
        with self._cond:
            tokens = self._compatible if version == keys.ROOT.split("/")[1] else self._other_version
            if sample.kind == zenoh.SampleKind.PUT:
                tokens.add(key)
            else:
                tokens.discard(key)
            if self._compatible:
                self._ever_connected = True
            self._cond.notify_all()

    def _on_frame(self, sample: zenoh.Sample) -> None:
        data = sample.payload.to_bytes()
        try:
            frame = decode_pose_frame(data)
        except MalformedFrame as exc:
            newer = exc.reason == "schema_version" and _schema_version(data) > SCHEMA_VERSION
            with self._cond:
                self._counts["frames_incompatible" if newer else "frames_malformed"] += 1
                self._last_incompatible = self._last_incompatible or newer
                self._cond.notify_all()
            return
        with self._cond:
            c = self._counts
            if c["frames_received"] and frame.frame_number > c["last_frame_number"] + 1:
                c["frames_missing"] += frame.frame_number - c["last_frame_number"] - 1
            c["frames_received"] += 1
            c["last_frame_number"] = frame.frame_number
            if len(self._queue) == self._queue.maxlen:
                c["frames_dropped"] += 1
            self._queue.append(frame)
            self._latest = frame
            self._last_incompatible = False
            self._cond.notify_all()

    # ------------------------------------------------------------------ public API

    @property
    def state(self) -> ConnectionState:
        """The connection state now (never blocks)."""
        with self._cond:
            if self._closed:
                return ConnectionState.CLOSED
            if self._last_incompatible:
                return ConnectionState.INCOMPATIBLE
            if self._compatible:
                return ConnectionState.CONNECTED
            if self._other_version:
                return ConnectionState.INCOMPATIBLE
            if self._ever_connected:
                return ConnectionState.RECONNECTING
            return ConnectionState.DISCONNECTED

    @property
    def stats(self) -> ClientStats:
        """Counters since the client opened."""
        with self._cond:
            return ClientStats(**self._counts)

    def wait_connected(self, timeout_s: float) -> bool:
        """Wait until a compatible bridge is alive; False when ``timeout_s`` passed first."""
        deadline = time.monotonic() + timeout_s
        with self._cond:
            while not (self._compatible and not self._closed):
                left = deadline - time.monotonic()
                if left <= 0 or self._closed:
                    return False
                self._cond.wait(left)
            return True

    def latest(self) -> PoseFrame | None:
        """The most recent frame, or None before the first (never blocks)."""
        with self._cond:
            return self._latest

    def next(self, timeout_s: float | None = None) -> PoseFrame | None:
        """The oldest unread frame, waiting up to ``timeout_s`` (None: forever) for one.

        Returns None on timeout or once the client is closed.
        """
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        with self._cond:
            while not self._queue:
                if self._closed:
                    return None
                left = None if deadline is None else deadline - time.monotonic()
                if left is not None and left <= 0:
                    return None
                self._cond.wait(left)
            return self._queue.popleft()

    def frames(self, timeout_s: float | None = None) -> Iterator[PoseFrame]:
        """Every frame in arrival order; stops when none came for ``timeout_s`` or on close."""
        while (frame := self.next(timeout_s)) is not None:
            yield frame

    def __iter__(self) -> Iterator[PoseFrame]:
        """``for frame in client``: every frame until the client is closed."""
        return self.frames(None)

    def status(self, timeout_s: float = 1.0) -> list[Status]:
        """Ask every bridge for its status (blocks up to ``timeout_s``).

        Raises IncompatibleSchema when only bridges of a newer schema answered, ClientError
        when none answered or the client is closed.
        """
        if self._closed:
            raise ClientError("the client is closed")
        key = keys.status_key(keys.WILDCARD)
        found, newer, bad = [], [], []
        for reply in self._session.get(key, timeout=timeout_s):
            if reply.ok is None:
                continue
            data = reply.ok.payload.to_bytes()
            try:
                found.append(decode_status(data))
            except MalformedFrame as exc:
                version = _status_schema_version(data)
                (newer if version > SCHEMA_VERSION else bad).append(f"{reply.ok.key_expr}: {exc}")
        if found:
            return found
        if newer:
            raise IncompatibleSchema(
                f"only bridges of a newer wire schema (this client reads {SCHEMA_VERSION}) "
                f"answered: {'; '.join(newer)}"
            )
        detail = f" ({'; '.join(bad)})" if bad else ""
        raise ClientError(f"no bridge answered on {key!r} within {timeout_s} s{detail}")

    def close(self) -> None:
        """Close the Zenoh session; waiting ``next`` calls return None. Idempotent."""
        with self._cond:
            if self._closed:
                return
            self._closed = True
            self._cond.notify_all()
        self._session.close()

    def __enter__(self) -> HandPoseClient:
        """Context manager: closes the client on exit."""
        return self

    def __exit__(self, *exc: object) -> None:
        """Close the client."""
        self.close()


def _schema_version(data: bytes) -> int:
    try:
        return int(pose_pb2.HandPoseFrame.FromString(data).schema_version)
    except Exception:  # garbage: no version to read
        return 0


def _status_schema_version(data: bytes) -> int:
    try:
        return int(status_pb2.BridgeStatus.FromString(data).schema_version)
    except Exception:  # garbage: no version to read
        return 0


__all__ = ["ALIVE_ANY_VERSION", "ClientStats", "ConnectionState", "HandPoseClient"]
