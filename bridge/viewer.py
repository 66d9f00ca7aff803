"""A 3D view of hand poses with matplotlib (the ``plots`` extra; never imported by the bridge).

Draws each hand of a ``PoseFrame`` as its 26 OpenXR joints joined by bones (left hand blue,
right hand red) and its labeled markers as dots. Positions are the pose wire's: metres in the
tracker's right-handed world frame, drawn as they are (matplotlib's axes are right-handed
too). ``HandView`` updates one figure in place (the demo's ``--view``); ``save_png`` draws one
frame into a file (the demo's ``--view-png``; works headless).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .wire.convert import PoseFrame

_FINGER_BASES = (6, 11, 16, 21)  # INDEX, MIDDLE, RING, LITTLE metacarpal joints
BONES: tuple[tuple[int, int], ...] = (
    (1, 2), (2, 3), (3, 4), (4, 5),  # wrist to the thumb's tip
    *((a, b) for base in _FINGER_BASES
      for a, b in ((1, base), (base, base + 1), (base + 1, base + 2), (base + 2, base + 3),
                   (base + 3, base + 4))),
)
"""(parent, child) joint indices in ``bridge.ik.OPENXR_JOINT_NAMES`` order: 24 bones."""
COLOURS = {"left": "tab:blue", "right": "tab:red"}


def bone_segments(positions_m: np.ndarray) -> np.ndarray:
    """(24, 2, 3) m: the two ends of every bone for joint positions (26, 3) m."""
    p = np.asarray(positions_m, dtype=np.float64)
    return np.stack([p[[a for a, _ in BONES]], p[[b for _, b in BONES]]], axis=1)


class HandView:
    """One 3D axes showing the latest PoseFrame; ``draw`` replaces what the last one showed."""

    def __init__(self, ax: Any | None = None, span_m: float = 0.5) -> None:
        import matplotlib.pyplot as plt

        if ax is None:
            ax = plt.figure(figsize=(6, 6)).add_subplot(projection="3d")
        self.ax, self.span_m = ax, span_m
        self._artists: list[Any] = []
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_zlabel("z (m)")

    def draw(self, frame: PoseFrame) -> int:
        """Show frame's hands; returns how many hands had a pose to draw."""
        for artist in self._artists:
            artist.remove()
        self._artists = []
        drawn, centres = 0, []
        for hand in frame.hands:
            if hand.openxr_positions_m.size == 0:
                continue
            colour = COLOURS.get(hand.side, "k")
            for (x0, y0, z0), (x1, y1, z1) in bone_segments(hand.openxr_positions_m):
                self._artists += self.ax.plot([x0, x1], [y0, y1], [z0, z1], color=colour, lw=2)
            seen = hand.marker_positions_m[hand.marker_valid]
            if len(seen):
                self._artists.append(self.ax.scatter(*seen.T, color=colour, s=8, alpha=0.6))
            centres.append(hand.openxr_positions_m[1])  # the wrist
            drawn += 1
        if centres:
            self._frame_around(np.mean(centres, axis=0))
        self.ax.set_title(f"frame {frame.frame_number}: " + ", ".join(
            f"{h.side} {h.state}" for h in frame.hands))
        return drawn

    def _frame_around(self, centre_m: np.ndarray) -> None:
        half = self.span_m / 2
        for axis, c in zip("xyz", centre_m):
            getattr(self.ax, f"set_{axis}lim")(c - half, c + half)


def save_png(frame: PoseFrame, path: str | Path) -> Path:
    """Draw one frame into a PNG file (no display needed: without one matplotlib uses Agg)."""
    import matplotlib.pyplot as plt

    view = HandView()
    view.draw(frame)
    path = Path(path)
    view.ax.figure.savefig(path, dpi=100)
    plt.close(view.ax.figure)
    return path
