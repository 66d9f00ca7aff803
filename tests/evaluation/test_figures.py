"""`handbridge figures` on a few demo frames: every table, plot and the JSON are written."""

import json

from bridge.cli import main


def test_figures_writes_tables_plots_and_json(tmp_path):
    out = tmp_path / "fig"
    rc = main(["figures", "--data", "bridge/data/demo_right.trc", "--max-frames", "6",
               "--sweep-frames", "3", "--out", str(out)])
    assert rc == 0
    res = json.loads((out / "results.json").read_text())
    assert [r["method"] for r in res["methods"]] == ["rpa", "pca", "palmp", "multi"]
    assert [r["passes"] for r in res["multi_n"]] == [1, 2, 5, 10, 15, 20, 30, 40]
    assert {r["occlude"] for r in res["occlusion"]} == {1, 2, 3, 4, 5}
    assert {r["ghosts"] for r in res["ghosts"]} == {1, 2, 3}
    for png in ("methods.png", "multi_n.png", "robustness.png"):
        assert (out / png).stat().st_size > 10_000
    tables = (out / "tables.md").read_text()
    assert "| palmp |" in tables and "| Multi-n |" in tables
    # --replot redraws from the JSON without evaluating
    (out / "tables.md").unlink()
    assert main(["figures", "--data", "unused", "--out", str(out), "--replot"]) == 0
    assert (out / "tables.md").read_text() == tables
