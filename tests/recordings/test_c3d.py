"""C3D via ezc3d: POINT data to mm, missing markers, truncated files, the missing extra."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from bridge.errors import MissingMarkers, RecordingError
from bridge.markerset import default_markerset
from bridge.recordings import load_recording
from bridge.recordings.c3d import read_c3d

pytest.importorskip("ezc3d")
NAMES = list(default_markerset().names)


@pytest.fixture(scope="module")
def truth(han_right: Path) -> np.ndarray:
    frames = load_recording(han_right).in_markerset(default_markerset()).copy()
    frames[1, 0] = np.nan
    frames[4:7, 10] = np.nan
    return frames


@pytest.mark.parametrize("unit", ["mm", "cm", "m"])
def test_round_trip(tmp_path: Path, c3d_writer, truth: np.ndarray, unit: str) -> None:
    rec = load_recording(c3d_writer(tmp_path / "t.c3d", truth, NAMES, unit=unit, rate=100.0))
    assert rec.rate_hz == 100.0 and rec.names == NAMES
    got = rec.in_markerset(default_markerset())
    np.testing.assert_array_equal(np.isnan(got), np.isnan(truth))
    np.testing.assert_allclose(got, truth, rtol=1e-5, atol=1e-3)  # float32 in the file


def test_zeros_are_missing(tmp_path: Path, c3d_writer, truth: np.ndarray) -> None:
    frames = truth.copy()
    frames[0, 3] = 0.0
    rec = read_c3d(c3d_writer(tmp_path / "t.c3d", frames, NAMES))
    assert np.isnan(rec.frames[0, 3]).all() and not np.isnan(rec.frames[0, 4]).any()


def test_prefixed_names_and_missing_markers(tmp_path: Path, c3d_writer, truth) -> None:
    names = [f"RHand:{n}" for n in NAMES[:-2]] + ["RHand:Wrist"]
    rec = read_c3d(c3d_writer(tmp_path / "right.c3d", truth[:, :-1], names))
    assert rec.unknown_markers(default_markerset()) == ["RHand:Wrist"]
    assert rec.side == "right"
    with pytest.raises(MissingMarkers, match="BackHand2, BackHand3"):
        rec.in_markerset(default_markerset())


@pytest.mark.parametrize("keep,match", [(700, "parameter section"), (1000, "parameter section"),
                                        (100, "not a C3D file")])  # fmt: skip
def test_truncated_header_or_parameters(tmp_path: Path, c3d_writer, truth, keep, match) -> None:
    path = c3d_writer(tmp_path / "t.c3d", truth, NAMES)
    path.write_bytes(path.read_bytes()[:keep])  # ezc3d alone would hang at 1000 bytes
    with pytest.raises(RecordingError, match=match):
        read_c3d(path)


def test_truncated_data(tmp_path: Path, c3d_writer, truth) -> None:
    path = c3d_writer(tmp_path / "t.c3d", truth, NAMES)
    data = path.read_bytes()
    start = (data[16] - 1) * 512  # header word 9: first block of the POINT data
    path.write_bytes(data[: start + int(7.5 * 19 * 16)])  # 16 bytes per float point
    with pytest.raises(RecordingError, match=r"7 frames of data, the header declares 8"):
        read_c3d(path)


def test_not_a_c3d_file(tmp_path: Path) -> None:
    (tmp_path / "x.c3d").write_text("hello, not a c3d file" * 40)
    with pytest.raises(RecordingError, match="not a C3D file"):
        read_c3d(tmp_path / "x.c3d")
    with pytest.raises(RecordingError, match="no such file"):
        read_c3d(tmp_path / "nope.c3d")


def test_unknown_unit(tmp_path: Path, c3d_writer, truth) -> None:
    import ezc3d

    path = c3d_writer(tmp_path / "t.c3d", truth, NAMES)
    c3d = ezc3d.c3d(str(path))
    c3d["parameters"]["POINT"]["UNITS"]["value"] = ["furlong"]
    c3d.write(str(path))
    with pytest.raises(RecordingError, match="unknown POINT:UNITS 'furlong'"):
        read_c3d(path)


def test_missing_extra_gives_a_clear_error(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "ezc3d", None)  # import ezc3d now raises ImportError
    with pytest.raises(RecordingError, match=r"pip install 'handbridge\[c3d\]'"):
        read_c3d(tmp_path / "t.c3d")
