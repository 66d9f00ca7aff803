"""``handbridge label``: recordings labeled offline by the bridge's pipeline, written back."""

from __future__ import annotations

import csv
import json
import logging
from pathlib import Path

import numpy as np
import pytest

from bridge.cli import main
from bridge.label_recording import CaptureFrames, open_input, pose_columns
from bridge.recordings import load_recording, write_trc
from bridge.sources.replay import ReplaySource
from tests.conftest import demo_path

CALIBRATIONS = ["--calibration-left", str(demo_path("left")).replace(".trc",
                                                                       "_ik_calibration.json"),
                "--calibration-right", str(demo_path("right")).replace(".trc",
                                                                         "_ik_calibration.json")]


def _rows(path: Path) -> list[list[str]]:
    with path.open(newline="") as fh:
        return list(csv.reader(fh))


def test_labeled_hands_are_scored_and_written_back(tmp_path, markerset, demo_frames, capsys):
    out = tmp_path / "out"
    rc = main(["label", str(demo_path("left")), str(demo_path("right")), "--out", str(out),
               *CALIBRATIONS])
    assert rc == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["frames"] == 300 and summary["sides"] == ["left", "right"]
    assert summary["frames_scored"] == 300 and summary["frames_right"] >= 0.99
    assert "% of frames fully right" in capsys.readouterr().out
    for side in ("left", "right"):
        want = demo_frames[side]
        got = load_recording(out / f"labeled_{side}.trc")
        assert got.side == side and got.rate_hz == 120.0
        got = got.in_markerset(markerset)
        labeled = np.isfinite(got).all(axis=2)
        assert labeled.mean() >= 0.99  # nearly every marker, each where the input had it
        same = np.abs(got - want).max(axis=2) < 1e-3
        assert same[labeled].mean() >= 0.995
        rows = _rows(out / f"poses_{side}.csv")
        assert rows[0] == pose_columns() and len(rows) == 301
        tracked = [r for r in rows[1:] if r[2] == "tracked"]
        assert len(tracked) >= 290 and all(len(r) == len(rows[0]) and r[-1] for r in tracked)
        quat = np.array([[float(v) for v in r[9:13]] for r in tracked])
        np.testing.assert_allclose(np.linalg.norm(quat, axis=1), 1.0, atol=1e-5)


def _capture(path: Path, demo_frames, frames: int = 120) -> tuple[np.ndarray, np.ndarray]:
    """Both demo hands as one unlabeled capture (columns shuffled, named as Motive does,
    two gaps); returns the columns' order and the frames (F, 38, 3) mm written.
    """
    x = np.concatenate([demo_frames["left"], demo_frames["right"]], axis=1)[:frames]
    order = np.random.default_rng(1).permutation(x.shape[1])
    x = x[:, order].copy()
    x[30:60, 3] = np.nan
    x[70:100, 20] = np.nan
    write_trc(path, x, [f"Unlabeled {1000 + i}" for i in range(x.shape[1])], 120.0)
    return order, x


