"""The shipped demo data: han2018 User 4's two hands and each hand's IK calibration.

The recordings are 300-frame cuts (2.5 s at 120 Hz, mm) of a user the networks never saw; each
calibration was estimated on the first second of its recording, as a session starts
(``handbridge calibrate bridge/data/demo_left.trc --seconds 1 --out ...``). Credit, licence
and provenance: bridge/data/README.md.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

SIDES = ("left", "right")


def _data(name: str) -> Path:
    return Path(str(resources.files("bridge").joinpath(f"data/{name}")))


def demo_sides(hands: int) -> tuple[str, ...]:
    """The demo hands replayed for one or two hands: the right one, or left and right."""
    return SIDES if hands == 2 else ("right",)


def demo_recordings(sides: tuple[str, ...] = SIDES) -> list[Path]:
    """The demo's TRC file of each side, in the order given."""
    return [_data(f"demo_{s}.trc") for s in sides]


def demo_calibrations(sides: tuple[str, ...] = SIDES) -> dict[str, Path]:
    """The shipped IK calibration file of each demo hand."""
    return {s: _data(f"demo_{s}_ik_calibration.json") for s in sides}


def calibration_flags(calibrations: dict[str, Path]) -> list[str]:
    """``handbridge serve`` flags giving each hand its calibration file."""
    return [a for side, path in calibrations.items()
            for a in (f"--calibration-{side}", str(path))]
