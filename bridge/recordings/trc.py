"""TRC reader and writer (the text format of Motion Analysis / OpenSim, as released with han2018).

Layout: a ``PathFileType`` line, a header-name line, a header-value line (DataRate, Units,
...), a line ``Frame# Time Name1 (tab tab) Name2 ...``, a line ``X1 Y1 Z1 ...``, then one row per
frame. Empty cells mean a missing marker. Units ``mm``, ``cm`` or ``m`` are converted to mm.

Bad input raises RecordingError naming ``file:line``: a missing file, no PathFileType header,
no marker names, an unknown unit, no positive DataRate, a row with fewer coordinates than
markers (a truncated file), a cell that is not a number, no frames. ``NumFrames`` is not
checked (han2018 files often declare more frames than they hold).

``write_trc`` writes the same layout (mm, tab-separated, NaN as empty cells), which
``read_trc`` reads back.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import RecordingError
from .recording import Recording

UNIT_TO_MM = {"mm": 1.0, "cm": 10.0, "m": 1000.0}


def _header(lines: list[str], path: Path) -> tuple[dict[str, str], list[str]]:
    if len(lines) < 5 or not lines[0].startswith("PathFileType"):
        raise RecordingError(f"{path}: not a TRC file (no PathFileType header)")
    keys, values = lines[1].rstrip("\r\n").split("\t"), lines[2].rstrip("\r\n").split("\t")
    header = dict(zip((k.strip() for k in keys), (v.strip() for v in values), strict=False))
    cells = lines[3].rstrip("\r\n").split("\t")[2:]
    names = [c.strip() for c in cells[::3] if c.strip()]
    if not names:
        raise RecordingError(f"{path}: no marker names in the TRC header")
    return header, names


def read_trc(path: str | Path) -> Recording:
    """Read a TRC file into a Recording (mm, NaN for missing)."""
    path = Path(path)
    try:
        lines = path.read_text(errors="replace").splitlines()
    except OSError as exc:
        raise RecordingError(f"{path}: {exc.strerror or exc}") from None
    header, names = _header(lines, path)
    unit = header.get("Units", "mm").lower()
    if unit not in UNIT_TO_MM:
        raise RecordingError(f"{path}: unknown length unit {unit!r}; known: {list(UNIT_TO_MM)}")
    try:
        rate = float(header.get("DataRate") or header.get("CameraRate") or "nan")
    except ValueError:
        raise RecordingError(f"{path}: unreadable DataRate {header.get('DataRate')!r}") from None
    m = len(names)
    rows = []
    for lineno, line in enumerate(lines[5:], start=6):
        if not line.strip():
            continue
        cells = line.rstrip("\r\n").split("\t")[2 : 2 + 3 * m]
        if len(cells) < 3 * m:
            raise RecordingError(
                f"{path}:{lineno}: {len(cells)} coordinates, expected {3 * m} (truncated file?)"
            )
        try:
            rows.append([float(c) if c.strip() else np.nan for c in cells])
        except ValueError as exc:
            raise RecordingError(f"{path}:{lineno}: {exc}") from None
    if not rows:
        raise RecordingError(f"{path}: no frames")
    frames = np.asarray(rows, dtype=np.float64).reshape(len(rows), m, 3) * UNIT_TO_MM[unit]
    if not (np.isfinite(rate) and rate > 0):
        raise RecordingError(f"{path}: no positive frame rate in the header (DataRate)")
    return Recording(frames=frames, names=names, rate_hz=rate, path=path)


def trc_header(file_name: str, names: list[str] | tuple[str, ...], rate_hz: float,
               n_frames: int) -> str:
    """The five header lines of a TRC file (mm) of these marker names, with a newline each."""
    if not (np.isfinite(rate_hz) and rate_hz > 0):
        raise RecordingError(f"frame rate must be positive, got {rate_hz}")
    rate, m = f"{rate_hz:.10g}", len(names)
    lines = [f"PathFileType\t4\t(X/Y/Z)\t{file_name}",
             "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\t"
             "OrigDataStartFrame\tOrigNumFrames",
             f"{rate}\t{rate}\t{n_frames}\t{m}\tmm\t{rate}\t1\t{n_frames}",
             "Frame#\tTime\t" + "\t\t\t".join(names),
             "\t\t" + "\t".join(f"X{i + 1}\tY{i + 1}\tZ{i + 1}" for i in range(m))]
    return "\n".join(lines) + "\n"


def trc_row(frame: int, frame_mm: np.ndarray, rate_hz: float) -> str:
    """One TRC data line (with its newline): frame number, time frame / rate_hz (s), and the
    (M, 3) positions in mm, NaN as empty cells.
    """
    cells = ["" if v != v else f"{v:.4f}" for v in np.asarray(frame_mm, float).ravel().tolist()]
    return f"{frame}\t{frame / rate_hz:.6f}\t" + "\t".join(cells) + "\n"


def write_trc(path: str | Path, frames_mm: np.ndarray, names: list[str] | tuple[str, ...],
              rate_hz: float) -> None:
    """Write frames (F, M, 3) in mm (NaN: a missing marker, an empty cell) as a TRC file with
    the M marker names, frames numbered from 0 at rate_hz (``Time`` = frame / rate_hz, s).
    """
    path = Path(path)
    x = np.asarray(frames_mm, dtype=np.float64)
    if x.ndim != 3 or x.shape[1:] != (len(names), 3):
        raise RecordingError(f"frames must have shape (F, {len(names)}, 3), got {x.shape}")
    text = trc_header(path.name, names, rate_hz, len(x))
    path.write_text(text + "".join(trc_row(f, frame, rate_hz) for f, frame in enumerate(x)))
