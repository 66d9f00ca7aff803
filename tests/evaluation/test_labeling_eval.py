"""`handbridge eval` end to end on the shipped demo recording (User 4, unseen in training)."""

import json

from bridge.cli import main

DATA = "bridge/data"


def test_eval_writes_the_documented_json(tmp_path, capsys):
    out = tmp_path / "eval.json"
    rc = main(["eval", "--data", DATA, "--method", "palmp", "--max-frames", "40",
               "--occlude", "2", "--ghosts", "1", "--seed", "3", "--json", str(out)])
    assert rc == 0
    res = json.loads(out.read_text())
    for key in ("method", "passes", "frames", "marker_accuracy", "frame_accuracy",
                "ms_per_frame", "settings"):
        assert key in res
    assert res["method"] == "palmp" and res["frames"] == 40 and res["passes"] == 1
    assert res["settings"]["occlude"] == 2 and res["settings"]["ghosts"] == 1
    assert 0.8 <= res["marker_accuracy"] <= 1.0
    assert "markers %" in capsys.readouterr().out


def test_eval_is_reproducible_with_a_seed(tmp_path):
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    for path in (a, b):
        main(["eval", "--data", f"{DATA}/demo_left.trc", "--method", "multi", "--passes", "5",
              "--max-frames", "15", "--occlude", "1", "--seed", "7", "--json", str(path)])
    ra, rb = json.loads(a.read_text()), json.loads(b.read_text())
    assert ra["passes"] == 5
    assert ra["marker_accuracy"] == rb["marker_accuracy"]


def test_eval_reports_a_missing_folder(tmp_path, capsys):
    assert main(["eval", "--data", str(tmp_path / "nope"), "--method", "pca"]) == 2
    assert "no such file or folder" in capsys.readouterr().err


def test_eval_reports_missing_models(tmp_path, capsys):
    rc = main(["eval", "--data", DATA, "--method", "pca", "--models", str(tmp_path)])
    assert rc == 2
    assert "missing models" in capsys.readouterr().err


def test_multi_fusion_is_a_setting_of_eval(tmp_path):
    got = {}
    for fusion in ("vote", "cost"):
        out = tmp_path / f"{fusion}.json"
        assert main(["eval", "--data", DATA, "--method", "multi", "--max-frames", "60",
                     "--occlude", "3", "--multi-fusion", fusion, "--json", str(out)]) == 0
        got[fusion] = json.loads(out.read_text())
        assert got[fusion]["settings"]["multi_fusion"] == fusion
    assert got["vote"]["marker_accuracy"] > got["cost"]["marker_accuracy"]
