"""soak: memory readings, the growth fit, the sampler over a stand-in run, the verdict, the plot."""

from __future__ import annotations

import math
import os
import subprocess
import sys

import pytest

from bridge.evaluation import soak
from bridge.evaluation.monitor import Mark, MonitorSummary
from bridge.evaluation.pipeline_bench import Watching


@pytest.mark.skipif(not os.path.exists("/proc/self/status"), reason="Linux /proc")
def test_rss_is_read_for_a_live_process_and_none_for_a_gone_one():
    mine = soak.rss_mib(os.getpid())
    assert mine is not None and 5.0 < mine < 24 * 1024  # this interpreter: tens of MiB
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    assert soak.rss_mib(child.pid) is None  # reaped: no /proc entry


@pytest.mark.skipif(not os.path.exists("/proc/self/stat"), reason="Linux /proc")
def test_cpu_time_counts_this_process_working_and_is_none_for_a_gone_one():
    before, t = soak.cpu_seconds(os.getpid()), soak.time.process_time()
    while soak.time.process_time() - t < 0.3:
        pass
    used = soak.cpu_seconds(os.getpid()) - before
    assert 0.2 <= used <= 1.0, used  # clock ticks of 10 ms
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    assert soak.cpu_seconds(child.pid) is None
    assert soak._share((0.0, 1.0), (2.0, 2.5)) == 0.75  # 1.5 CPU s in 2 s
    assert soak._share((0.0, None), (2.0, 2.5)) is None and soak._share((1.0, 1), (1.0, 2)) is None


def _samples(rss):
    return [{"t_s": 60.0 * i, "bridge_rss_mib": r} for i, r in enumerate(rss)]


def test_growth_is_the_slope_after_the_first_sample():
    # the warm-up jump (100 -> 150) is left out; then 0.5 MiB a minute = 30 MiB an hour
    assert soak.growth_mib_per_h(_samples([100, 150, 150.5, 151, 151.5])) == pytest.approx(30.0)
    assert soak.growth_mib_per_h(_samples([100, 150, 150, 150])) == pytest.approx(0.0, abs=1e-9)
    assert math.isnan(soak.growth_mib_per_h(_samples([100, 150])))  # one point after the first
    assert math.isnan(soak.growth_mib_per_h(_samples([100, None, None, 120])))  # no RSS there


def _summary(received):
    return MonitorSummary(
        frames_received=received, frames_scored=received, frames_correct=received,
        frame_label_accuracy=1.0, e2e_ms_p50=1.0, e2e_ms_p99=2.0 + received / 100,
        e2e_ms_p99_tracking=2.0, bridge_ms_p50_tracking=0.6, bridge_ms_p50_relabel=2.0,
        bridge_ms_p99=1.5, bridge_ms_mean=0.7, wire_in_ms_p50=0.2, wire_out_ms_p50=0.2,
        frames_tracking=received, frames_relabel=0, states={"tracked": received})


class _Monitor:
    """Counts 10 more frames each time it is marked; summaries say how many between marks."""

    def __init__(self) -> None:
        self.n = 0

    def mark(self):
        self.n += 10
        return Mark(self.n, self.n, {})

    def summary(self, since=None, until=None):
        return _summary(until.received - since.received)


class _Clock:
    """soak's time, made of integers: sleep() moves it on."""

    def __init__(self) -> None:
        self.t = 0

    def monotonic(self) -> int:
        return self.t

    def sleep(self, s: int) -> None:
        self.t += s


