"""Marker recordings: TRC, OptiTrack Motive CSV and C3D, behind one entry, load_recording."""

from __future__ import annotations

from pathlib import Path

from ..errors import RecordingError
from .recording import Recording, marker_label, side_from_name
from .trc import read_trc, write_trc

SUFFIXES = (".trc", ".csv", ".c3d")


def load_recording(path: str | Path, unlabeled: bool = False) -> Recording:
    """Read a recording by its suffix (.trc, .csv Motive export, .c3d); frames in mm.
    unlabeled: keep a Motive export's ``Unlabeled ...`` markers (TRC and C3D keep every point).
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".trc":
        return read_trc(path)
    if suffix == ".csv":
        from .motive_csv import read_motive_csv

        return read_motive_csv(path, unlabeled)
    if suffix == ".c3d":
        from .c3d import read_c3d

        return read_c3d(path)
    raise RecordingError(f"{path}: unknown recording format {suffix!r}; known: {SUFFIXES}")


def find_recordings(paths: list[str | Path]) -> list[Path]:
    """Files among paths, folders searched recursively for .trc/.csv/.c3d, sorted."""
    found: list[Path] = []
    for p in map(Path, paths):
        if p.is_dir():
            found += sorted(f for f in p.rglob("*") if f.suffix.lower() in SUFFIXES)
        elif p.exists():
            found.append(p)
        else:
            raise RecordingError(f"{p}: no such file or folder")
    return found


__all__ = [
    "Recording",
    "find_recordings",
    "load_recording",
    "marker_label",
    "read_trc",
    "side_from_name",
    "write_trc",
]
