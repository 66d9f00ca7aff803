"""The shipped demo data: each hand's calibration is what `handbridge calibrate` makes of it."""

from __future__ import annotations

import json

import numpy as np

from bridge.demo_data import calibration_flags, demo_calibrations, demo_recordings
from bridge.ik.calibration import add_arguments, run


def _numbers(value):
    """Every number of a parsed JSON value, in a fixed order."""
    if isinstance(value, dict):
        return [x for k in sorted(value) for x in _numbers(value[k])]
    if isinstance(value, list):
        return [x for v in value for x in _numbers(v)]
    return [float(value)] if isinstance(value, (int, float)) else []


def test_each_shipped_calibration_is_reproduced_from_the_first_second(tmp_path):
    import argparse

    parser = argparse.ArgumentParser()
    add_arguments(parser)
    for (side, shipped), rec in zip(demo_calibrations().items(), demo_recordings()):
        out = tmp_path / f"{side}.json"
        assert run(parser.parse_args([str(rec), "--seconds", "1", "--out", str(out)])) == 0
        np.testing.assert_allclose(_numbers(json.loads(out.read_text())),
                                   _numbers(json.loads(shipped.read_text())), atol=1e-6)


def test_calibration_flags_name_each_side():
    flags = calibration_flags(demo_calibrations(("right",)))
    assert flags[0] == "--calibration-right" and flags[1].endswith("demo_right_ik_calibration.json")