def test_the_sampler_samples_each_interval_and_drops_a_short_last_one(monkeypatch):
    clock = _Clock()
    monkeypatch.setattr(soak, "time", clock)
    monkeypatch.setattr(soak, "POLL_S", 1)
    counts = iter(range(0, 1000, 7))  # the bridge's counters: 7 more frames per query
    monkeypatch.setattr(soak, "query_counters", lambda _s, _id: dict.fromkeys(
        soak.BRIDGE_COUNTERS, next(counts)))
    lines = []
    # the run ends at t = 34: intervals of 10 give samples at 10, 20, 30; the stub of 4 is left
    sampler = soak.Sampler(10, lines.append)
    sampler(Watching(_Monitor(), os.getpid(), None, lambda: clock.t >= 34))
    assert [row["t_s"] for row in sampler.samples] == [10, 20, 30] and len(lines) == 3
    for row in sampler.samples:
        assert row["frames_received"] == 10  # each sample counts from the mark before it
        assert row["bridge_received"] == row["bridge_published"] == 7
        assert row["bridge_rss_mib"] is None or row["bridge_rss_mib"] > 0
    assert "poses (bridge in 7, out 7, skipped 7, malformed 7)" in lines[0]
    # a run that ends at 36 keeps its last 6 (half an interval or more)
    clock.t, sampler = 0, soak.Sampler(10, lines.append)
    sampler(Watching(_Monitor(), os.getpid(), None, lambda: clock.t >= 36))
    assert [row["t_s"] for row in sampler.samples] == [10, 20, 30, 36]
    with pytest.raises(ValueError):
        soak.Sampler(0.0)


def test_the_verdict_gives_ranges_and_the_intervals_within_target():
    rows = [{"t_s": 30.0 * (i + 1), "frames_received": 7200, "frames_scored": 7190,
             "frame_label_accuracy": acc, "e2e_ms_p99": p99, "bridge_rss_mib": rss}
            for i, (acc, p99, rss) in enumerate([(0.99, 2.4, 200.0), (0.995, 3.1, 201.0),
                                                 (0.992, 2.2, 201.0)])]
    rows[0]["bridge_cpu_share"], rows[2]["bridge_cpu_share"] = 0.5, 0.7  # rows[1]: not read
    v = soak.summarize(rows)
    assert v["bridge_cpu_share_mean"] == pytest.approx(0.6)
    assert v["e2e_ms_p99_range"] == [2.2, 3.1] and v["intervals_p99_within_target"] == 2
    assert v["frame_label_accuracy_range"] == [0.99, 0.995]
    assert (v["rss_first_mib"], v["rss_last_mib"]) == (200.0, 201.0)
    assert v["rss_growth_mib_per_h"] == pytest.approx(0.0, abs=1e-9)  # flat after the first


def test_a_soak_report_becomes_a_png(tmp_path):
    pytest.importorskip("matplotlib")
    rows = [{"t_s": 30.0 * (i + 1), "frames_received": 7200, "frames_scored": 7190,
             "frame_label_accuracy": 0.992, "e2e_ms_p50": 1.4, "e2e_ms_p99": 2.4 + 0.1 * i,
             "bridge_rss_mib": 200.0 + i} for i in range(5)]
    report = {"soak": {"samples": rows, "rss_growth_mib_per_h": 120.0}, "rate_hz": 240.0,
              "hands": 2, "seconds": 150.0, "frames_sent": 36000, "dropped": 0,
              "machine": {"cpus": 2}, "bridge_counters": {"realtime": "SCHED_FIFO 1"}}
    out = tmp_path / "sub" / "soak.png"
    soak.draw(report, out)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 10_000


def test_the_verdict_line_says_when_there_are_too_few_samples_for_a_growth():
    report = {"frames_sent": 2880, "dropped": 0, "frame_label_accuracy": 0.9927,
              "e2e_ms_p50": 1.6, "e2e_ms_p99": 3.3,
              "soak": {"rss_growth_mib_per_h": math.nan, "bridge_cpu_share_mean": 0.33,
                       "e2e_ms_p99_range": [3.1, 3.6], "intervals_p99_within_target": 0,
                       "samples": [{}, {}], "rss_first_mib": 199.7, "rss_last_mib": 199.1}}
    line = soak._verdict_line(report)
    assert "growth n/a (too few samples)" in line and "nan" not in line
    assert "99.27 % right" in line and "33 % of a core" in line and "0 of 2 within 2.5 ms" in line
    report["soak"].update(rss_growth_mib_per_h=12.9, bridge_cpu_share_mean=None)
    assert "growth +12.9 MiB/h, CPU ?" in soak._verdict_line(report)
