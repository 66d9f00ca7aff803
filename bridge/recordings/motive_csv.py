"""OptiTrack Motive CSV export reader (export format 1.2x).

Layout::

    Format Version,1.23,Take Name,...,Export Frame Rate,120.000000,...,Length Units,Millimeters,...
    (blank row)
    ,Type,Rigid Body,...,Marker,Marker,Marker,...
    ,Name,Hand,...,Hand:00_ThumbCMC,Hand:00_ThumbCMC,Hand:00_ThumbCMC,...
    ,ID,1,...,2,2,2,...
    (optional ,Parent,... row)
    ,,Rotation,...,Position,Position,Position,Marker Quality,...
    Frame,Time (Seconds),X,Y,Z,W,...,X,Y,Z,,...
    0,0.000000,...

Only ``Marker`` columns of kind ``Position`` with axes X, Y, Z are read; rigid bodies, rigid-body
and bone markers, ``Unlabeled ...`` markers (unless asked for: a capture to label, ``handbridge
label``) and quality/error columns are skipped. Empty cells
mean an occluded marker (NaN). ``Length Units`` Millimeters / Centimeters / Meters are converted
to mm; the rate is ``Export Frame Rate`` (else ``Capture Frame Rate``). The label rows may start
in the first or the second column (Motive versions differ). Errors name ``file:line``.
"""

from __future__ import annotations

import csv
import logging
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import RecordingError
from .recording import Recording

log = logging.getLogger(__name__)

UNIT_TO_MM = {"millimeters": 1.0, "centimeters": 10.0, "meters": 1000.0}
_HEADER_LABELS = ("type", "name", "id", "parent")


def _metadata(row: list[str], path: Path) -> dict[str, str]:
    if not row or row[0].strip() != "Format Version":
        raise RecordingError(f"{path}:1: not a Motive CSV export (no 'Format Version' first)")
    return {row[i].strip(): row[i + 1].strip() for i in range(0, len(row) - 1, 2)}


def _label(row: list[str]) -> tuple[str, int]:
    """The row's label (``Type``, ``Name``, ...) and the column it sits in ('' if none)."""
    for col in (0, 1):
        if col < len(row) and row[col].strip():
            return row[col].strip(), col
    return "", -1


def _read_header(rows: Any, path: Path) -> tuple[dict[str, list[str]], list[str], list[str], int]:
    """Header rows by label, the kind row (Position/Rotation), the axis row, its line number."""
    labeled: dict[str, list[str]] = {}
    previous: list[str] = []
    for row in rows:
        if not any(c.strip() for c in row):
            continue
        label, _ = _label(row)
        if label == "Frame":
            return labeled, previous, row, rows.line_num
        if label.lower() in _HEADER_LABELS:
            labeled[label.lower()] = row
        previous = row
    raise RecordingError(f"{path}: no 'Frame,Time ...' header row (truncated file?)")


def _marker_columns(
    labeled: dict[str, list[str]], kinds: list[str], axes: list[str], path: Path, line: int,
    unlabeled: bool = False,
) -> tuple[list[str], list[list[int]]]:
    for need in ("type", "name"):
        if need not in labeled:
            raise RecordingError(f"{path}: no '{need.title()}' header row")
    types, names = labeled["type"], labeled["name"]
    columns: dict[str, dict[str, int]] = {}
    skipped = set()
    for c, axis in enumerate(axes):
        axis = axis.strip().upper()
        kind = kinds[c].strip() if c < len(kinds) else ""
        typ = types[c].strip() if c < len(types) else ""
        name = names[c].strip() if c < len(names) else ""
        if typ != "Marker" or kind != "Position" or axis not in ("X", "Y", "Z"):
            continue
        if name.lower().startswith("unlabeled") and not unlabeled:
            skipped.add(name)
            continue
        xyz = columns.setdefault(name, {})
        if axis in xyz:
            raise RecordingError(f"{path}:{line}: marker {name!r} has two {axis} columns")
        xyz[axis] = c
    if skipped:
        log.debug("%s: skipped %d unlabeled markers", path, len(skipped))
    if not columns:
        raise RecordingError(f"{path}: no {'' if unlabeled else 'labeled '}Marker position "
                             "columns")
    for name, xyz in columns.items():
        if set(xyz) != {"X", "Y", "Z"}:
            raise RecordingError(
                f"{path}:{line}: marker {name!r} lacks {sorted({'X', 'Y', 'Z'} - set(xyz))}"
            )
    marker_names = list(columns)
    return marker_names, [[columns[n][a] for a in "XYZ"] for n in marker_names]


def read_motive_csv(path: str | Path, unlabeled: bool = False) -> Recording:
    """Read a Motive CSV export into a Recording (mm, NaN for occluded markers); unlabeled:
    keep the ``Unlabeled ...`` markers too.
    """
    path = Path(path)
    try:
        f = path.open(newline="", encoding="utf-8-sig")
    except OSError as exc:
        raise RecordingError(f"{path}: {exc.strerror}") from None
    with f:
        rows = csv.reader(f)
        try:
            meta = _metadata(next(rows, []), path)
            unit_name = meta.get("Length Units", "Millimeters")
            if unit_name.lower() not in UNIT_TO_MM:
                raise RecordingError(
                    f"{path}:1: unknown length unit {unit_name!r}; known: Millimeters, "
                    "Centimeters, Meters"
                )
            rate_text = meta.get("Export Frame Rate") or meta.get("Capture Frame Rate") or ""
            try:
                rate = float(rate_text)
            except ValueError:
                raise RecordingError(f"{path}:1: unreadable frame rate {rate_text!r}") from None
            if not (np.isfinite(rate) and rate > 0):
                raise RecordingError(f"{path}:1: frame rate must be positive, got {rate_text!r}")
            labeled, kinds, axes, line = _read_header(rows, path)
            names, cols = _marker_columns(labeled, kinds, axes, path, line, unlabeled)
            flat = [c for xyz in cols for c in xyz]
            need = max(flat) + 1
            frames = []
            for row in rows:
                if not any(c.strip() for c in row):
                    continue
                if len(row) < need:
                    raise RecordingError(
                        f"{path}:{rows.line_num}: {len(row)} cells, expected at least {need} "
                        "(truncated file?)"
                    )
                try:
                    frames.append([float(row[c]) if row[c].strip() else np.nan for c in flat])
                except ValueError as exc:
                    raise RecordingError(f"{path}:{rows.line_num}: {exc}") from None
        except csv.Error as exc:
            raise RecordingError(f"{path}:{rows.line_num}: {exc}") from None
        except UnicodeDecodeError as exc:
            raise RecordingError(f"{path}: not a text file ({exc.reason})") from None
    if not frames:
        raise RecordingError(f"{path}: no frames")
    data = np.asarray(frames, dtype=np.float64).reshape(len(frames), len(names), 3)
    return Recording(
        frames=data * UNIT_TO_MM[unit_name.lower()], names=names, rate_hz=rate, path=path
    )
