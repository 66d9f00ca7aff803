"""BridgeSettings: typed, unknown keys rejected, JSON and TOML files."""

from __future__ import annotations

import json

import pytest

from bridge.errors import ServiceConfigError
from bridge.settings import BridgeSettings


def test_defaults_and_nested_tables_from_json(tmp_path):
    path = tmp_path / "bridge.json"
    path.write_text(json.dumps({"sides": ["left", "right"], "queue_size": 1,
                                "tracker": {"gate_mm": 20.0}, "split": {"link_mm": 50.0}}))
    s = BridgeSettings.load(path)
    assert s.sides == ("left", "right") and s.queue_size == 1
    assert s.tracker.gate_mm == 20.0 and s.split.link_mm == 50.0
    assert s.split.sides == ("left", "right")  # the hands are given once, at the top
    assert s.tracker.method == "palmp" and s.tracker.retry_method == "multi"


def test_toml(tmp_path):
    path = tmp_path / "bridge.toml"
    path.write_text('bridge_id = "lab-1"\nmethod = "multi"\n[tracker]\nmin_tracked = 6\n')
    s = BridgeSettings.load(path)
    assert (s.bridge_id, s.method, s.tracker.min_tracked, s.tracker.method) == (
        "lab-1", "multi", 6, "multi")


@pytest.mark.parametrize("data, match", [
    ({"queue_sise": 2}, "queue_sise"),
    ({"tracker": {"gate": 3}}, "gate"),
    ({"split": {"sides": ["left"]}}, "sides"),
    ({"tracker": {"method": "pca"}}, "method"),
    ({"sides": ["up"]}, "'up'"),
    ({"sides": "right"}, "list"),
    ({"method": "cnn"}, "'cnn'"),
    ({"queue_size": 0}, "queue_size"),
    ({"queue_size": 100}, "100"),
    ({"bridge_id": "a/b"}, "a/b"),
    ({"ik": "yes"}, "'yes'"),
    ({"tracker": {"gate_mm": -1}}, "-1"),
    ({"tracker": {"velocity_gain": "fast"}}, "velocity_gain must be a number, got 'fast'"),
    ({"cpu_latency_us": -5}, "cpu_latency_us"),
    ({"cpu_latency_us": 2.5}, "cpu_latency_us"),
    ({"realtime_priority": 100}, "realtime_priority"),
    ({"realtime_priority": -1}, "realtime_priority"),
    ({"realtime_priority": True}, "realtime_priority"),
])
def test_bad_settings_name_the_key_or_value(data, match):
    with pytest.raises(ServiceConfigError, match=match):
        BridgeSettings.from_dict(data)


def test_bad_files(tmp_path):
    with pytest.raises(ServiceConfigError, match="No such file"):
        BridgeSettings.load(tmp_path / "missing.json")
    (tmp_path / "x.yaml").write_text("a: 1")
    with pytest.raises(ServiceConfigError, match=".yaml"):
        BridgeSettings.load(tmp_path / "x.yaml")
    (tmp_path / "x.json").write_text("{")
    with pytest.raises(ServiceConfigError, match="x.json"):
        BridgeSettings.load(tmp_path / "x.json")


def test_each_hand_may_have_its_own_calibration():
    s = BridgeSettings(sides=("left", "right"), calibration="both.json",
                       calibration_right="right.json")
    assert s.calibration_of("left") == "both.json"
    assert s.calibration_of("right") == "right.json"
    assert BridgeSettings().calibration_of("right") is None


@pytest.mark.parametrize("value", [-1, 5, 2.5, True])
def test_auto_calibrate_frames_is_0_or_enough_frames(value):
    with pytest.raises(ServiceConfigError, match="auto_calibrate_frames"):
        BridgeSettings(auto_calibrate_frames=value)
