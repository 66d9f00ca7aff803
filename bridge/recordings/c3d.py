"""C3D reader via ezc3d (the ``c3d`` extra, imported only when a .c3d file is read).

POINT data only (analogs are ignored). Length unit from ``POINT:UNITS`` (mm, cm or m; missing
means mm, the C3D default), rate from ``POINT:RATE``, names from ``POINT:LABELS`` (and
``LABELS2``... past 255 points). A point with a negative residual (ezc3d gives NaN) or exactly
(0, 0, 0) is missing (NaN).

ezc3d can hang forever on a file cut inside its parameter section and silently returns fewer
frames for a file cut inside its data, so the header and the parameter section are checked
before ezc3d sees the file, and the frame count afterwards: such files raise RecordingError.
"""

from __future__ import annotations

import struct
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import RecordingError
from .recording import Recording

UNIT_TO_MM = {"mm": 1.0, "cm": 10.0, "m": 1000.0}
_BLOCK = 512
_PROCESSORS = {84: "<", 85: "<", 86: ">"}  # Intel, DEC (little-endian words), MIPS


def _check_layout(path: Path) -> int:
    """Check the header and parameter section are complete; the header's frame count."""
    size = path.stat().st_size
    with path.open("rb") as f:
        head = f.read(_BLOCK)
        if len(head) < _BLOCK or head[1] != 0x50:
            raise RecordingError(f"{path}: not a C3D file (no 0x50 key in the header)")
        param_start = head[0]
        f.seek((param_start - 1) * _BLOCK)
        param_head = f.read(4)
    if param_start < 2 or len(param_head) < 4:
        raise RecordingError(f"{path}: C3D parameter section missing (truncated file?)")
    n_blocks, processor = param_head[2], param_head[3]
    if processor not in _PROCESSORS:
        raise RecordingError(f"{path}: unknown C3D processor type {processor}")
    if size < (param_start - 1 + n_blocks) * _BLOCK:
        raise RecordingError(
            f"{path}: {size} bytes, the C3D parameter section alone needs "
            f"{(param_start - 1 + n_blocks) * _BLOCK} (truncated file?)"
        )
    first, last = struct.unpack(_PROCESSORS[processor] + "HH", head[6:10])
    return max(0, last - first + 1)


def _param(c3d: Any, group: str, name: str, default: Any = None) -> Any:
    try:
        return c3d["parameters"][group][name]["value"]
    except KeyError:
        return default


def _labels(c3d: Any, n_points: int) -> list[str]:
    labels = [str(s).strip() for s in _param(c3d, "POINT", "LABELS", [])]
    k = 2
    while len(labels) < n_points and _param(c3d, "POINT", f"LABELS{k}") is not None:
        labels += [str(s).strip() for s in _param(c3d, "POINT", f"LABELS{k}")]
        k += 1
    labels = labels[:n_points]
    return labels + [f"Point{i + 1}" for i in range(len(labels), n_points)]


def read_c3d(path: str | Path) -> Recording:
    """Read the POINT data of a C3D file into a Recording (mm, NaN for missing)."""
    path = Path(path)
    try:
        import ezc3d
    except ImportError:
        raise RecordingError(
            f"{path}: reading C3D needs ezc3d: pip install 'handbridge[c3d]'"
        ) from None
    if not path.is_file():
        raise RecordingError(f"{path}: no such file")
    header_frames = _check_layout(path)
    try:
        c3d = ezc3d.c3d(str(path))
    except (OSError, RuntimeError, ValueError) as exc:
        raise RecordingError(f"{path}: unreadable C3D ({exc})") from None
    points = np.asarray(c3d["data"]["points"], dtype=np.float64)  # (4, M, F)
    n_frames = points.shape[2] if points.ndim == 3 else 0
    frames_param = _param(c3d, "POINT", "FRAMES", [])
    # the header's 16-bit frame numbers overflow on long takes; POINT:FRAMES may then be larger
    declared = max([header_frames] + [int(v) for v in frames_param[:1]])
    if n_frames < declared:
        raise RecordingError(
            f"{path}: {n_frames} frames of data, the header declares {declared} (truncated file?)"
        )
    if n_frames == 0 or points.shape[1] == 0:
        raise RecordingError(f"{path}: no POINT data")
    units = _param(c3d, "POINT", "UNITS", ["mm"]) or ["mm"]
    unit = str(units[0]).strip().lower()
    if unit not in UNIT_TO_MM:
        raise RecordingError(f"{path}: unknown POINT:UNITS {unit!r}; known: {list(UNIT_TO_MM)}")
    rate = _param(c3d, "POINT", "RATE", [])
    if not len(rate) or not float(rate[0]) > 0:
        raise RecordingError(f"{path}: no positive POINT:RATE")
    frames = points[:3].transpose(2, 1, 0) * UNIT_TO_MM[unit]  # (F, M, 3)
    frames[(frames == 0).all(axis=2)] = np.nan
    names = _labels(c3d, frames.shape[1])
    return Recording(frames=frames, names=names, rate_hz=float(rate[0]), path=path)
