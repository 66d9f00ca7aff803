"""The marker set: marker names, the joint and segment each sits on, the rigid back-of-hand triad.

A marker set is data (``bridge/data/<name>.json``); the default is the 19-marker glove of
Han et al. 2018. Lengths are in millimetres.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import cache, cached_property
from importlib import resources
from pathlib import Path

from .errors import UnknownMarker


@dataclass(frozen=True)
class Marker:
    """One marker: its name, the joint it sits over and the rigid segment it moves with."""

    name: str
    joint: str
    segment: str


@dataclass(frozen=True)
class MarkerSet:
    """An ordered set of markers; the order is the label index used everywhere."""

    name: str
    markers: tuple[Marker, ...]
    triad: tuple[str, str, str]
    triad_sides_mm: tuple[float, float, float]
    """Side lengths (0-1, 1-2, 0-2) of the triad triangle, in mm."""

    def __post_init__(self) -> None:
        names = self.names
        if len(set(names)) != len(names):
            raise ValueError(f"duplicate marker names in marker set {self.name!r}: {names}")
        for t in self.triad:
            self.index(t)
        if min(self.triad_sides_mm) <= 0:
            raise ValueError(f"triad side lengths must be positive, got {self.triad_sides_mm}")

    @cached_property
    def names(self) -> tuple[str, ...]:
        """Marker names in label order."""
        return tuple(m.name for m in self.markers)

    def __len__(self) -> int:
        return len(self.markers)

    def index(self, name: str) -> int:
        """Label index of a marker name; raises UnknownMarker listing the valid names."""
        try:
            return self.names.index(name)
        except ValueError:
            raise UnknownMarker(name, self.names) from None

    @cached_property
    def triad_indices(self) -> tuple[int, int, int]:
        """Label indices of the three rigid back-of-hand markers."""
        a, b, c = (self.index(n) for n in self.triad)
        return a, b, c

    @cached_property
    def finger_groups(self) -> tuple[int, ...]:
        """Per marker, a 0-based group id: its finger (the first word of its joint: thumb,
        index, ..., wrist), numbered in order of first appearance.
        """
        fingers = list(dict.fromkeys(m.joint.split("_")[0] for m in self.markers))
        return tuple(fingers.index(m.joint.split("_")[0]) for m in self.markers)

    def indices_on(self, segment: str) -> list[int]:
        """Label indices of the markers attached to a segment."""
        return [i for i, m in enumerate(self.markers) if m.segment == segment]

    @classmethod
    def from_dict(cls, data: dict) -> MarkerSet:
        """Build from the JSON layout of ``bridge/data/han19.json``."""
        triad = tuple(data["triad"]["markers"])
        sides = data["triad"]["side_lengths_mm"]
        a, b, c = triad
        return cls(
            name=data["name"],
            markers=tuple(Marker(m["name"], m["joint"], m["segment"]) for m in data["markers"]),
            triad=(a, b, c),
            triad_sides_mm=(
                float(sides[f"{a}-{b}"]),
                float(sides[f"{b}-{c}"]),
                float(sides[f"{a}-{c}"]),
            ),
        )

    @classmethod
    def load(cls, path: str | Path) -> MarkerSet:
        """Load a marker set from a JSON file."""
        return cls.from_dict(json.loads(Path(path).read_text()))


@cache
def default_markerset() -> MarkerSet:
    """The 19-marker glove of Han et al. 2018."""
    text = resources.files("bridge").joinpath("data/han19.json").read_text()
    return MarkerSet.from_dict(json.loads(text))
