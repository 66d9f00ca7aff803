"""frame_cost: measures tracking frames and their IK part on the shipped or other recordings."""

from __future__ import annotations

import time

import numpy as np
import pytest

from bridge.evaluation.frame_cost import Pace, fastest, hand_groups, measure, measure_recordings
from bridge.labeling.model import DEFAULT_MODELS


@pytest.mark.skipif(not (DEFAULT_MODELS / "palmp.onnx").exists(), reason="no exported models")
def test_tracking_frames_dominate_and_ik_is_part_of_the_time():
    r = measure(60, 2, bursts=False)
    assert len(r["total"]) == 60
    assert (~r["cnn"]).sum() >= 50  # the first frame relabels, then tracking carries
    assert (r["ik"] > 0).all() and (r["ik"] < r["total"]).all()
    assert r["correct"].mean() > 0.95  # scored like the bench: every marker of both hands


@pytest.mark.skipif(not (DEFAULT_MODELS / "palmp.onnx").exists(), reason="no exported models")
def test_a_resampled_replay_is_tracked_too():
    r = measure(80, 1, bursts=False, rate_hz=240.0)  # 80 frames at 240 Hz: 40 recorded ones
    assert len(r["total"]) == 80 and r["cnn"][1:].sum() == 0 and r["correct"].mean() > 0.95


@pytest.mark.skipif(not (DEFAULT_MODELS / "palmp.onnx").exists(), reason="no exported models")
def test_deferred_relabels_leave_the_frame_and_run_after_it():
    now, later = measure(200, 2, bursts=False), measure(200, 2, bursts=False, defer=True)
    # the fast pinky at frames 193-196: the check rejects the tracked labels, the CNN agrees
    # in frame 193; by default the pinky's next rejections wait for it (agreement_hold_s)
    assert now["cnn"][193] and not now["cnn"][194:196].any()
    assert np.flatnonzero(now["confirmed"]).tolist() == [194, 195]
    assert not later["cnn"][193:196].any() and later["confirmed"][193:196].all()
    assert (later["after"][later["confirmed"]] > 0).all()


@pytest.mark.skipif(not (DEFAULT_MODELS / "palmp.onnx").exists(), reason="no exported models")
@pytest.mark.parametrize("busy", [False, True])
def test_a_paced_replay_waits_before_each_frame_outside_its_time(busy):
    def timed(pace):
        start = time.perf_counter()
        return measure(20, 1, bursts=False, pace=pace), time.perf_counter() - start

    plain, t_plain = timed(None)
    paced, t_paced = timed(Pace(0.02, busy))
    assert t_paced - t_plain >= 20 * 0.02 * 0.75  # it paused (0.4 s in all)
    assert np.median(paced["total"]) < 0.02 * 1e9  # but not inside a frame's time
    assert (paced["correct"] == plain["correct"]).all() and (paced["cnn"] == plain["cnn"]).all()


@pytest.mark.skipif(not (DEFAULT_MODELS / "palmp.onnx").exists(), reason="no exported models")
def test_the_agreement_hold_can_be_turned_off():
    off = measure(200, 2, bursts=False, hold_s=0.0)
    # without the hold the pinky pass asks the CNN in each rejected frame, nothing after
    assert off["cnn"][193:196].all() and not off["confirmed"].any()


def test_a_bad_agreement_hold_is_refused(capsys):
    from bridge.evaluation.frame_cost import main

    with pytest.raises(SystemExit):
        main(["--agreement-hold-s", "-1"])
    assert "agreement_hold_s" in capsys.readouterr().err


def test_pacing_options_are_checked(capsys):
    from bridge.evaluation.frame_cost import main

    for argv in (["--pace-ms", "nan"], ["--pace-ms", "-1"], ["--pace-busy"]):
        with pytest.raises(SystemExit):
            main(argv)
        assert "--pace" in capsys.readouterr().err


@pytest.mark.skipif(not (DEFAULT_MODELS / "palmp.onnx").exists(), reason="no exported models")
def test_the_score_is_the_same_on_every_run():
    a, b = measure(40, 2, bursts=True), measure(40, 2, bursts=True)
    assert (a["correct"] == b["correct"]).all() and (a["cnn"] == b["cnn"]).all()


def _run(total: list[int], ik: list[int], cnn: list[bool]) -> dict[str, np.ndarray]:
    n = len(total)
    return {"total": np.array(total), "ik": np.array(ik), "cnn": np.array(cnn),
            "correct": np.ones(n, bool), "after": np.zeros(n, int),
            "confirmed": np.zeros(n, bool)}


def test_fastest_keeps_each_frames_times_from_its_fastest_replay():
    a = _run([10, 50, 30], [1, 5, 3], [True, False, False])
    b = _run([20, 40, 35], [2, 9, 1], [True, False, False])
    r = fastest([a, b])
    assert r["total"].tolist() == [10, 40, 30]
    assert r["ik"].tolist() == [1, 9, 3]  # the IK part of the same replay, not its own minimum
    with pytest.raises(ValueError, match="cnn"):
        fastest([a, _run([1, 1, 1], [0, 0, 0], [False, False, False])])


def test_recordings_are_grouped_by_take_with_the_sides_in_order():
    from bridge.demo_data import demo_recordings

    left, right = demo_recordings(("left", "right"))
    assert hand_groups([left.parent], 2) == [[left, right]]
    assert hand_groups([left.parent], 1) == [[right]]
    assert hand_groups([left], 2) == []  # a left hand without its right


@pytest.mark.skipif(not (DEFAULT_MODELS / "palmp.onnx").exists(), reason="no exported models")
def test_other_recordings_are_replayed_once_each_through_a_fresh_pipeline():
    from bridge.demo_data import demo_recordings

    pair = list(demo_recordings(("left", "right")))
    cal = str(pair[0].parent / "han2018_user4_ik_calibration.json")
    r = measure_recordings([pair, pair], cal, bursts=False)
    assert len(r["total"]) == 600  # 300 frames twice, no loop
    assert r["cnn"][0] and r["cnn"][300]  # each replay starts with a fresh relabel
    assert r["correct"].mean() > 0.95


def test_takes_of_the_same_name_in_two_folders_stay_apart(tmp_path):
    from bridge.demo_data import demo_recordings

    for folder in ("a", "b"):
        (tmp_path / folder).mkdir()
        for p in demo_recordings(("left", "right")):
            (tmp_path / folder / p.name).write_bytes(p.read_bytes())
    groups = hand_groups([tmp_path], 2)
    assert [[p.parent.name for p in g] for g in groups] == [["a", "a"], ["b", "b"]]
    with pytest.raises(ValueError, match="no recordings"):
        measure_recordings([], None, bursts=False)


def test_the_networks_come_from_the_folder_asked_for(tmp_path):
    from bridge.errors import ModelError

    with pytest.raises(ModelError, match=str(tmp_path)):  # an empty folder: nothing to load
        measure(10, 1, bursts=False, models=tmp_path)
