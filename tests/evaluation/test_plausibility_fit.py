"""``python -m bridge.evaluation.plausibility_fit`` on two short synthetic recordings."""

from __future__ import annotations

import json

import numpy as np

from bridge.evaluation.plausibility_fit import derive, main
from bridge.ik import Calibration, HandModel
from bridge.ik.synthetic import observe, trajectory


def test_derive_gives_every_threshold_with_its_rate(tmp_path, write_trc):
    for i, (scale, side) in enumerate(((1.0, "right"), (1.1, "left"))):
        model = HandModel.build(Calibration.default().scaled(scale), "right")
        rng = np.random.default_rng(i)
        x = observe(model, trajectory(model, rng, 260), rng, noise_mm=1.5, max_missing=0)
        if side == "left":
            x[..., 0] *= -1
        write_trc(tmp_path / f"take{i}_{side}.trc", x, model.markerset.names)
    out = derive([str(tmp_path)], every=1)
    assert out["recordings"] == 2 and out["frames_lag1"] > 200
    assert len(out["RESIDUAL_INCREASE_MM"]) == 19
    assert all(v > 0 for v in out["RESIDUAL_INCREASE_MM"].values())
    assert out["PLAUSIBLE_MAX_INCREASE"] > 0 and out["INCREASE_PER_DOUBLING"] >= 0
    assert set(out["JOINT_CHANGE_DEG"]) == {"thumb", "mcp", "pip", "dip"}
    assert out["SWAP_GATE_SIGMA"] > 0 and out["SWAP_MIN_GAIN"] >= 0
    # the budgets: each quantile flags about what it should on the data it came from
    assert out["rates"]["residual_increase"] <= 0.01
    assert out["rates"]["alternatives_flag"] <= 0.01
    assert main([str(tmp_path), "--every", "2", "--json", str(tmp_path / "fit.json")]) == 0
    assert json.loads((tmp_path / "fit.json").read_text())["recordings"] == 1
