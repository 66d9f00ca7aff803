"""The Zenoh key expressions of handbridge, all in one place.

========================================  ==============  =========================================
key expression                            payload         who
========================================  ==============  =========================================
``handtrack/v1/markers/<source_id>``      MarkerFrame     tracker publisher -> bridge
``handtrack/v1/truth/<source_id>``        MarkerTruth     replay publisher -> demo/bench (optional;
                                                          the bridge never subscribes to it)
``handtrack/v1/poses/<source_id>``        HandPoseFrame   bridge -> clients
``handtrack/v1/status/<bridge_id>``       BridgeStatus    queryable of the bridge; clients ``get``
``handtrack/v1/alive/bridge/<bridge_id>`` (none)          liveliness token of a running bridge
========================================  ==============  =========================================

Ids are one key chunk: letters, digits, ``_``, ``-`` and ``.`` (no ``/`` and none of Zenoh's
wildcard or reserved characters ``* $ ? #``). Pass ``"*"`` to any function to get the wildcard
expression over every id (for subscribers and queries), e.g. ``markers_key("*")``.
"""

from __future__ import annotations

import re

from .errors import InvalidKey

ROOT = "handtrack/v1"
WILDCARD = "*"
_ID = re.compile(r"^[A-Za-z0-9_.\-]+$")


def check_id(ident: str, what: str = "id") -> str:
    """Return ident if it can be one key chunk (or is ``"*"``); raise InvalidKey otherwise."""
    if not isinstance(ident, str) or not (ident == WILDCARD or _ID.match(ident)):
        raise InvalidKey(
            f"{what} {ident!r} cannot be a Zenoh key chunk: use letters, digits, '_', '-', '.'"
        )
    if ident in (".", ".."):
        raise InvalidKey(f"{what} {ident!r} cannot be a Zenoh key chunk")
    return ident


def markers_key(source_id: str) -> str:
    """``handtrack/v1/markers/<source_id>``: unlabeled MarkerFrames from a tracker."""
    return f"{ROOT}/markers/{check_id(source_id, 'source id')}"


def truth_key(source_id: str) -> str:
    """``handtrack/v1/truth/<source_id>``: MarkerTruth for the frames of a replayed source."""
    return f"{ROOT}/truth/{check_id(source_id, 'source id')}"


def poses_key(source_id: str) -> str:
    """``handtrack/v1/poses/<source_id>``: HandPoseFrames the bridge made from that source."""
    return f"{ROOT}/poses/{check_id(source_id, 'source id')}"


def status_key(bridge_id: str) -> str:
    """``handtrack/v1/status/<bridge_id>``: the bridge's queryable, replying a BridgeStatus."""
    return f"{ROOT}/status/{check_id(bridge_id, 'bridge id')}"


def alive_key(bridge_id: str) -> str:
    """``handtrack/v1/alive/bridge/<bridge_id>``: liveliness token held while a bridge runs."""
    return f"{ROOT}/alive/bridge/{check_id(bridge_id, 'bridge id')}"


def last_chunk(key_expr: object) -> str:
    """The id at the end of a concrete key (``str(sample.key_expr)`` works too)."""
    key = str(key_expr)
    if not key.startswith(ROOT + "/") or "/" not in key[len(ROOT) + 1 :]:
        raise InvalidKey(f"{key!r} is not a handbridge key (expected {ROOT}/<kind>/<id>)")
    return check_id(key.rsplit("/", 1)[1])


__all__ = [
    "ROOT",
    "WILDCARD",
    "alive_key",
    "check_id",
    "last_chunk",
    "markers_key",
    "poses_key",
    "status_key",
    "truth_key",
]
