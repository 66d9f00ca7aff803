"""Zenoh session configuration from the shared CLI flags (``--mode/--connect/--listen/--config``).

Defaults (no flag, no ``--config`` file): peer mode, multicast scouting **off** (nothing is
announced on or discovered from the LAN; sessions meet through explicit endpoints), and

- the bridge (``role="listen"``) listens on ``tcp/127.0.0.1:7447``;
- everyone else (``role="connect"``: publisher, clients, demo viewers) connects to
  ``tcp/127.0.0.1:7447`` and listens nowhere.

So ``handbridge serve`` and ``handbridge publish FILE`` on one machine find each other with no
flag. Across machines, give the bridge ``--listen tcp/0.0.0.0:7447`` and the others
``--connect tcp/<bridge-host>:7447``. ``--listen``/``--connect`` replace the default endpoints;
``--mode`` sets the session mode. With ``--config FILE`` the file is the base (its scouting and
endpoints are kept unless a flag overrides them).

``loopback_config`` and ``free_tcp_port`` are for tests and in-process demos: 127.0.0.1 only,
multicast and gossip scouting off, a port chosen at run time so parallel runs never collide.
"""

from __future__ import annotations

import json
import socket
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Literal

import zenoh

from .errors import ZenohConfigError

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"
Role = Literal["listen", "connect"]


def zenoh_config(args: Any, *, role: Role = "connect") -> zenoh.Config:
    """The session config from parsed flags (``args.mode/.connect/.listen/.config``).

    role: ``"listen"`` for the bridge (listens on DEFAULT_ENDPOINT by default), ``"connect"``
    for the others (connect to it by default). Missing attributes count as not given.
    """
    if role not in ("listen", "connect"):
        raise ZenohConfigError(f"role must be 'listen' or 'connect', got {role!r}")
    mode = getattr(args, "mode", None)
    connect = list(getattr(args, "connect", None) or [])
    listen = list(getattr(args, "listen", None) or [])
    path = getattr(args, "config", None)
    if path:
        try:
            conf = zenoh.Config.from_file(str(Path(path)))
        except Exception as exc:  # zenoh raises ZError or OSError-like errors
            raise ZenohConfigError(f"zenoh config {path}: {exc}") from None
    else:
        conf = zenoh.Config()
        _insert(conf, "scouting/multicast/enabled", False)
        mode = mode or "peer"
        if not connect and not listen:
            (listen if role == "listen" else connect).append(DEFAULT_ENDPOINT)
        if not listen:
            _insert(conf, "listen/endpoints", [])
    if mode:
        _insert(conf, "mode", mode)
    if connect:
        _insert(conf, "connect/endpoints", connect)
    if listen:
        _insert(conf, "listen/endpoints", listen)
    return conf


def loopback_config(
    listen: Sequence[str] = (), connect: Sequence[str] = (), mode: str = "peer"
) -> zenoh.Config:
    """A config for tests: the given endpoints only, multicast and gossip scouting off."""
    conf = zenoh.Config()
    _insert(conf, "mode", mode)
    _insert(conf, "scouting/multicast/enabled", False)
    _insert(conf, "scouting/gossip/enabled", False)
    _insert(conf, "listen/endpoints", list(listen))
    _insert(conf, "connect/endpoints", list(connect))
    return conf


def free_tcp_port(host: str = "127.0.0.1") -> int:
    """A TCP port that was free a moment ago (bind to port 0, read it, close)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


def _insert(conf: zenoh.Config, key: str, value: object) -> None:
    try:
        conf.insert_json5(key, json.dumps(value))
    except Exception as exc:  # zenoh.ZError: a bad endpoint or mode
        raise ZenohConfigError(f"zenoh config {key} = {value!r}: {exc}") from None


__all__ = ["DEFAULT_ENDPOINT", "free_tcp_port", "loopback_config", "zenoh_config"]
