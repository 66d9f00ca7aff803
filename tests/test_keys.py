"""Key expressions: one chunk per id, wildcards on request, ids read back from keys."""

from __future__ import annotations

import re

import pytest

from bridge import keys
from bridge.errors import InvalidKey


def test_key_layout() -> None:
    assert keys.markers_key("optitrack-1") == "handtrack/v1/markers/optitrack-1"
    assert keys.truth_key("rec.a") == "handtrack/v1/truth/rec.a"
    assert keys.poses_key("s_1") == "handtrack/v1/poses/s_1"
    assert keys.status_key("b1") == "handtrack/v1/status/b1"
    assert keys.alive_key("b1") == "handtrack/v1/alive/bridge/b1"
    assert keys.markers_key("*") == "handtrack/v1/markers/*"


@pytest.mark.parametrize("bad", ["", "a/b", "a*", "**", "x?y", "$x", "a#", "..", "sp ace", 3])
def test_bad_ids_are_rejected_with_the_value(bad: object) -> None:
    with pytest.raises(InvalidKey, match=re.escape(repr(bad))):
        keys.markers_key(bad)  # type: ignore[arg-type]


def test_last_chunk() -> None:
    assert keys.last_chunk(keys.poses_key("tracker2")) == "tracker2"
    with pytest.raises(InvalidKey):
        keys.last_chunk("other/v1/markers/x")
    with pytest.raises(InvalidKey):
        keys.last_chunk("handtrack/v1")
