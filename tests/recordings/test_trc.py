"""TRC: the han2018 fixture loads; bad input raises RecordingError with file:line."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from bridge.errors import RecordingError
from bridge.markerset import default_markerset
from bridge.recordings import load_recording
from bridge.recordings.trc import read_trc


def test_fixture(han_right: Path) -> None:
    rec = read_trc(han_right)
    assert rec.frames.shape == (8, 19, 3) and rec.rate_hz == 120.0 and rec.side == "right"
    assert tuple(rec.labels) == default_markerset().names
    assert np.isfinite(rec.frames).all()
    assert rec.frames[0, 0, 0] == pytest.approx(151.182)


def _edited(tmp_path: Path, src: Path, edit) -> Path:
    lines = src.read_text().splitlines(keepends=True)
    out = tmp_path / "t.trc"
    out.write_text("".join(edit(lines)))
    return out


def _cut_last_row(ls: list[str]) -> list[str]:
    return ls[:-1] + [ls[-1][: len(ls[-1]) // 2]]


def _bad_number(ls: list[str]) -> list[str]:
    cells = ls[7].split("\t")
    cells[5] = "1.2e"
    return ls[:7] + ["\t".join(cells)] + ls[8:]


def _units(unit: str):
    return lambda ls: ls[:2] + [ls[2].replace("\tmm\t", f"\t{unit}\t")] + ls[3:]


@pytest.mark.parametrize(
    "edit,match",
    [
        (_cut_last_row, r"t\.trc:13: \d+ coordinates, expected 57 \(truncated"),
        (_bad_number, r"t\.trc:8: could not convert string to float: '1\.2e'"),
        (_units("inch"), "unknown length unit 'inch'"),
        (lambda ls: ls[:2] + [ls[2].replace("120\t120", "0\t0", 1)] + ls[3:], "positive frame"),
        (lambda ls: ls[:2] + [ls[2].replace("120\t120", "x\tx", 1)] + ls[3:], "DataRate"),
        (lambda ls: ls[:5], "no frames"),
        (lambda ls: ls[1:], "not a TRC file"),
        (lambda ls: ls[:3] + ["Frame#\tTime\n"] + ls[4:], "no marker names"),
        (lambda ls: ls[:3] + [ls[3].replace("ThumbMCP", "ThumbCMC")] + ls[4:], "repeat"),
    ],
)
def test_bad_input(tmp_path: Path, han_right: Path, edit, match: str) -> None:
    with pytest.raises(RecordingError, match=match):
        read_trc(_edited(tmp_path, han_right, edit))


def test_units_are_converted_to_mm(tmp_path: Path, han_right: Path) -> None:
    rec = read_trc(_edited(tmp_path, han_right, _units("cm")))
    np.testing.assert_allclose(rec.frames, read_trc(han_right).frames * 10)


def test_missing_file_and_unknown_suffix(tmp_path: Path) -> None:
    with pytest.raises(RecordingError, match="nope.trc"):
        read_trc(tmp_path / "nope.trc")
    with pytest.raises(RecordingError, match="unknown recording format '.bvh'"):
        load_recording(tmp_path / "x.bvh")


def test_written_trc_reads_back_with_its_gaps(tmp_path: Path, han_right: Path) -> None:
    from bridge.recordings import write_trc

    rec = read_trc(han_right)
    frames = rec.frames.copy()
    frames[2, 5] = np.nan  # a hidden marker: empty cells
    path = tmp_path / "out_right.trc"
    write_trc(path, frames, rec.names, 240.0)
    back = read_trc(path)
    assert back.rate_hz == 240.0 and back.names == rec.names and back.side == "right"
    np.testing.assert_allclose(back.frames, frames, atol=1e-4)  # NaN where NaN
    assert "\t\t\t" in path.read_text().splitlines()[7]  # frame 2's empty cells


def test_write_trc_refuses_frames_that_do_not_fit_the_names(tmp_path: Path) -> None:
    from bridge.recordings import write_trc

    with pytest.raises(RecordingError, match=r"shape \(F, 2, 3\)"):
        write_trc(tmp_path / "x.trc", np.zeros((4, 3, 3)), ["A", "B"], 120.0)
    with pytest.raises(RecordingError, match="rate must be positive"):
        write_trc(tmp_path / "x.trc", np.zeros((4, 2, 3)), ["A", "B"], 0.0)
