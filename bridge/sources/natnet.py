"""Live OptiTrack Motive stream over NatNet (the ``natnet`` PyPI package, the ``natnet`` extra).

Each NatNet frame of data becomes one SourceFrame (no truth). The points are every marker the
frame reports as seen: from NatNet 3.0 on, ``labeled_markers`` lists all reconstructed markers
(labeled or not, with an "unlabeled" flag) and those flagged *occluded* (a position Motive did
not measure this frame) are left out; older servers send the point cloud as
``unlabeled_marker_pos``, used when ``labeled_markers`` is absent. Motive streams metres by
default: ``unit_to_mm`` (default 1000) converts to mm. The frame number is NatNet's, the
timestamp its ``suffix.timestamp`` (seconds since the take started) in ns.

The package is imported when a NatNetSource is built, so handbridge runs without it. NatNet's
own threads receive frames into a small queue; when the consumer falls behind, the oldest
frame is dropped (``dropped`` counts them): a live stream should stay current.
"""

from __future__ import annotations

import logging
import queue
import socket
import threading
from collections.abc import Iterator
from typing import Any

import numpy as np

from ..errors import SourceError
from .source import SourceFrame

log = logging.getLogger(__name__)

_OCCLUDED = 0x01  # LabeledMarker.param bit, NatNet >= 2.6


def source_frame_from_natnet(frame: Any, unit_to_mm: float = 1000.0) -> SourceFrame:
    """Convert a ``natnet.DataFrame`` (or an object with its attributes) to a SourceFrame."""
    labeled = getattr(frame, "labeled_markers", None)
    ids = None
    if labeled is not None:
        seen = [m for m in labeled if not ((m.param or 0) & _OCCLUDED)]
        coords = [tuple(m.pos) for m in seen]
        ids = np.array([m.id_num for m in seen], dtype=np.int64)
    else:
        coords = [tuple(p) for p in (getattr(frame, "unlabeled_marker_pos", None) or ())]
    points = np.array(coords, dtype=np.float64).reshape(-1, 3) * unit_to_mm
    keep = np.isfinite(points).all(axis=1)
    if not keep.all():
        points = points[keep]
        ids = ids[keep] if ids is not None else None
    stamp = getattr(frame.suffix, "timestamp", 0.0) or 0.0
    return SourceFrame(
        points_mm=points,
        frame_number=int(frame.prefix.frame_number),
        timestamp_ns=int(round(float(stamp) * 1e9)),
        marker_ids=ids,
    )


def _import_natnet() -> Any:
    try:
        import natnet
    except ImportError:
        raise SourceError(
            "the NatNet source needs the natnet package: pip install 'handbridge[natnet]'"
        ) from None
    return natnet


def _check_local_address(ip: str) -> None:
    """Raise SourceError unless ip is an address of this machine (NatNet's sockets bind to it:
    a wrong --natnet-local otherwise fails as "NatNet server X: No such device").
    """
    try:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
            probe.bind((ip, 0))
    except OSError as exc:
        raise SourceError(f"--natnet-local {ip} is not an address of this machine "
                          f"({exc.strerror or exc}); give this machine's address on the "
                          "tracker network") from None


class NatNetSource:
    """A self-paced MarkerSource reading a Motive NatNet stream.

    server: Motive's IP address. local_ip: this machine's address on the tracker network.
    multicast: NatNet's default; False for unicast. rate_hz: the tracker's nominal rate
    (reporting only). stall_timeout_s: iteration raises SourceError when no frame arrives for
    this long. client: a ready ``natnet.NatNetClient``-like object (tests).
    """

    self_paced = True
    hand_sides: tuple[str, ...] = ()

    def __init__(
        self,
        server: str,
        local_ip: str = "127.0.0.1",
        multicast: bool = True,
        unit_to_mm: float = 1000.0,
        rate_hz: float = 120.0,
        connect_timeout_s: float = 5.0,
        stall_timeout_s: float = 10.0,
        queue_frames: int = 4,
        client: Any = None,
    ) -> None:
        """Connect to the server (raises SourceError when it does not answer in time)."""
        self.server, self.unit_to_mm, self.rate_hz = server, unit_to_mm, rate_hz
        self.stall_timeout_s = stall_timeout_s
        self.dropped = 0
        self._queue: queue.Queue[Any] = queue.Queue(maxsize=max(1, queue_frames))
        self._closed = threading.Event()
        _check_local_address(local_ip)
        if client is None:
            natnet = _import_natnet()
            client = natnet.NatNetClient(
                server_ip_address=server, local_ip_address=local_ip, use_multicast=multicast
            )
        self._client = client
        client.on_data_frame_received_event.handlers.append(self._on_frame)
        try:
            client.connect(timeout=connect_timeout_s)
        except TimeoutError:
            client.shutdown()
            raise SourceError(
                f"NatNet server {server} did not answer within {connect_timeout_s} s "
                "(is Motive streaming, and are the addresses right?)"
            ) from None
        except Exception as exc:  # natnet.NatNetError, OSError from its sockets
            client.shutdown()
            raise SourceError(f"NatNet server {server}: {exc}") from None
        client.run_async()

    def _on_frame(self, frame: Any) -> None:
        while True:
            try:
                self._queue.put_nowait(frame)
                return
            except queue.Full:
                try:
                    self._queue.get_nowait()
                    self.dropped += 1
                except queue.Empty:
                    pass

    def __iter__(self) -> Iterator[SourceFrame]:
        waited = 0.0
        while not self._closed.is_set():
            try:
                raw = self._queue.get(timeout=0.2)
            except queue.Empty:
                waited += 0.2
                if waited >= self.stall_timeout_s:
                    raise SourceError(
                        f"no frame from NatNet server {self.server} for {waited:.1f} s"
                    ) from None
                continue
            waited = 0.0
            yield source_frame_from_natnet(raw, self.unit_to_mm)

    def close(self) -> None:
        """Stop NatNet's threads and close its sockets."""
        if not self._closed.is_set():
            self._closed.set()
            self._client.shutdown()
