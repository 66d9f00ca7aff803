"""The bridge's own settings (``handbridge serve --settings FILE``): typed, unknown keys rejected.

A JSON or TOML file (by suffix) with these top-level keys, every one optional::

    {
      "bridge_id": "bridge",          # last chunk of the status and liveliness keys
      "source": "*",                  # marker source id to subscribe to ("*": every source)
      "sides": ["right"],             # hands expected per source: one or two of left/right
      "models_dir": null,             # the ONNX models and cards; null: the shipped ones
      "method": "palmp",              # CNN method for relabeling
      "retry_method": "multi",        # CNN method after a labeling fails the IK check
      "calibration": null,            # hand calibration JSON (bridge.ik), null: the default
      "calibration_left": null,       # one hand's own calibration, in place of "calibration"
      "calibration_right": null,      #   (a glove's markers sit differently on each hand)
      "auto_calibrate_frames": 240,   # a hand without a file: calibrated from this many
                                      #   accepted frames in the background (0: never)
      "ik": true,                     # solve IK (false: labeled markers only)
      "queue_size": 6,                # frames waiting for the worker; older ones are dropped
      "block": false,                 # publish poses with congestion control BLOCK, not DROP
      "max_points": 200,              # larger frames are malformed
      "max_sources": 8,               # frames of further source ids are refused
      "min_extent_mm": 20.0,          # a cloud of >= 4 points spanning less is a unit error
      "reorder_window": 120,          # frame-number step back taken as a publisher restart
      "restart_gap_s": 0.5,           # silence after which any frame number starts afresh
      "latency_window": 2000,         # frames in the latency percentiles
      "log_interval_s": 5.0,          # at most one warning per kind in this time
      "cpu_latency_us": 0,            # hold a CPU latency request of this many us while
                                      #   frames flow (bridge.cpu_latency; 0: idle cores
                                      #   poll; null: none)
      "realtime_priority": 1,         # SCHED_FIFO priority of handbridge serve's threads
                                      #   (bridge.realtime; 0: normal; refused: normal)
      "tracker": {...},               # bridge.tracking.TrackerConfig fields
      "split": {...}                  # bridge.tracking.SplitConfig fields (not "sides")
    }

Lengths in mm, times in seconds. Zenoh itself is configured by zenoh's own JSON5 file
(``--config``) and the shared flags, never here.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10: tomli, the package that became tomllib in 3.11
    import tomli as tomllib

from .cpu_latency import valid_us
from .errors import ServiceConfigError, TrackerConfigError
from .keys import check_id
from .realtime import DEFAULT_PRIORITY, MAX_PRIORITY, valid_priority
from .tracking.hands import SIDES, SplitConfig
from .tracking.tracker import TrackerConfig

METHODS = ("rpa", "pca", "palmp", "multi")


@dataclass(frozen=True)
class BridgeSettings:
    """Settings of one bridge (see the module docstring for each key)."""

    bridge_id: str = "bridge"
    source: str = "*"
    sides: tuple[str, ...] = ("right",)
    models_dir: str | None = None
    method: str = "palmp"
    retry_method: str = "multi"
    calibration: str | None = None
    calibration_left: str | None = None
    calibration_right: str | None = None
    auto_calibrate_frames: int = 240
    ik: bool = True
    queue_size: int = 6
    block: bool = False
    max_points: int = 200
    max_sources: int = 8
    min_extent_mm: float = 20.0
    reorder_window: int = 120
    restart_gap_s: float = 0.5
    latency_window: int = 2000
    log_interval_s: float = 5.0
    cpu_latency_us: int | None = 0
    realtime_priority: int = DEFAULT_PRIORITY
    tracker: TrackerConfig = field(default_factory=TrackerConfig)
    split: SplitConfig = field(default_factory=SplitConfig)

    def __post_init__(self) -> None:
        try:
            check_id(self.bridge_id, "bridge_id")
            check_id(self.source, "source")
        except ValueError as exc:
            raise ServiceConfigError(str(exc)) from None
        sides = tuple(self.sides)
        if not 1 <= len(sides) <= 2 or len(set(sides)) != len(sides) or any(
            s not in SIDES for s in sides
        ):
            raise ServiceConfigError(f"sides must be one or two distinct of {SIDES}, got {sides!r}")
        object.__setattr__(self, "sides", sides)
        for name in ("method", "retry_method"):
            if getattr(self, name) not in METHODS:
                raise ServiceConfigError(
                    f"{name} must be one of {METHODS}, got {getattr(self, name)!r}"
                )
        value = self.auto_calibrate_frames
        if not isinstance(value, int) or isinstance(value, bool) or not (
                value == 0 or value >= 20):
            raise ServiceConfigError(f"auto_calibrate_frames must be 0 or an integer >= 20, "
                                     f"got {value!r}")
        for name in ("queue_size", "max_points", "max_sources", "reorder_window",
                     "latency_window"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise ServiceConfigError(f"{name} must be an integer >= 1, got {value!r}")
        if self.queue_size > 16:
            raise ServiceConfigError(f"queue_size must be <= 16, got {self.queue_size!r}")
        for name in ("min_extent_mm", "restart_gap_s", "log_interval_s"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or isinstance(value, bool) or value < 0:
                raise ServiceConfigError(f"{name} must be a number >= 0, got {value!r}")
        value = self.cpu_latency_us
        if value is not None and not valid_us(value):
            raise ServiceConfigError(f"cpu_latency_us must be null or an integer >= 0 "
                                     f"(microseconds), got {value!r}")
        if not valid_priority(self.realtime_priority):
            raise ServiceConfigError(f"realtime_priority must be an integer in 0-{MAX_PRIORITY} "
                                     f"(0: normal priority), got {self.realtime_priority!r}")
        for name in ("ik", "block"):
            if not isinstance(getattr(self, name), bool):
                raise ServiceConfigError(f"{name} must be true or false, got "
                                         f"{getattr(self, name)!r}")
        tracker = dataclasses.replace(
            self.tracker, method=self.method, retry_method=self.retry_method
        )
        object.__setattr__(self, "tracker", tracker)
        if self.split.sides != sides:
            try:
                object.__setattr__(self, "split", dataclasses.replace(self.split, sides=sides))
            except TrackerConfigError as exc:
                raise ServiceConfigError(str(exc)) from None

    def calibration_of(self, side: str) -> str | None:
        """The calibration file of one hand: its own, else the shared one (None: default)."""
        return getattr(self, f"calibration_{side}") or self.calibration

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> BridgeSettings:
        """Build from a plain dict (a parsed file); unknown keys raise ServiceConfigError."""
        if not isinstance(data, dict):
            raise ServiceConfigError(f"bridge settings must be a table, got {type(data).__name__}")
        data = dict(data)
        nested: dict[str, Any] = {}
        for key, kind, banned in (("tracker", TrackerConfig, ("method", "retry_method")),
                                  ("split", SplitConfig, ("sides",))):
            if key in data:
                nested[key] = _build(kind, data.pop(key), key, banned)
        _check_keys(cls, data, "bridge settings", exclude=("tracker", "split"))
        if "sides" in data:
            data["sides"] = _tuple(data["sides"], "sides")
        try:
            return cls(**data, **nested)
        except TypeError as exc:
            raise ServiceConfigError(f"bridge settings: {exc}") from None

    @classmethod
    def load(cls, path: str | Path) -> BridgeSettings:
        """Read a .json or .toml settings file."""
        path = Path(path)
        try:
            text = path.read_text()
        except OSError as exc:
            raise ServiceConfigError(f"bridge settings {path}: {exc.strerror}") from None
        try:
            if path.suffix.lower() == ".toml":
                data = tomllib.loads(text)
            elif path.suffix.lower() == ".json":
                data = json.loads(text)
            else:
                raise ServiceConfigError(
                    f"bridge settings {path}: use a .json or .toml file, got {path.suffix!r}"
                )
        except (json.JSONDecodeError, tomllib.TOMLDecodeError) as exc:
            raise ServiceConfigError(f"bridge settings {path}: {exc}") from None
        try:
            return cls.from_dict(data)
        except ServiceConfigError as exc:
            raise ServiceConfigError(f"{path}: {exc}") from None


def _check_keys(cls: type, data: dict[str, Any], what: str, exclude: tuple[str, ...] = ()) -> None:
    known = [f.name for f in fields(cls) if f.name not in exclude]
    unknown = sorted(set(data) - set(known))
    if unknown:
        raise ServiceConfigError(f"unknown key(s) {unknown} in {what}; known: {known}")


def _tuple(value: Any, name: str) -> tuple:
    if isinstance(value, str) or not isinstance(value, (list, tuple)):
        raise ServiceConfigError(f"{name} must be a list, got {value!r}")
    return tuple(value)


def _build(kind: type, data: Any, what: str, banned: tuple[str, ...]) -> Any:
    if not isinstance(data, dict):
        raise ServiceConfigError(f"{what} must be a table, got {data!r}")
    _check_keys(kind, data, what, exclude=banned)
    values = {k: (_tuple(v, k) if isinstance(v, list) else v) for k, v in data.items()}
    try:
        return kind(**values)
    except (TrackerConfigError, TypeError) as exc:
        raise ServiceConfigError(f"{what}: {exc}") from None