def test_a_capture_is_labeled_from_its_points_alone(tmp_path, markerset, demo_frames):
    order, x = _capture(tmp_path / "capture.trc", demo_frames)
    source = open_input([tmp_path / "capture.trc"])
    assert isinstance(source, CaptureFrames) and source.hand_sides == ()
    frame = next(iter(source))
    assert frame.truth_labels is None and len(frame.points_mm) == 38
    out = tmp_path / "out"
    assert main(["label", str(tmp_path / "capture.trc"), "--hands", "2", "--out", str(out),
                 *CALIBRATIONS]) == 0
    assert json.loads((out / "summary.json").read_text())["frames_right"] is None
    for h, side in enumerate(("left", "right")):
        got = load_recording(out / f"labeled_{side}.trc").in_markerset(markerset)
        cols = np.flatnonzero(order // 19 == h)  # this hand's columns in the capture
        want = np.full_like(got, np.nan)
        want[:, order[cols] % 19] = x[:, cols]
        seen = np.isfinite(want).all(axis=2)
        labeled = np.isfinite(got).all(axis=2)
        assert not (labeled & ~seen).any()  # a hidden marker is never labeled
        same = np.abs(got - want).max(axis=2) < 1e-3
        assert (same & labeled).sum() >= 0.99 * seen.sum()


def test_without_ik_the_markers_come_without_poses(tmp_path):
    out = tmp_path / "out"
    assert main(["label", str(demo_path("right")), "--no-ik", "--out", str(out)]) == 0
    rows = _rows(out / "poses_right.csv")
    assert len(rows) == 301 and {r[2] for r in rows[1:]} <= {"tracked", "relabeled"}
    assert all(v == "" for r in rows[1:] for v in r[4:])
    assert not (out / "labeled_left.trc").exists()


def test_a_hand_calibrated_on_the_way_gives_the_same_files_every_run(tmp_path, caplog):
    caplog.set_level(logging.INFO, logger="bridge.auto_calibration")
    settings = tmp_path / "settings.json"
    settings.write_text(json.dumps({"auto_calibrate_frames": 30}))
    outs = [tmp_path / "a", tmp_path / "b"]
    for out in outs:
        assert main(["label", str(demo_path("right")), "--settings", str(settings),
                     "--out", str(out)]) == 0
    assert caplog.text.count("calibrated from its first 30 accepted frames") == 2
    for name in ("labeled_right.trc", "poses_right.csv"):
        assert (outs[0] / name).read_text() == (outs[1] / name).read_text()


def test_labeled_input_keeps_its_sides_and_places(tmp_path):
    source = open_input([demo_path("left"), demo_path("right")])
    assert isinstance(source, ReplaySource) and source.hand_sides == ("left", "right")
    np.testing.assert_array_equal(source.hands[1][:3], load_recording(
        demo_path("right")).frames[:3])  # not moved apart: positions as in the file
    unnamed = tmp_path / "take.trc"
    unnamed.write_text(demo_path("left").read_text())
    assert open_input([unnamed]).hand_sides == ("right",)
    assert open_input([unnamed], side="left").hand_sides == ("left",)
    assert open_input([demo_path("left")], side="right").hand_sides == ("left",)  # the name's


def test_labeled_hands_the_settings_do_not_expect_are_refused(tmp_path, capsys):
    assert main(["label", str(demo_path("left")), str(demo_path("right")), "--hands", "1",
                 "--out", str(tmp_path / "out")]) == 2
    assert "holds a left hand, the bridge expects right" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_files_of_different_lengths_are_labeled_as_long_as_the_shorter(tmp_path, demo_frames,
                                                                        markerset, caplog):
    short = tmp_path / "short_right.trc"
    write_trc(short, demo_frames["right"][:40], markerset.names, 120.0)
    assert main(["label", str(demo_path("left")), str(short), "--out", str(tmp_path / "out"),
                 *CALIBRATIONS]) == 0
    assert "the recordings have 300 and 40 frames" in caplog.text
    assert json.loads((tmp_path / "out" / "summary.json").read_text())["frames"] == 40


def test_a_frame_the_bridge_would_drop_is_skipped_and_kept_in_place(tmp_path, demo_frames,
                                                                    markerset):
    x = demo_frames["right"][:30]
    ghosts = np.full((30, 5, 3), np.nan)
    ghosts[10:13] = 500.0 + np.arange(15).reshape(5, 3)  # frames 10-12: 24 points
    write_trc(tmp_path / "capture.trc", np.concatenate([x, ghosts], axis=1),
              [f"Unlabeled {i}" for i in range(24)], 120.0)
    settings = tmp_path / "settings.json"
    settings.write_text(json.dumps({"max_points": 20}))
    out = tmp_path / "out"
    assert main(["label", str(tmp_path / "capture.trc"), "--settings", str(settings),
                 "--out", str(out), *CALIBRATIONS]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["frames"] == 30 and summary["skipped"] == 3
    assert summary["states"]["right"]["skipped"] == 3
    got = load_recording(out / "labeled_right.trc").in_markerset(markerset)
    assert len(got) == 30 and np.isnan(got[10:13]).all() and np.isfinite(got[13]).any()
    rows = _rows(out / "poses_right.csv")
    assert [r[2] for r in rows[11:14]] == ["skipped"] * 3 and rows[14][2] != "skipped"


def test_a_rejected_labeling_is_no_labeled_marker(tmp_path, markerset):
    from bridge.label_recording import _HandWriter
    from bridge.wire.convert import HandPoseOut

    def hand(state):
        m = np.arange(57, dtype=float).reshape(19, 3) * 1e-3
        return HandPoseOut(side="right", state=state, labeling_method="palmp",
                           marker_positions_m=m, marker_valid=np.ones(19, bool),
                           joint_angles_rad=np.zeros(0), wrist_position_m=np.zeros(0),
                           wrist_orientation_xyzw=np.zeros(0), openxr_positions_m=np.zeros(0),
                           openxr_orientations_xyzw=np.zeros(0))

    w = _HandWriter(tmp_path, "right", markerset, 120.0, 2)
    w.add(0, hand("relabeled"), 19)
    w.add(1, hand("implausible"), 19)
    w.close()
    got = load_recording(tmp_path / "labeled_right.trc").in_markerset(markerset)
    assert np.isfinite(got[0]).all() and np.isnan(got[1]).all()
    assert [r[2] for r in _rows(tmp_path / "poses_right.csv")[1:]] == ["relabeled",
                                                                         "implausible"]


@pytest.mark.parametrize("extra, message", [
    (2, "one or two recordings, got 3"),
    (1, "not a labeled han19 hand"),
])
def test_bad_input_is_refused_before_anything_is_written(tmp_path, demo_frames, capsys,
                                                         extra, message):
    _capture(tmp_path / "capture.trc", demo_frames, frames=10)
    paths = [str(tmp_path / "capture.trc")] + [str(demo_path("right"))] * extra
    assert main(["label", *paths, "--out", str(tmp_path / "out")]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_a_missing_file_is_a_clear_error(tmp_path, capsys):
    assert main(["label", str(tmp_path / "nope.trc"), "--out", str(tmp_path / "out")]) == 2
    assert "nope.trc" in capsys.readouterr().err


def test_two_passes_calibrate_each_hand_from_the_first(tmp_path, caplog):
    caplog.set_level(logging.INFO, logger="bridge.label_recording")
    out = tmp_path / "out"
    assert main(["label", str(demo_path("left")), str(demo_path("right")), "--two-pass",
                 "--calibration-right", CALIBRATIONS[3], "--out", str(out)]) == 0
    first = json.loads((out / "first_pass" / "summary.json").read_text())
    second = json.loads((out / "summary.json").read_text())
    assert (out / "calibration_left.json").exists()  # the right hand kept its file
    assert not (out / "calibration_right.json").exists()
    assert "left hand: calibrated from the first pass" in caplog.text
    assert second["frames_right"] >= max(0.99, first["frames_right"])
    assert second["cnn_frames"] < first["cnn_frames"]
    assert load_recording(out / "labeled_left.trc").side == "left"


def test_a_folder_is_labeled_take_by_take(tmp_path, demo_frames, markerset):
    from bridge.label_recording import takes_in

    folder = tmp_path / "session"
    (folder / "day2").mkdir(parents=True)
    for side in ("left", "right"):
        write_trc(folder / f"take1_{side}.trc", demo_frames[side][:60], markerset.names, 120.0)
    write_trc(folder / "day2" / "take2_right.trc", demo_frames["right"][:40], markerset.names,
              120.0)
    (folder / "notes.txt").write_text("not a recording")
    assert [(name, [p.name for p in paths]) for name, paths in takes_in([folder])] == [
        ("day2/take2_right", ["take2_right.trc"]),
        ("take1", ["take1_left.trc", "take1_right.trc"])]
    out = tmp_path / "out"
    assert main(["label", str(folder), "--out", str(out), *CALIBRATIONS]) == 0
    totals = json.loads((out / "summary.json").read_text())
    assert totals["takes"] == 2 and totals["frames"] == 100 and totals["frames_scored"] == 100
    assert totals["runs"]["take1"]["sides"] == ["left", "right"]
    assert totals["runs"]["day2/take2_right"]["sides"] == ["right"]
    assert (out / "take1" / "labeled_left.trc").exists()
    assert (out / "day2" / "take2_right" / "labeled_right.trc").exists()
    right = sum(r["frames_right"] * r["frames_scored"] for r in totals["runs"].values())
    assert totals["frames_right"] == pytest.approx(right / 100)


def test_folders_and_files_are_not_mixed(tmp_path, capsys):
    assert main(["label", str(tmp_path), str(demo_path("right")), "--out",
                 str(tmp_path / "out")]) == 2
    assert "folders of takes, or one or two recordings" in capsys.readouterr().err
    assert main(["label", str(tmp_path), "--out", str(tmp_path / "out")]) == 2
    assert "no recordings" in capsys.readouterr().err
