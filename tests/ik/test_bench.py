"""``python -m bridge.ik.bench`` runs and prints its numbers (speed itself is not asserted)."""

from __future__ import annotations

from bridge.ik.bench import main


def test_bench_prints_warm_and_cold(capsys):
    assert main(["--frames", "30"]) == 0
    out = capsys.readouterr().out
    for key in ("us_per_frame_warm:", "us_per_frame_cold:", "iterations_warm:"):
        assert key in out


def test_bench_runs_the_python_iterations_on_request(capsys):
    assert main(["--frames", "10", "--backend", "python"]) == 0
    assert "backend python" in capsys.readouterr().out
