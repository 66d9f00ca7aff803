"""latency_plot: draws a bench report's per-frame latencies."""

from __future__ import annotations

import numpy as np
import pytest

from bridge.evaluation.latency_plot import draw


def test_a_report_with_per_frame_values_becomes_a_png(tmp_path):
    pytest.importorskip("matplotlib")
    rng = np.random.default_rng(0)
    cnn = rng.random(500) < 0.02
    e2e = np.where(cnn, 3.5, 1.5) + rng.exponential(0.2, 500)
    report = {"per_frame": {"e2e_ms": e2e.tolist(), "bridge_ms": (e2e - 0.5).tolist(),
                            "cnn": cnn.tolist()},
              "rate_hz": 240.0, "hands": 2, "frames_received": 500, "dropped": 0,
              "machine": {"cpus": 2}, "cpu_affinity": {"bridge": [1]}}
    out = tmp_path / "sub" / "latency.png"
    draw(report, out)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 10_000
