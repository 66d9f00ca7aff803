"""Replay of one or two hand recordings as an unlabeled tracker stream, with ground truth.

Each frame: the markers of every hand that are present in the file (NaN markers are simply
absent) and not in an occlusion burst, plus ``ghosts`` ghost points, concatenated and shuffled
(labels dropped); the truth (marker-set index and hand index per point, -1 for ghosts) travels
alongside in the SourceFrame. Positions in mm, the recordings' (tracker) frame.

Two recordings (e.g. a left and a right hand) are merged into one two-hand cloud. If their mean
positions (over all frames) are closer than ``hand_separation_mm`` (default 250 mm), the second
recording is translated, by one constant vector for the whole replay, along the line between
the two means (along +x when they coincide) until they are that far apart; han2018's left and
right hands are already ~310 mm apart and stay where they are. The replay lasts as long as the
shorter recording; ``loop`` restarts both. ``resample_hz`` replays the recordings
interpolated to that rate (``Recording.resampled``): a 120 Hz file at 240 Hz as a 240 Hz tracker
would see the same hands, moving at their recorded speed, instead of its frames at twice the speed.

Occlusion bursts: per hand and frame, a burst starts with probability
``occlusion_rate_hz / rate_hz``; it hides one random visible marker for a uniform 5-60 frames
(``burst_frames``). Ghosts: ``bridge.labeling.corruption.ghosts`` (half near real markers,
half in the bounding box), new every frame; with ``ghost_life_frames`` N > 1 each ghost lives
a uniform 1-N frames instead, a near one at a fixed offset from its marker (a reflection on
the glove, following the hand; it stays while its marker is occluded), a far one at a fixed
place (a reflection in the room), and a new one is drawn when it dies. Everything random
comes from one ``np.random.Generator`` seeded with ``seed``, created afresh by each
``iter()``: two iterations yield the same frames.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import SourceError
from ..markerset import MarkerSet, default_markerset
from ..recordings import Recording, load_recording
from .source import SourceFrame

SIDES = ("left", "right")


@dataclass(frozen=True)
class ReplayConfig:
    """How a replay corrupts the recordings (see the module docstring). Rates in Hz."""

    loop: bool = False
    shuffle: bool = True
    occlusion_bursts: bool = False
    occlusion_rate_hz: float = 3.0
    burst_frames: tuple[int, int] = (5, 60)
    ghosts: int = 0
    ghost_life_frames: int = 1
    seed: int = 0
    hand_separation_mm: float = 250.0
    resample_hz: float | None = None

    def __post_init__(self) -> None:
        lo, hi = self.burst_frames
        if not 1 <= lo <= hi:
            raise SourceError(f"burst_frames must be 1 <= min <= max, got {self.burst_frames}")
        if not (isinstance(self.ghost_life_frames, int) and self.ghost_life_frames >= 1):
            raise SourceError(
                f"ghost_life_frames must be an integer >= 1, got {self.ghost_life_frames!r}")
        if self.occlusion_rate_hz < 0 or self.ghosts < 0 or self.hand_separation_mm < 0:
            raise SourceError(
                f"occlusion_rate_hz ({self.occlusion_rate_hz}), ghosts ({self.ghosts}) and "
                f"hand_separation_mm ({self.hand_separation_mm}) must be >= 0"
            )
        if self.resample_hz is not None and not 0 < self.resample_hz < float("inf"):
            raise SourceError(f"resample_hz must be positive, got {self.resample_hz!r}")


class ReplaySource:
    """A MarkerSource replaying one or two Recordings (not self-paced: schedule it)."""

    self_paced = False

    def __init__(
        self,
        recordings: Sequence[Recording],
        config: ReplayConfig | None = None,
        markerset: MarkerSet | None = None,
        sides: Sequence[str] | None = None,
    ) -> None:
        """recordings: one or two, same frame rate; sides overrides their ``.side``."""
        if not 1 <= len(recordings) <= 2:
            raise SourceError(f"replay takes one or two recordings, got {len(recordings)}")
        self.config = config or ReplayConfig()
        self.markerset = markerset or default_markerset()
        if self.config.resample_hz is not None:
            recordings = [r.resampled(self.config.resample_hz) for r in recordings]
        rates = {round(r.rate_hz, 6) for r in recordings}
        if len(rates) > 1:
            raise SourceError(f"recordings have different frame rates: {sorted(rates)} Hz")
        self.rate_hz = float(recordings[0].rate_hz)
        self.hand_sides = self._sides(recordings, sides)
        hands = [r.in_markerset(self.markerset) for r in recordings]  # MissingMarkers
        if len(hands) == 2:
            hands[1] = hands[1] + self._offset(hands[0], hands[1])
        self.n_frames = min(len(h) for h in hands)
        self.hands = [h[: self.n_frames] for h in hands]
        self._present = [np.isfinite(h).all(axis=2) for h in self.hands]  # (F, M) per hand

    @classmethod
    def from_paths(
        cls, paths: Sequence[str | Path], config: ReplayConfig | None = None, **kwargs: object
    ) -> ReplaySource:
        """Load the recordings (TRC, Motive CSV, C3D) and replay them."""
        return cls([load_recording(p) for p in paths], config, **kwargs)  # type: ignore[arg-type]

    @staticmethod
    def _sides(recordings: Sequence[Recording], sides: Sequence[str] | None) -> tuple[str, ...]:
        found = tuple(sides) if sides is not None else tuple(r.side for r in recordings)
        if len(found) != len(recordings):
            raise SourceError(f"{len(recordings)} recordings but sides {found}")
        for rec, side in zip(recordings, found, strict=True):
            if side not in SIDES:
                raise SourceError(
                    f"cannot tell the side of {rec.path or 'a recording'} (got {side!r}): put "
                    "'left' or 'right' in its file name or pass sides"
                )
        return found  # type: ignore[return-value]

    def _offset(self, first: np.ndarray, second: np.ndarray) -> np.ndarray:
        a, b = np.nanmean(first, axis=(0, 1)), np.nanmean(second, axis=(0, 1))
        gap = b - a
        dist = float(np.linalg.norm(gap))
        want = self.config.hand_separation_mm
        if dist >= want:
            return np.zeros(3)
        direction = gap / dist if dist > 1e-6 else np.array([1.0, 0.0, 0.0])
        return direction * (want - dist)

    def __len__(self) -> int:
        """Frames in one pass (without looping)."""
        return self.n_frames

    def __iter__(self) -> Iterator[SourceFrame]:
        cfg = self.config
        rng = np.random.default_rng(cfg.seed)
        n_markers = len(self.markerset)
        # remaining frames of the burst hiding marker m of hand h
        hidden = np.zeros((len(self.hands), n_markers), dtype=np.int64)
        p_burst = cfg.occlusion_rate_hz / self.rate_hz if cfg.occlusion_bursts else 0.0
        period_ns = 1e9 / self.rate_hz
        lasting = (_LastingGhosts(cfg.ghosts, cfg.ghost_life_frames, self.hands)
                   if cfg.ghosts and cfg.ghost_life_frames > 1 else None)
        count = 0
        while True:
            for f in range(self.n_frames):
                pts, labels, hand = [], [], []
                for h, frames in enumerate(self.hands):
                    present = self._present[h][f]
                    if p_burst and rng.random() < p_burst:
                        free = np.flatnonzero(present & (hidden[h] == 0))
                        if len(free):
                            lo, hi = cfg.burst_frames
                            hidden[h, rng.choice(free)] = rng.integers(lo, hi + 1)
                    idx = np.flatnonzero(present & (hidden[h] == 0) if p_burst else present)
                    pts.append(frames[f, idx])
                    labels.append(idx)
                    hand.append(np.full(len(idx), h))
                hidden[hidden > 0] -= 1
                extra = lasting.points(f, pts, labels, hand, rng) if lasting else None
                yield self._frame(pts, labels, hand, count, int(round(count * period_ns)), rng,
                                  extra)
                count += 1
            if not cfg.loop or self.n_frames == 0:
                return

    def _frame(
        self,
        pts: list[np.ndarray],
        labels: list[np.ndarray],
        hand: list[np.ndarray],
        number: int,
        stamp_ns: int,
        rng: np.random.Generator,
        extra: np.ndarray | None = None,
    ) -> SourceFrame:
        """One frame of the hands' points plus ghosts: `extra` (G, 3) mm, or new ones."""
        points = np.concatenate(pts)
        g = self.config.ghosts
        if g:
            if extra is None:
                extra = _new_ghosts(points, g, rng)
            points = np.concatenate([points, extra])
            labels.append(np.full(len(extra), -1))
            hand.append(np.full(len(extra), -1))
        truth = np.concatenate(labels).astype(np.int64)
        which = np.concatenate(hand).astype(np.int64)
        if self.config.shuffle:
            order = rng.permutation(len(points))
            points, truth, which = points[order], truth[order], which[order]
        return SourceFrame(points, number, stamp_ns, truth, which)

    def close(self) -> None:
        """Nothing to release."""


