"""The evaluation plots' shared matplotlib: headless, saved into a new folder, closed."""

from __future__ import annotations

import pytest


def test_a_figure_is_saved_into_its_new_folder_and_closed(tmp_path):
    pytest.importorskip("matplotlib")
    from bridge.evaluation.plotting import pyplot, save

    plt = pyplot()
    assert plt.get_backend().lower() == "agg"
    fig, ax = plt.subplots()
    ax.plot([0, 1], [1, 0])
    out = tmp_path / "deeper" / "fig.png"
    save(fig, out)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not plt.fignum_exists(fig.number)
