"""The bench's p99 against the run's tracking-frame median, over stored reports."""

from __future__ import annotations

import json

import pytest

from bridge.evaluation.p99_vs_speed import load_runs, main, summarize, table


def _report(path, p99, median, rate=240.0, hands=2):
    path.write_text(json.dumps({"rate_hz": rate, "hands": hands, "e2e_ms_p99": p99,
                                "bridge_ms_p50_tracking": median}))


@pytest.fixture
def reports(tmp_path):
    folder = tmp_path / "runs"
    (folder / "deeper").mkdir(parents=True)
    for i, (p99, median) in enumerate([(1.9, 0.52), (2.3, 0.61), (2.7, 0.83), (2.4, 0.88),
                                       (3.1, 1.02)]):
        _report((folder if i % 2 else folder / "deeper") / f"run{i}.json", p99, median)
    _report(folder / "slow_rate.json", 9.0, 0.3, rate=120.0)  # another rate: left out
    _report(folder / "one_hand.json", 9.0, 0.3, hands=1)  # another hand count: left out
    (folder / "settings.json").write_text(json.dumps({"tracker": {}}))  # not a report
    (folder / "broken.json").write_text("{")
    return folder


def test_only_the_bench_reports_of_the_rate_and_hands_count(reports):
    runs = load_runs([reports])
    assert sorted((r.e2e_ms_p99, r.tracking_ms_p50) for r in runs) == [
        (1.9, 0.52), (2.3, 0.61), (2.4, 0.88), (2.7, 0.83), (3.1, 1.02)]
    assert [r.e2e_ms_p99 for r in load_runs([reports], rate_hz=120.0)] == [9.0]


def test_every_run_faster_than_the_first_miss_met_the_target(reports):
    s = summarize(load_runs([reports]))
    assert (s["runs"], s["met"]) == (5, 3)
    assert s["all_met_below_ms"] == 0.83 and s["met_below"] == 2
    assert {(b["from_ms"], b["met"], b["runs"]) for b in s["by_median"]} == {
        (0.5, 1, 1), (0.6, 1, 1), (0.8, 0, 1), (0.85, 1, 1), (1.0, 0, 1)}
    text = table(s)
    assert "3 of 5 runs" in text and "under 0.83 ms met it (2 runs)" in text
    assert summarize(load_runs([reports]), target_ms=5.0)["all_met_below_ms"] is None


def test_the_command_prints_writes_and_draws(reports, tmp_path, capsys):
    pytest.importorskip("matplotlib")
    out, js = tmp_path / "p99.png", tmp_path / "p99.json"
    assert main([str(reports), "--out", str(out), "--json", str(js)]) == 0
    assert "3 of 5 runs" in capsys.readouterr().out
    assert out.stat().st_size > 5000
    saved = json.loads(js.read_text())
    assert saved["met"] == 3 and len(saved["reports"]) == 5


def test_no_reports_is_an_error(tmp_path):
    with pytest.raises(SystemExit):
        main([str(tmp_path)])
