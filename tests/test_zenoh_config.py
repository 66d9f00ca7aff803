"""Session configs from the shared flags; a listen/connect pair meets on loopback."""

from __future__ import annotations

import json
import threading
from argparse import Namespace
from pathlib import Path

import pytest
import zenoh

from bridge.errors import ZenohConfigError
from bridge.zenoh_config import DEFAULT_ENDPOINT, free_tcp_port, zenoh_config


def _get(conf: zenoh.Config, key: str) -> object:
    return json.loads(conf.get_json(key))


def test_defaults_bridge_listens_others_connect() -> None:
    bridge = zenoh_config(Namespace(mode=None, connect=[], listen=[], config=None), role="listen")
    assert _get(bridge, "listen/endpoints") == [DEFAULT_ENDPOINT]
    assert _get(bridge, "mode") == "peer"
    assert _get(bridge, "scouting/multicast/enabled") is False
    other = zenoh_config(Namespace())
    assert _get(other, "connect/endpoints") == [DEFAULT_ENDPOINT]
    assert _get(other, "listen/endpoints") == []
    assert _get(other, "scouting/multicast/enabled") is False


def test_flags_replace_defaults() -> None:
    conf = zenoh_config(
        Namespace(mode="client", connect=["tcp/10.0.0.2:7447"], listen=[], config=None),
        role="listen",
    )
    assert _get(conf, "mode") == "client"
    assert _get(conf, "connect/endpoints") == ["tcp/10.0.0.2:7447"]
    assert _get(conf, "listen/endpoints") == []


def test_config_file_is_the_base(tmp_path: Path) -> None:
    f = tmp_path / "z.json5"
    f.write_text('{ mode: "peer", scouting: { multicast: { enabled: true } } }')
    conf = zenoh_config(Namespace(config=str(f), listen=["tcp/127.0.0.1:9"]))
    assert _get(conf, "scouting/multicast/enabled") is True
    assert _get(conf, "listen/endpoints") == ["tcp/127.0.0.1:9"]


def test_bad_inputs_raise_config_error(tmp_path: Path) -> None:
    with pytest.raises(ZenohConfigError, match="nope.json5"):
        zenoh_config(Namespace(config=str(tmp_path / "nope.json5")))
    with pytest.raises(ZenohConfigError, match="mode"):
        zenoh_config(Namespace(mode="router-ish"))
    with pytest.raises(ZenohConfigError, match="role"):
        zenoh_config(Namespace(), role="serve")  # type: ignore[arg-type]


@pytest.mark.zenoh
def test_listen_and_connect_sessions_meet() -> None:
    ep = f"tcp/127.0.0.1:{free_tcp_port()}"
    got = threading.Event()
    with (
        zenoh.open(zenoh_config(Namespace(listen=[ep]), role="listen")) as a,
        zenoh.open(zenoh_config(Namespace(connect=[ep]))) as b,
    ):
        sub = a.declare_subscriber("handtrack/v1/test", lambda s: got.set())
        for _ in range(50):
            b.put("handtrack/v1/test", b"x")
            if got.wait(0.05):
                break
        sub.undeclare()
    assert got.is_set()