def _new_ghosts(points: np.ndarray, g: int, rng: np.random.Generator) -> np.ndarray:
    """``bridge.labeling.corruption.ghosts`` (imported here: bridge.labeling's package imports
    ONNX Runtime, about 1 s).
    """
    from ..labeling.corruption import ghosts

    return ghosts(points, g, rng)


class _LastingGhosts:
    """Ghosts that live a uniform 1-`life` frames each (see the module docstring): the first
    half (rounded up) near a marker, the others at a place in the hands' bounding box grown by
    20 mm, as ``corruption.ghosts`` draws them. Positions in mm.
    """

    def __init__(self, g: int, life: int, hands: list[np.ndarray]) -> None:
        from ..labeling.corruption import GHOST_NEAR_MM

        self.near_mm = GHOST_NEAR_MM
        self.n_near = (g + 1) // 2
        self.life = life
        self.hands = hands  # (F, M, 3) mm per hand, the recordings' positions
        self.left = np.zeros(g, dtype=np.int64)  # frames each ghost has left
        self.anchor = np.zeros((g, 2), dtype=np.int64)  # near ghosts: (hand, marker)
        self.offset = np.zeros((g, 3))  # near: from its marker; far: the place itself

    def points(self, f: int, pts: list[np.ndarray], labels: list[np.ndarray],
               hand: list[np.ndarray], rng: np.random.Generator) -> np.ndarray:
        """(G, 3) mm: the ghosts of recording frame f, given the frame's visible points of
        every hand (`pts`) with their marker (`labels`) and hand (`hand`) indices.
        """
        seen = np.concatenate(pts)
        if not len(seen):  # nothing to reflect, nothing to place ghosts around
            return np.empty((0, 3))
        marker, which = np.concatenate(labels), np.concatenate(hand)
        out = np.empty((len(self.left), 3))
        for k in range(len(self.left)):
            if k < self.n_near and self.left[k] > 0:
                h, m = self.anchor[k]
                if not np.isfinite(self.hands[h][f, m]).all():
                    self.left[k] = 0  # its marker is not in the recording here
            if self.left[k] <= 0:
                self._draw(k, seen, marker, which, rng)
            if k < self.n_near:
                h, m = self.anchor[k]
                out[k] = self.hands[h][f, m] + self.offset[k]
            else:
                out[k] = self.offset[k]
            self.left[k] -= 1
        return out

    def _draw(self, k: int, seen: np.ndarray, marker: np.ndarray, which: np.ndarray,
              rng: np.random.Generator) -> None:
        self.left[k] = rng.integers(1, self.life + 1)
        if k < self.n_near:
            i = rng.integers(len(seen))
            direction = rng.normal(size=3)
            self.anchor[k] = which[i], marker[i]
            self.offset[k] = direction / np.linalg.norm(direction) * rng.uniform(*self.near_mm)
        else:
            self.offset[k] = rng.uniform(seen.min(axis=0) - 20.0, seen.max(axis=0) + 20.0)
