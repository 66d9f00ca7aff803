import json

import pytest

from bridge.errors import UnknownMarker
from bridge.markerset import MarkerSet, default_markerset


def test_default_is_the_han2018_glove():
    ms = default_markerset()
    assert len(ms) == 19 and ms.name == "han19"
    assert ms.names[:4] == ("ThumbCMC", "ThumbMCP", "ThumbIP", "ThumbTip")
    assert [ms.names[i] for i in ms.triad_indices] == ["BackHand1", "BackHand2", "BackHand3"]
    assert ms.indices_on("palm") == [0, 4, 7, 10, 13, 16, 17, 18]
    assert ms.markers[ms.index("IndexPIP")].joint == "index_pip"
    assert all(30 < s < 40 for s in ms.triad_sides_mm)


def test_finger_groups_put_each_finger_and_the_wrist_together():
    ms = default_markerset()
    groups = ms.finger_groups
    by_group = {}
    for name, g in zip(ms.names, groups, strict=True):
        by_group.setdefault(g, []).append(name)
    assert list(by_group.values()) == [
        ["ThumbCMC", "ThumbMCP", "ThumbIP", "ThumbTip"], ["IndexMCP", "IndexPIP", "IndexTip"],
        ["MiddleMCP", "MiddlePIP", "MiddleTip"], ["RingMCP", "RingPIP", "RingTip"],
        ["PinkyMCP", "PinkyPIP", "PinkyTip"], ["BackHand1", "BackHand2", "BackHand3"]]


def test_unknown_marker_lists_the_marker_set():
    with pytest.raises(UnknownMarker, match="unknown marker 'Wrist'.*ThumbCMC"):
        default_markerset().index("Wrist")


def test_a_marker_set_is_data(tmp_path):
    data = {
        "name": "tri",
        "markers": [{"name": n, "joint": "wrist", "segment": "palm"} for n in "ABC"],
        "triad": {"markers": ["A", "B", "C"],
                  "side_lengths_mm": {"A-B": 30.0, "B-C": 40.0, "A-C": 50.0}},
    }
    path = tmp_path / "tri.json"
    path.write_text(json.dumps(data))
    ms = MarkerSet.load(path)
    assert ms.triad_sides_mm == (30.0, 40.0, 50.0) and ms.triad_indices == (0, 1, 2)


def test_invalid_marker_sets_are_refused():
    base = {"name": "x", "markers": [{"name": n, "joint": "j", "segment": "s"} for n in "ABA"],
            "triad": {"markers": ["A", "B", "C"],
                      "side_lengths_mm": {"A-B": 1.0, "B-C": 1.0, "A-C": 1.0}}}
    with pytest.raises(ValueError, match="duplicate"):
        MarkerSet.from_dict(base)
    base["markers"][2]["name"] = "D"
    with pytest.raises(UnknownMarker, match="'C'"):
        MarkerSet.from_dict(base)
